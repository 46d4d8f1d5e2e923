// magcal Python bindings: definitions of kernels_methods.hpp, included only by
// kernels_methods_double.cpp and kernels_methods_float.cpp.
#pragma once

#include <utility>

#include "kernels_methods.hpp"

namespace magcal_py {

template <class S, class T>
magcal::Result<MethodFit<S>> fit_method_rows(const RowsMap<T>& X, magcal::Method method,
                                             const magcal::MethodSettings& opt, bool diagnose) {
  MethodFit<S> out;
  if (method == magcal::Method::automatic) {
    const auto a = magcal::run_auto<S>(X, magcal::auto_settings(opt));
    if (!a) return a.error();
    out.report = a->report;
    out.is_auto = true;
    out.model = a->model;
    out.polished = a->polished && a->model == magcal::AutoModel::refined;
    out.noise_frame = a->noise_frame;
    out.noise_frames = a->noise_frames;
    if (diagnose) {
      out.diagnostics = magcal::diagnose(X, a.value());
      out.diagnosed = true;
    }
    return out;
  }
  auto r = magcal::fit_method<S>(X, method, opt);
  if (!r) return r.error();
  out.report = std::move(r.value());
  if (diagnose) {
    out.diagnostics = magcal::diagnose<S>(X, opt.fit);
    out.diagnosed = true;
  }
  return out;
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
  template magcal::Result<MethodFit<S>> fit_method_rows<S, T>(                              \
      const RowsMap<T>&, magcal::Method, const magcal::MethodSettings&, bool);              \
  template magcal::Error check_not_planar_rows<S, T>(const RowsMap<T>&);                  \
  template magcal::Result<magcal::Calibration2D<S>> fit_reduced_2d_rows<S, T>(             \
      const RowsMap<T>&, double);

}  // namespace magcal_py
