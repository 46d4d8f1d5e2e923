# Fuzzing (docs/robustness.md): one entry function, two drivers.
#  - magcal_fuzz_replay (any compiler, with the tests): runs the regression
#    inputs in corpus/ as the ctest `fuzz_corpus_replay`.
#  - magcal_fuzz (clang only, -DMAGCAL_BUILD_FUZZ=ON): the libFuzzer target,
#    built with ASan and UBSan.
set(_fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

# The replay links the compiled instances the test runner links anyway
# (magcal::instances), so fuzz_entry.cpp itself is cheap, and it runs in the
# sanitizer build too (whose instances are built with the sanitizers).
if(MAGCAL_BUILD_TESTS)
  add_executable(magcal_fuzz_replay fuzz_replay.cpp fuzz_entry.cpp)
  target_link_libraries(magcal_fuzz_replay PRIVATE magcal_instances magcal_dev)
  add_test(NAME fuzz_corpus_replay COMMAND magcal_fuzz_replay ${_fuzz_dir}/corpus)
endif()

if(MAGCAL_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MAGCAL_BUILD_FUZZ needs clang (libFuzzer): configure with "
                        "-DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_executable(magcal_fuzz fuzz_libfuzzer.cpp fuzz_entry.cpp)
  target_link_libraries(magcal_fuzz PRIVATE magcal_dev)
  target_compile_options(magcal_fuzz PRIVATE -g -O1 -fno-omit-frame-pointer
                         -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
  target_link_options(magcal_fuzz PRIVATE -fsanitize=fuzzer,address,undefined)
endif()
