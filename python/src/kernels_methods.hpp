// magcal Python bindings: magcal::fit_method (methods/registry.hpp), compiled once per Scalar in
// kernels_methods_double.cpp / kernels_methods_float.cpp (explicit
// instantiations), separate from kernels_*.cpp so that no translation unit
// holds more than one heavy template family.
#pragma once

#include "kernels.hpp"
#include "magcal/instances.hpp"
#include "magcal/quality/diagnostics.hpp"
#include "magcal/methods/registry.hpp"

namespace magcal_py {

// The calls below are declared extern by magcal/instances.hpp
// (MAGCAL_EXTERN_INSTANCES_MAP, from the magcal_instances target), so these
// wrappers compile in seconds; the work is in the library's objects.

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

}  // namespace magcal_py
