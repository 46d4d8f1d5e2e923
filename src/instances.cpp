// magcal::instances: one translation unit per (Scalar, sample type), chosen
// by the build (cmake/magcal_instances.cmake) through MAGCAL_INSTANCE_S
// (the Scalar, or the scatter-level list) and MAGCAL_INSTANCE_M (an index
// into the sample types of instances.hpp). Compiled without
// MAGCAL_EXTERN_INSTANCES: these are the definitions the extern
// declarations refer to.
#include "magcal/instances.hpp"

#include "magcal/magcal.hpp"

#if !defined(MAGCAL_INSTANCE_S) || !defined(MAGCAL_INSTANCE_M)
#error "MAGCAL_INSTANCE_S and MAGCAL_INSTANCE_M must be defined (cmake/magcal_instances.cmake)"
#endif

#if MAGCAL_INSTANCE_M == 1
#define MAGCAL_INSTANCE_MATRIX Eigen::MatrixXd
#elif MAGCAL_INSTANCE_M == 2
#define MAGCAL_INSTANCE_MATRIX Eigen::MatrixXf
#elif MAGCAL_INSTANCE_M == 3
#define MAGCAL_INSTANCE_MATRIX SampleMap<double>
#elif MAGCAL_INSTANCE_M == 4
#define MAGCAL_INSTANCE_MATRIX SampleMap<float>
#endif

namespace magcal {
#if MAGCAL_INSTANCE_M == 0
MAGCAL_INSTANCES_SCALAR(, MAGCAL_INSTANCE_S)
#else
// The scatter-level instances (the plane solver, the GA) are compiled in
// their own units: a sample-level unit only declares them.
MAGCAL_INSTANCES_SCALAR(extern, double)
MAGCAL_INSTANCES_SCALAR(extern, float)
MAGCAL_INSTANCES_SAMPLES(, MAGCAL_INSTANCE_S, MAGCAL_INSTANCE_MATRIX)
#endif
}  // namespace magcal
