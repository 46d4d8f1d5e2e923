// magcal Python bindings: definitions of kernels_methods.hpp, included only by
// kernels_methods_double.cpp and kernels_methods_float.cpp.
#pragma once

#include "kernels_methods.hpp"

namespace magcal_py {

template <class S, class T>
magcal::Result<magcal::MethodFit<S>> fit_method_rows(const RowsMap<T>& X, magcal::Method method,
                                                     const magcal::MethodSettings& opt) {
  return magcal::fit_method<S>(X, method, opt);
}

template <class S, class T>
magcal::Error check_not_planar_rows(const RowsMap<T>& X) {
  const auto cs = magcal::condition_samples<S>(X);
  if (!cs) return cs.error();
  return magcal::check_not_planar(cs.value());
}

template <class S, class T>
magcal::Result<magcal::Calibration2D<S>> fit_reduced_2d_rows(const RowsMap<T>& X, double field) {
  return magcal::fit_reduced_2d<S>(X, static_cast<S>(field));
}

#define MAGCAL_PY_INSTANTIATE_METHOD_KERNELS(S, T)                                          \
  template magcal::Result<magcal::MethodFit<S>> fit_method_rows<S, T>(                      \
      const RowsMap<T>&, magcal::Method, const magcal::MethodSettings&);                    \
  template magcal::Error check_not_planar_rows<S, T>(const RowsMap<T>&);                  \
  template magcal::Result<magcal::Calibration2D<S>> fit_reduced_2d_rows<S, T>(             \
      const RowsMap<T>&, double);

}  // namespace magcal_py
