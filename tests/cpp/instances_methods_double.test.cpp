// Explicit instantiations of the method entry points for double (declared
// extern in methods_instances.hpp).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "methods_instances.hpp"

namespace magcal {
MAGCAL_TEST_INSTANCES_METHODS(, double)
}  // namespace magcal
