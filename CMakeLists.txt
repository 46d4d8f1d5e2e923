cmake_minimum_required(VERSION 3.16)
# The version lives in include/magcal/version.hpp only.
file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/include/magcal/version.hpp _magcal_version_line
     REGEX "^#define MAGCAL_VERSION_STRING \"[0-9.]+\"")
string(REGEX REPLACE ".*\"([0-9.]+)\".*" "\\1" _magcal_version "${_magcal_version_line}")
project(magcal VERSION ${_magcal_version} LANGUAGES CXX
        DESCRIPTION "Three-axis magnetometer calibration: plane-constrained ellipsoid fit and genetic plane search")

option(MAGCAL_BUILD_TESTS "Build the Catch2 test suite" OFF)
option(MAGCAL_BUILD_BENCH "Build the benchmark suite" OFF)
option(MAGCAL_BUILD_EXAMPLES "Build the examples" OFF)
option(MAGCAL_BUILD_PYTHON "Build the Python extension (used by pip install)" OFF)
option(MAGCAL_WITH_OPENMP "Use OpenMP for the parallel GA when available" ON)
option(MAGCAL_SANITIZE "Build tests, examples and benchmarks with AddressSanitizer and UBSan" OFF)
option(MAGCAL_BUILD_FUZZ "Build the libFuzzer target tests/fuzz (clang only)" OFF)
option(MAGCAL_BUILD_INSTANCES
       "Build and install magcal::instances, the compiled float and double instances of every fit entry point" OFF)
set(MAGCAL_INSTANCE_SAMPLES "xd;xf;map" CACHE STRING
    "Sample types of magcal::instances: xd (Eigen::MatrixXd), xf (Eigen::MatrixXf), map (magcal::SampleMap<double/float>)")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Eigen: apt's libeigen3-dev, or PyPI's cmeel-eigen (cmake/magcal_find_eigen.cmake).
if(NOT TARGET Eigen3::Eigen)
  include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/magcal_find_eigen.cmake)
endif()

add_library(magcal INTERFACE)
add_library(magcal::magcal ALIAS magcal)
target_compile_features(magcal INTERFACE cxx_std_17)
target_include_directories(magcal INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(magcal INTERFACE Eigen3::Eigen)

install(TARGETS magcal EXPORT magcalTargets)
install(DIRECTORY include/magcal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT magcalTargets NAMESPACE magcal:: DESTINATION ${CMAKE_INSTALL_DATADIR}/magcal/cmake)

# Everything below is for magcal's own builds, not for consumers.
if(MAGCAL_BUILD_TESTS OR MAGCAL_BUILD_BENCH OR MAGCAL_BUILD_EXAMPLES OR MAGCAL_BUILD_PYTHON
   OR MAGCAL_BUILD_FUZZ)
  add_library(magcal_dev INTERFACE)
  target_link_libraries(magcal_dev INTERFACE magcal::magcal)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(magcal_dev INTERFACE -Wall -Wextra -Werror)
  endif()
  if(MAGCAL_WITH_OPENMP)
    find_package(OpenMP COMPONENTS CXX)
    if(OpenMP_CXX_FOUND)
      target_link_libraries(magcal_dev INTERFACE OpenMP::OpenMP_CXX)
    endif()
  endif()
  if(MAGCAL_SANITIZE)
    # UBSan without its alignment, null and vptr checks: they make UBSan's
    # compile cost on Eigen code about 1.5x (measured on one test file: 17.0
    # against 11.4 s at -O1) and add nothing here: Eigen's own assertions
    # (on in this build: no NDEBUG) check the alignment of fixed-size
    # objects, ASan reports a null dereference, magcal has no virtual functions.
    target_compile_options(magcal_dev INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                -fno-sanitize=alignment,null,vptr
                                                -fno-sanitize-recover=all)
    target_link_options(magcal_dev INTERFACE -fsanitize=address,undefined)
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      # GCC 12's flow analysis under -fsanitize reports uninitialised reads
      # inside libstdc++ (std::regex in Catch2's runner) that are not there.
      # With -fsanitize, GCC 12 also flags the deliberate truncation of
      # format_error into a small buffer (tests/cpp/model.test.cpp). The
      # warnings are checked, with -Werror, by the normal build; this build
      # is for the run-time checks, so its warnings are not errors.
      target_compile_options(magcal_dev INTERFACE -Wno-maybe-uninitialized -Wno-format-truncation
                                                  -Wno-error)
    endif()
  endif()
  set(MAGCAL_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/python/magcal/data" CACHE PATH
      "Folder with the bundled real recordings")
  set(MAGCAL_SHARED_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared/data" CACHE PATH
      "Folder with the shared real recordings (optional)")
endif()

# The compiled instances: for users who ask (MAGCAL_BUILD_INSTANCES) and for
# magcal's own tests, fuzz replay and Python extension, which link them
# instead of instantiating the fits themselves.
set(MAGCAL_INSTANCES_OPENMP OFF)
if(MAGCAL_BUILD_INSTANCES OR MAGCAL_BUILD_TESTS OR MAGCAL_BUILD_PYTHON)
  include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/magcal_instances.cmake)
endif()
if(MAGCAL_BUILD_INSTANCES)
  install(TARGETS magcal_instances EXPORT magcalTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

if(MAGCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MAGCAL_BUILD_FUZZ OR MAGCAL_BUILD_TESTS)
  add_subdirectory(tests/fuzz)
endif()
if(MAGCAL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(MAGCAL_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(MAGCAL_BUILD_PYTHON)
  add_subdirectory(python)
endif()

# The package files (after the instances: the config needs OpenMP when they use it).
configure_package_config_file(cmake/magcalConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/magcalConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/magcal/cmake)
if(MAGCAL_BUILD_INSTANCES)
  set(_magcal_arch "")  # a compiled library: the architecture matters
else()
  set(_magcal_arch ARCH_INDEPENDENT)
endif()
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/magcalConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ${_magcal_arch})
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/magcalConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/magcalConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_DATADIR}/magcal/cmake)
