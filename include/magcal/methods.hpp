// magcal: every calibration method behind one name-based entry point, so
// that callers (and the Python layer) can expose them uniformly.
// docs/methods.md.
#pragma once

#include <Eigen/Core>
#include <cstring>
#include <limits>

#include "magcal/als.hpp"
#include "magcal/auto_fit.hpp"
#include "magcal/baselines.hpp"
#include "magcal/coverage.hpp"
#include "magcal/diagnostics.hpp"
#include "magcal/fit.hpp"
#include "magcal/li_griffiths.hpp"
#include "magcal/reduced2d.hpp"
#include "magcal/refine.hpp"
#include "magcal/scale_free_fitness.hpp"
#include "magcal/uncertainty.hpp"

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
struct MethodOptions {
  FitOptions fit;                          ///< field and the Eq. 21 solver path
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
};

/// Fits samples (rows of an N x 3 matrix) with the named method and returns
/// a FitReport. For the methods without an intersecting plane `plane` keeps
/// its default, `lambda` is NaN and `k` is normalised as
/// k . m(x) = ||G (x - b)||^2 / field^2 - 1; the norm statistics are exact.
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_method(const Eigen::MatrixBase<Derived>& X, Method m,
                                     const MethodOptions& opt = {}) {
  if (opt.refuse_planar && m != Method::automatic) {
    const auto cs = condition_samples<Scalar>(X);
    if (!cs) return cs.error();
    if (const Error e = check_not_planar(cs.value())) return e;
  }
  Result<FitReport<Scalar>> r = make_error(ErrorCode::invalid_argument, "unknown method");
  switch (m) {
    case Method::minmax: r = fit_minmax<Scalar>(X, opt.fit); break;
    case Method::sphere: r = fit_sphere<Scalar>(X, opt.fit); break;
    case Method::li_griffiths: r = fit_li_griffiths<Scalar>(X, opt.fit); break;
    case Method::als: r = fit_als<Scalar>(X, opt.fit, opt.als); break;
    case Method::ga: r = fit_ga<Scalar>(X, opt.ga, opt.fit); break;
    case Method::ga_scale_free:
      r = fit_ga_scale_free<Scalar>(X, opt.ga, opt.fit, opt.quality, opt.polish);
      break;
    case Method::automatic: {
      AutoSettings set;
      set.fit = opt.fit;
      set.refine = opt.refinement;
      set.als = opt.als;
      set.refuse_planar = opt.refuse_planar;
      auto a = run_auto<Scalar>(X, set);
      if (!a) return a.error();
      return std::move(a.value().report);
    }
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
                                     const MethodOptions& opt = {}) {
  Method m = Method::automatic;
  if (!parse_method(name, m))
    return make_error(ErrorCode::invalid_argument,
                      "unknown method; use minmax, sphere, li-griffiths, als, ga, ga-scale-free "
                      "or auto");
  return fit_method<Scalar>(X, m, opt);
}

}  // namespace magcal
