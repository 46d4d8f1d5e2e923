// magcal Python bindings: the core's calls computed in double.
#include "kernels_impl.hpp"

namespace magcal_py {
MAGCAL_PY_INSTANTIATE_KERNELS(double, double)
MAGCAL_PY_INSTANTIATE_KERNELS(double, float)
MAGCAL_PY_INSTANTIATE_BENCH(double)
}  // namespace magcal_py
