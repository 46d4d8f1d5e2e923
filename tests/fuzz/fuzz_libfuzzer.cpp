// libFuzzer target (clang -fsanitize=fuzzer,address,undefined), built with
// -DMAGCAL_BUILD_FUZZ=ON. docs/robustness.md, "Fuzzing".
#include <cstddef>
#include <cstdint>

#include "fuzz_entry.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  magcal_fuzz::run_one(data, size);
  return 0;
}
