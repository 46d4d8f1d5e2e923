// magcal Python bindings: the C++ calls the bindings make, compiled once per
// Scalar in kernels_double.cpp / kernels_float.cpp (explicit instantiations)
// so the binding files stay light and the two Scalars build in parallel.
#pragma once

#include <Eigen/Core>

#include "magcal/paper/paper_fit.hpp"

namespace magcal_py {

/// Rows of an (N, 3) NumPy array seen in place: any storage order, any
/// positive strides that are whole elements (e.g. X[::2], Fortran order).
/// magcal::SampleMap, the sample type of the "map" group of the compiled
/// instances (magcal::instances), which this module links.
template <class T>
using RowsMap = magcal::SampleMap<T>;

/// lambda of Eq. 21 in input units for each row of `normals` into out[i]
/// (NaN for a plane without a solution); an error when the samples cannot
/// be conditioned. `reference` selects the 10x10 solve over PlaneSolver.
template <class S, class T>
magcal::Error plane_lambda_rows(const RowsMap<T>& X, const RowsMap<double>& normals,
                                bool reference, double* out);

/// Benchmark hook (magcal._core._bench_plane_lambda): conditions X and builds
/// the PlaneSolver once, then times `repeats` calls of the batched kernel
/// PlaneSolver<S>::lambda_batch over all `normals` (packed Vector3d, as the
/// C++ benchmark passes them), seconds[r] for call r. No Python, no
/// conversion to input units inside the timed region.
template <class S>
magcal::Error bench_lambda_batch_rows(const RowsMap<double>& X, const RowsMap<double>& normals,
                                      int repeats, double* seconds);

#define MAGCAL_PY_DECLARE_KERNELS(S, T)                                                    \
  extern template magcal::Error plane_lambda_rows<S, T>(const RowsMap<T>&,                 \
                                                        const RowsMap<double>&, bool, double*);

MAGCAL_PY_DECLARE_KERNELS(double, double)
MAGCAL_PY_DECLARE_KERNELS(double, float)
MAGCAL_PY_DECLARE_KERNELS(float, double)
MAGCAL_PY_DECLARE_KERNELS(float, float)
extern template magcal::Error bench_lambda_batch_rows<double>(const RowsMap<double>&,
                                                              const RowsMap<double>&, int, double*);
extern template magcal::Error bench_lambda_batch_rows<float>(const RowsMap<double>&,
                                                             const RowsMap<double>&, int, double*);

}  // namespace magcal_py
