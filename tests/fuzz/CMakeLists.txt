# Fuzzing (docs/robustness.md): one entry function, two drivers.
#  - magcal_fuzz_replay (any compiler, with the tests): runs the regression
#    inputs in corpus/ as the ctest `fuzz_corpus_replay`.
#  - magcal_fuzz (clang only, -DMAGCAL_BUILD_FUZZ=ON): the libFuzzer target,
#    built with ASan and UBSan.
set(_fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

# The replay links the method instantiations the test runner compiles
# anyway (magcal_method_instances, tests/CMakeLists.txt), so fuzz_entry.cpp
# itself is cheap, and it runs in the sanitizer build too.
if(MAGCAL_BUILD_TESTS)
  add_executable(magcal_fuzz_replay fuzz_replay.cpp fuzz_entry.cpp
    $<TARGET_OBJECTS:magcal_method_instances>)
  target_link_libraries(magcal_fuzz_replay PRIVATE magcal_dev)
  target_compile_definitions(magcal_fuzz_replay PRIVATE MAGCAL_FUZZ_SHARED_INSTANCES=1)
  target_include_directories(magcal_fuzz_replay PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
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
