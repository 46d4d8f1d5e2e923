// magcal: every calibration method behind one name-based entry point, so
// that callers (and the Python layer) can expose them uniformly.
// docs/methods.md.
#pragma once

#include <Eigen/Core>
#include <cstring>
#include <limits>
#include <utility>

#include "magcal/methods/als.hpp"
#include "magcal/methods/auto.hpp"
#include "magcal/methods/minmax.hpp"
#include "magcal/methods/sphere.hpp"
#include "magcal/quality/coverage.hpp"
#include "magcal/quality/diagnostics.hpp"
#include "magcal/paper/paper_fit.hpp"
#include "magcal/methods/li_griffiths.hpp"
#include "magcal/methods/reduced2d.hpp"
#include "magcal/methods/refine.hpp"
#include "magcal/methods/scale_free.hpp"
#include "magcal/quality/uncertainty.hpp"

namespace magcal {

/// The calibration methods (docs/methods.md has one section each).
enum class Method : int {
  minmax = 0,     ///< per-axis offset and scale (baselines.hpp)
  sphere,         ///< hard iron only (baselines.hpp)
  li_griffiths,   ///< ellipsoid-specific direct fit (li_griffiths.hpp)
  als,            ///< adjusted least squares (als.hpp)
  ga,             ///< the paper: GA over the plane, fitness Eq. 22 (fit.hpp)
  ga_scale_free,  ///< the GA with ScaleFreeFitness (scale_free_fitness.hpp)
  automatic,      ///< "auto" (auto_fit.hpp)
};

constexpr int kMethodCount = 7;

/// The method's name as users write it: "minmax", "sphere", "li-griffiths",
/// "als", "ga", "ga-scale-free", "auto".
inline const char* method_name(Method m) {
  switch (m) {
    case Method::minmax: return "minmax";
    case Method::sphere: return "sphere";
    case Method::li_griffiths: return "li-griffiths";
    case Method::als: return "als";
    case Method::ga: return "ga";
    case Method::ga_scale_free: return "ga-scale-free";
    case Method::automatic: return "auto";
  }
  return "unknown";
}

/// Parses a name of method_name(); false (and `out` untouched) if unknown.
inline bool parse_method(const char* name, Method& out) {
  if (!name) return false;
  for (int i = 0; i < kMethodCount; ++i)
    if (std::strcmp(name, method_name(static_cast<Method>(i))) == 0) {
      out = static_cast<Method>(i);
      return true;
    }
  return false;
}

/// Options of fit_method. Member defaults reproduce each method's own
/// entry point.
struct MethodSettings {
  FitSettings fit;                          ///< field and the Eq. 21 solver path
  GaSettings ga = GaSettings::paper();     ///< for ga and ga-scale-free
  PlaneQuality quality = PlaneQuality::sampson;  ///< for ga-scale-free
  /// For ga-scale-free: polish the GA's best plane (polish_plane).
  bool polish = true;
  AlsSettings als;                         ///< for als and auto
  RefineSettings refinement;               ///< for `refine` and auto
  /// Refine the method's result geometrically (refine.hpp). auto always does.
  bool refine = false;
  /// Refuse samples that span a single plane, whatever the method
  /// (check_not_planar, coverage.hpp): ErrorCode::degenerate instead of a
  /// 3-D calibration those samples do not determine.
  bool refuse_planar = true;
  /// For auto: choose between noise in the sensor and noise in the field by
  /// Vuong's likelihood-ratio test (AutoSettings::select_noise_frame).
  bool select_noise_frame = true;
};

/// Former name of MethodSettings (kept for one release).
using MethodOptions = MethodSettings;

/// The AutoSettings of fit_method(X, Method::automatic, opt): field, ALS,
/// refinement, refuse_planar and select_noise_frame from `opt`, the other
/// members at their defaults.
inline AutoSettings auto_settings(const MethodSettings& opt) {
  AutoSettings set;
  set.fit = opt.fit;
  set.refine = opt.refinement;
  set.als = opt.als;
  set.refuse_planar = opt.refuse_planar;
  set.select_noise_frame = opt.select_noise_frame;
  return set;
}

namespace detail {

/// Whether solve_als with `set` computes what check_not_planar's own solve
/// (default AlsSettings) does, so one solve can serve both.
inline bool default_als(const AlsSettings& set) {
  return !(set.noise_sigma > 0) && set.max_evaluations == AlsSettings{}.max_evaluations;
}

}  // namespace detail

/// Fits samples (rows of an N x 3 matrix) with the named method and returns
/// a FitReport. For the methods without an intersecting plane `plane` keeps
/// its default, `lambda` is NaN and `k` is normalised as
/// k . m(x) = ||G (x - b)||^2 / field^2 - 1; the norm statistics are exact.
/// The samples are conditioned once for the planarity check and the method,
/// and `als` reuses the check's ALS solve when its AlsSettings are the
/// defaults; the results are those of the method's own entry point.
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_method(const Eigen::MatrixBase<Derived>& X, Method m,
                                     const MethodSettings& opt = {}) {
  if (m == Method::automatic) {
    auto a = run_auto<Scalar>(X, auto_settings(opt));
    if (!a) return a.error();
    return std::move(a.value().report);
  }
  Result<FitReport<Scalar>> r = make_error(ErrorCode::invalid_argument, "unknown method");
  if (m == Method::minmax) {
    // minmax reads the samples, not J^T J: condition them for the check only.
    if (opt.refuse_planar) {
      const auto cs = condition_samples<Scalar>(X);
      if (!cs) return cs.error();
      if (const Error e = check_not_planar(cs.value())) return e;
    }
    r = fit_minmax<Scalar>(X, opt.fit);
  } else {
    const auto cs = condition_samples<Scalar>(X);
    if (!cs) return cs.error();
    // check_not_planar(cs) with its ALS solve kept for `als`.
    Result<AlsSolution<Scalar>> als =
        make_error(ErrorCode::invalid_argument, "ALS not solved");
    if (opt.refuse_planar) {
      als = solve_als(cs.value());
      if (als)
        if (const Error e = check_not_planar<Scalar>(cs.value(), als->noise_sigma)) return e;
    }
    switch (m) {
      case Method::sphere: r = fit_sphere(cs.value(), opt.fit); break;
      case Method::li_griffiths: r = fit_li_griffiths(cs.value(), opt.fit); break;
      case Method::als:
        r = opt.refuse_planar && detail::default_als(opt.als)
                ? fit_als(cs.value(), als, opt.fit)
                : fit_als(cs.value(), opt.fit, opt.als);
        break;
      case Method::ga: r = fit_ga(cs.value(), opt.ga, opt.fit); break;
      case Method::ga_scale_free:
        r = fit_ga_scale_free(cs.value(), opt.ga, opt.fit, opt.quality, opt.polish);
        break;
      default: break;
    }
    if (r) detail::exact_norm_stats(r.value(), X);
  }
  if (!r || !opt.refine) return r;
  // Keep what the method learned (plane, GA history), replace the calibration.
  const auto ref = magcal::refine(X, r->calibration, opt.refinement);
  if (!ref) return ref.error();
  FitReport<Scalar> rep = std::move(r.value());
  rep.calibration = ref->calibration;
  rep.k = calibration_to_coefficients(rep.calibration);
  rep.lambda = std::numeric_limits<Scalar>::quiet_NaN();
  detail::exact_norm_stats(rep, X);
  return rep;
}

/// fit_method with the method given by name; ErrorCode::invalid_argument for
/// an unknown name.
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_method(const Eigen::MatrixBase<Derived>& X, const char* name,
                                     const MethodSettings& opt = {}) {
  Method m = Method::automatic;
  if (!parse_method(name, m))
    return make_error(ErrorCode::invalid_argument,
                      "unknown method; use minmax, sphere, li-griffiths, als, ga, ga-scale-free "
                      "or auto");
  return fit_method<Scalar>(X, m, opt);
}

}  // namespace magcal
