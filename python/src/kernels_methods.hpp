// magcal Python bindings: magcal::fit_method (methods.hpp) and
// magcal::diagnose (diagnostics.hpp), compiled once per Scalar in
// kernels_methods_double.cpp / kernels_methods_float.cpp (explicit
// instantiations), separate from kernels_*.cpp so that no translation unit
// holds more than one heavy template family.
#pragma once

#include "kernels.hpp"
#include "magcal/quality/diagnostics.hpp"
#include "magcal/methods/registry.hpp"

namespace magcal_py {

/// What fit_method_rows computed: the method's report, for auto which model
/// run_auto reported (AutoFit::model), and, when asked for, diagnose()'s
/// verdict on the same samples.
template <class S>
struct MethodFit {
  magcal::FitReport<S> report;
  bool is_auto = false;
  magcal::AutoModel model = magcal::AutoModel::refined;  ///< valid when is_auto
  bool polished = false;  ///< AutoFit::polished, for the refined model
  magcal::NoiseFrame noise_frame = magcal::NoiseFrame::sensor;  ///< AutoFit::noise_frame
  magcal::NoiseFrameComparison<S> noise_frames;                 ///< AutoFit::noise_frames
  bool diagnosed = false;
  magcal::Diagnostics<S> diagnostics;
};

/// magcal::fit_method on samples, computed in S, samples read as T; with
/// `diagnose`, also magcal::diagnose (same field, default thresholds). For
/// auto the pipeline runs once (run_auto with auto_settings(opt)) and
/// diagnose judges that run.
template <class S, class T>
magcal::Result<MethodFit<S>> fit_method_rows(const RowsMap<T>& X, magcal::Method method,
                                             const magcal::MethodSettings& opt, bool diagnose);

/// magcal::check_not_planar on the conditioned samples (ALS noise estimate),
/// computed in S: no error, degenerate for samples spanning a single plane,
/// or condition_samples' error.
template <class S, class T>
magcal::Error check_not_planar_rows(const RowsMap<T>& X);

/// magcal::fit_reduced_2d on samples, computed in S, samples read as T.
template <class S, class T>
magcal::Result<magcal::Calibration2D<S>> fit_reduced_2d_rows(const RowsMap<T>& X, double field);

#define MAGCAL_PY_DECLARE_METHOD_KERNELS(S, T)                                              \
  extern template magcal::Result<MethodFit<S>> fit_method_rows<S, T>(                       \
      const RowsMap<T>&, magcal::Method, const magcal::MethodSettings&, bool);              \
  extern template magcal::Error check_not_planar_rows<S, T>(const RowsMap<T>&);           \
  extern template magcal::Result<magcal::Calibration2D<S>> fit_reduced_2d_rows<S, T>(      \
      const RowsMap<T>&, double);

MAGCAL_PY_DECLARE_METHOD_KERNELS(double, double)
MAGCAL_PY_DECLARE_METHOD_KERNELS(double, float)
MAGCAL_PY_DECLARE_METHOD_KERNELS(float, double)
MAGCAL_PY_DECLARE_METHOD_KERNELS(float, float)

}  // namespace magcal_py
