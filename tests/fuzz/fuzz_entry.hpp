// magcal fuzzing: one entry function shared by the libFuzzer target
// (fuzz_libfuzzer.cpp, clang -fsanitize=fuzzer) and the corpus replay
// (fuzz_replay.cpp, any compiler, run by ctest). docs/robustness.md.
#pragma once

#include <cstddef>
#include <cstdint>

namespace magcal_fuzz {

/// Decodes `data` into samples and options, calls the fitting entry points
/// and checks what must hold for any input: no crash, an error with a
/// non-empty message, or a finite calibration. Aborts (so that the fuzzer
/// or the replay test reports it) when a result violates that.
void run_one(const std::uint8_t* data, std::size_t size);

}  // namespace magcal_fuzz
