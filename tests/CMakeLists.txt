# Catch2: v3 when installed, else v2 (Debian's catch2 package is 2.13,
# header-only; its prebuilt main lacks benchmarking, so magcal has its own).
find_package(Catch2 3 CONFIG QUIET)
if(Catch2_FOUND)
  set(MAGCAL_CATCH_MAJOR 3)
else()
  find_package(Catch2 2 CONFIG REQUIRED)
  set(MAGCAL_CATCH_MAJOR 2)
endif()

# The test files mirror include/magcal/ (paper/, methods/, quality/); the
# fits they call come compiled from magcal::instances (the Eigen::MatrixXd
# group: tests/run_all.sh sets MAGCAL_INSTANCE_SAMPLES=xd).
file(GLOB_RECURSE MAGCAL_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/*.test.cpp)
add_executable(magcal_tests cpp/main.cpp cpp/solver_forwarders.cpp ${MAGCAL_TEST_SOURCES})
target_include_directories(magcal_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp)
target_link_libraries(magcal_tests PRIVATE magcal_instances magcal_dev)
if(MAGCAL_SANITIZE)
  # Catch2's runner is not what the sanitizers are for, and instrumented it
  # is the slowest file of the build (139 s against 22 s, measured).
  set_source_files_properties(cpp/main.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=all)
endif()
target_compile_definitions(magcal_tests PRIVATE
  MAGCAL_CATCH_MAJOR=${MAGCAL_CATCH_MAJOR}
  MAGCAL_DATA_DIR="${MAGCAL_DATA_DIR}"
  MAGCAL_SHARED_DATA_DIR="${MAGCAL_SHARED_DATA_DIR}")
if(MAGCAL_CATCH_MAJOR EQUAL 3)
  target_link_libraries(magcal_tests PRIVATE Catch2::Catch2)
else()
  target_link_libraries(magcal_tests PRIVATE Catch2::Catch2)
endif()

# One ctest entry per Catch2 test case.
if(MAGCAL_CATCH_MAJOR EQUAL 3)
  include(Catch)
else()
  include(Catch OPTIONAL RESULT_VARIABLE _magcal_catch_cmake)
endif()
if(COMMAND catch_discover_tests)
  catch_discover_tests(magcal_tests)
else()
  add_test(NAME magcal_tests COMMAND magcal_tests)
endif()

# A C++ program built against the installed package, run as a test: the
# consumer side of find_package(magcal CONFIG REQUIRED). Not in the sanitizer
# build (it tests packaging, not code, and the Release build runs it).
if(NOT MAGCAL_SANITIZE)
add_test(NAME install_and_consume
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consume
    -DGENERATOR=${CMAKE_GENERATOR}
    -DEIGEN_DIR=${Eigen3_DIR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consume/run.cmake)
endif()

# No heap allocation inside a GA generation: a separate executable, since it
# replaces the global operator new/delete with counting versions. Not in the
# sanitizer build: it counts allocations, which is not what the sanitizers
# check, and the Release build runs it (40 s of compile time saved).
if(NOT MAGCAL_SANITIZE)
add_executable(magcal_alloc_test alloc/ga_no_alloc.cpp)
target_link_libraries(magcal_alloc_test PRIVATE magcal_dev)
add_test(NAME ga_no_allocation_per_generation COMMAND magcal_alloc_test)
endif()
