// magcal Python bindings: magcal::fit_method (methods/registry.hpp), compiled once per Scalar in
// kernels_methods_double.cpp / kernels_methods_float.cpp (explicit
// instantiations), separate from kernels_*.cpp so that no translation unit
// holds more than one heavy template family.
#pragma once

#include "kernels.hpp"
#include "magcal/quality/diagnostics.hpp"
#include "magcal/methods/registry.hpp"

namespace magcal_py {

/// magcal::fit_method on samples, computed in S, samples read as T.
template <class S, class T>
magcal::Result<magcal::MethodFit<S>> fit_method_rows(const RowsMap<T>& X, magcal::Method method,
                                                     const magcal::MethodSettings& opt);

/// magcal::check_not_planar on the conditioned samples (ALS noise estimate),
/// computed in S: no error, degenerate for samples spanning a single plane,
/// or condition_samples' error.
template <class S, class T>
magcal::Error check_not_planar_rows(const RowsMap<T>& X);

/// magcal::fit_reduced_2d on samples, computed in S, samples read as T.
template <class S, class T>
magcal::Result<magcal::Calibration2D<S>> fit_reduced_2d_rows(const RowsMap<T>& X, double field);

#define MAGCAL_PY_DECLARE_METHOD_KERNELS(S, T)                                              \
  extern template magcal::Result<magcal::MethodFit<S>> fit_method_rows<S, T>(               \
      const RowsMap<T>&, magcal::Method, const magcal::MethodSettings&);                    \
  extern template magcal::Error check_not_planar_rows<S, T>(const RowsMap<T>&);           \
  extern template magcal::Result<magcal::Calibration2D<S>> fit_reduced_2d_rows<S, T>(      \
      const RowsMap<T>&, double);

MAGCAL_PY_DECLARE_METHOD_KERNELS(double, double)
MAGCAL_PY_DECLARE_METHOD_KERNELS(double, float)
MAGCAL_PY_DECLARE_METHOD_KERNELS(float, double)
MAGCAL_PY_DECLARE_METHOD_KERNELS(float, float)

}  // namespace magcal_py
