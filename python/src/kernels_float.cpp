// magcal Python bindings: the core's calls computed in float (dtype="float32").
#include "kernels_impl.hpp"

namespace magcal_py {
MAGCAL_PY_INSTANTIATE_KERNELS(float, double)
MAGCAL_PY_INSTANTIATE_KERNELS(float, float)
MAGCAL_PY_INSTANTIATE_BENCH(float)
}  // namespace magcal_py
