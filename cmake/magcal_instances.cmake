# magcal::instances: the explicit float and double instances of every fit
# entry point (include/magcal/instances.hpp), as a static library. Linking it
# defines MAGCAL_EXTERN_INSTANCES (and one define per sample group) for the
# consumer, so the headers declare those instances extern and the
# consumer's translation units compile in seconds instead of minutes.
#
# MAGCAL_INSTANCE_SAMPLES picks the sample types: xd (Eigen::MatrixXd), xf
# (Eigen::MatrixXf), map (magcal::SampleMap<double/float>, strided views as
# the Python binding passes them), each for Scalar double and float. One object library per
# (Scalar, sample type), so a parallel build compiles them side by side.
set(_magcal_units "double:0" "float:0")
if("xd" IN_LIST MAGCAL_INSTANCE_SAMPLES)
  list(APPEND _magcal_units "double:1" "float:1")
endif()
if("xf" IN_LIST MAGCAL_INSTANCE_SAMPLES)
  list(APPEND _magcal_units "float:2" "double:2")
endif()
if("map" IN_LIST MAGCAL_INSTANCE_SAMPLES)
  list(APPEND _magcal_units "double:3" "double:4" "float:3" "float:4")
endif()

add_library(magcal_instances STATIC)
add_library(magcal::instances ALIAS magcal_instances)
set_target_properties(magcal_instances PROPERTIES EXPORT_NAME instances
                                                  POSITION_INDEPENDENT_CODE ON)
target_link_libraries(magcal_instances PUBLIC magcal)
target_compile_definitions(magcal_instances INTERFACE MAGCAL_EXTERN_INSTANCES=1)
foreach(_group xd xf map)
  if(_group IN_LIST MAGCAL_INSTANCE_SAMPLES)
    string(TOUPPER ${_group} _g)
    target_compile_definitions(magcal_instances INTERFACE MAGCAL_EXTERN_INSTANCES_${_g}=1)
  endif()
endforeach()
# The GA's backend depends on _OPENMP: the library and its consumers must
# agree, so OpenMP is part of the library's interface when it is used.
set(MAGCAL_INSTANCES_OPENMP OFF)
if(MAGCAL_WITH_OPENMP)
  find_package(OpenMP COMPONENTS CXX)
  if(OpenMP_CXX_FOUND)
    target_link_libraries(magcal_instances PUBLIC OpenMP::OpenMP_CXX)
    set(MAGCAL_INSTANCES_OPENMP ON)
  endif()
endif()

set(_magcal_i 0)
foreach(_unit IN LISTS _magcal_units)
  string(REPLACE ":" ";" _parts "${_unit}")
  list(GET _parts 0 _scalar)
  list(GET _parts 1 _matrix)
  set(_obj magcal_instances_${_scalar}_${_matrix})
  add_library(${_obj} OBJECT ${PROJECT_SOURCE_DIR}/src/instances.cpp)
  # Hidden: a shared library that links the instances (the Python module)
  # does not re-export them.
  set_target_properties(${_obj} PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                           VISIBILITY_INLINES_HIDDEN ON)
  target_compile_definitions(${_obj} PRIVATE MAGCAL_INSTANCE_S=${_scalar}
                                             MAGCAL_INSTANCE_M=${_matrix})
  target_link_libraries(${_obj} PRIVATE magcal)
  if(TARGET magcal_dev AND MAGCAL_BUILD_TESTS)
    # magcal's test builds: its warnings as errors, sanitizers and OpenMP
    # (not for pip install, where a new compiler's warning must not fail).
    target_link_libraries(${_obj} PRIVATE magcal_dev)
  elseif(MAGCAL_INSTANCES_OPENMP)
    target_link_libraries(${_obj} PRIVATE OpenMP::OpenMP_CXX)
  endif()
  target_sources(magcal_instances PRIVATE $<TARGET_OBJECTS:${_obj}>)
  math(EXPR _magcal_i "${_magcal_i} + 1")
endforeach()
