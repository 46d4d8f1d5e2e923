// magcal: is a calibration trustworthy? Coverage, residuals, conditioning
// and agreement between methods, combined into a verdict with a reason a
// person can act on. docs/methods.md, "Diagnostics".
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>

#include "magcal/methods/auto.hpp"
#include "magcal/quality/coverage.hpp"
#include "magcal/detail/jacobi.hpp"
#include "magcal/quality/uncertainty.hpp"

namespace magcal {

/// The verdict of diagnose().
enum class Verdict : int {
  good = 0,       ///< well covered, consistent, determined
  poor_coverage,  ///< determined, but some orientations are missing: expect larger errors
  degenerate,     ///< a 3-D calibration is not determined by these samples
  poor_fit,       ///< the samples are not near one ellipsoid (outliers, changing field)
};

/// "good", "poor coverage", "degenerate", "poor fit".
inline const char* verdict_name(Verdict v) {
  switch (v) {
    case Verdict::good: return "good";
    case Verdict::poor_coverage: return "poor coverage";
    case Verdict::degenerate: return "degenerate";
    case Verdict::poor_fit: return "poor fit";
  }
  return "unknown";
}

/// Thresholds of the verdict (member defaults, tuned on bench data:
/// docs/methods.md, "Diagnostics").
struct DiagnosticsSettings {
  /// Below: poor coverage. sqrt(lambda_min / lambda_max) of the sample
  /// covariance is 1 for full coverage, 0.5 for a hemisphere, ~0.25 for a
  /// vehicle tilting +-20 deg.
  double min_flatness = 0.45;
  /// Below: poor coverage (of the 26 direction cells of coverage_cells).
  int min_cells = 20;
  /// Above: poor coverage. Largest hard-iron difference between the
  /// algebraic fits (ALS, Li-Griffiths) and the refined fit, / mean radius.
  double max_disagreement = 0.05;
  /// Above: poor fit. RMS geometric distance (residual_rms) / mean radius.
  double max_residual = 0.05;
  /// Below: degenerate. Out-of-plane spread of the samples (sqrt of the
  /// smallest covariance eigenvalue) over the noise level: when the samples'
  /// thickness is mostly noise they span a single plane.
  double min_thickness_over_noise = 3.0;
  /// Above: degenerate. Condition of the refinement's scaled normal matrix.
  double max_condition = 1e5;
  /// Attitudes of the predicted heading error.
  UncertaintySettings uncertainty;
};

/// Everything diagnose() measured, and its verdict.
template <class Scalar>
struct Diagnostics {
  Verdict verdict = Verdict::degenerate;
  char reason[400] = {};  ///< a sentence: what is wrong and what to do
  const char* message() const { return reason; }

  std::int64_t n_samples = 0;
  // Coverage.
  Scalar flatness = 0;  ///< sqrt(lambda_min / lambda_max) of the sample covariance
  Vector3<Scalar> thin_axis = Vector3<Scalar>::Zero();  ///< eigenvector of lambda_min (sensor axes)
  Scalar thickness = 0;  ///< sqrt(lambda_min), input units
  int cells_hit = 0;     ///< direction cells (of cells_total) hit by calibrated samples
  int cells_total = 26;
  std::uint32_t cell_mask = 0;  ///< bit i: cell i of coverage_cell_direction(i) hit
  Vector3<Scalar> mean_direction = Vector3<Scalar>::Zero();  ///< mean calibrated unit vector
  // Fit.
  Scalar residual_rms = 0;       ///< RMS residual of the refined fit (AutoFit::refined: calibrated-frame when noise_frame is field, else orthogonal when polished, else Sampson), input units
  Scalar residual_relative = 0;  ///< residual_rms / mean radius
  Scalar radius = 0;             ///< mean radius of the fitted ellipsoid, input units
  Scalar noise_sigma = 0;        ///< noise estimate, input units
  Scalar condition = std::numeric_limits<Scalar>::infinity();
  Scalar disagreement = std::numeric_limits<Scalar>::quiet_NaN();  ///< / radius
  Scalar heading_rms_deg = std::numeric_limits<Scalar>::quiet_NaN();  ///< predicted
  CalibrationUncertainty<Scalar> uncertainty;
  /// The auto calibration, when one was determined (verdict != degenerate).
  bool has_calibration = false;
  Calibration<Scalar> calibration;
};

namespace detail {

inline const char* axis_name(int i) { return i == 0 ? "x" : (i == 1 ? "y" : "z"); }

template <class Scalar>
int dominant_axis(const Vector3<Scalar>& v) {
  int k = 0;
  v.cwiseAbs().maxCoeff(&k);
  return k;
}

}  // namespace detail

/// Diagnoses samples (rows of an N x 3 matrix): runs the auto pipeline
/// (auto_fit.hpp), then measures
///  - coverage: flatness sqrt(lambda_min / lambda_max) of the sample
///    covariance and its thin axis; the coverage cells hit by the calibrated
///    directions; the mean calibrated direction;
///  - residual spread: RMS geometric distance (orthogonal or Sampson) relative to the radius;
///  - the condition of the problem: of the refinement's normal matrix, and
///    the thickness of the cloud relative to the noise (ALS estimate), as
///    check_not_planar (coverage.hpp);
///  - disagreement: the largest hard-iron difference between ALS,
///    Li-Griffiths and the refined fit, relative to the radius;
///  - the predicted heading error (uncertainty.hpp);
/// and combines them into a verdict with an actionable reason. Samples that
/// span only a plane are `degenerate` and carry no 3-D calibration (see
/// fit_reduced_2d for the model such data determine). Never fails: errors
/// become a degenerate verdict whose reason is the error's sentence.
template <class Scalar, class Derived>
Diagnostics<Scalar> diagnose(const Eigen::MatrixBase<Derived>& X, const FitSettings& opt = {},
                             const DiagnosticsSettings& set = {}) {
  AutoSettings as;
  as.fit = opt;
  as.refuse_planar = false;  // judged below, with the numbers in the reason
  const auto af = run_auto<Scalar>(X, as);
  if (!af) {
    Diagnostics<Scalar> d;
    d.n_samples = static_cast<std::int64_t>(X.rows());
    const bool planar = af.code() == ErrorCode::degenerate;
    d.verdict = af.code() == ErrorCode::not_ellipsoid ? Verdict::poor_fit : Verdict::degenerate;
    format_error(af.error(), d.reason, sizeof(d.reason));
    if (planar) {
      const std::size_t len = std::strlen(d.reason);
      std::snprintf(d.reason + len, sizeof(d.reason) - len, "%s",
                    "; fit_reduced_2d gives the hard iron and 2-D soft iron in the rotation plane");
    }
    return d;
  }
  return diagnose(X, af.value(), set);
}

/// diagnose() on an auto pipeline already run on the same samples X (e.g.
/// with other AutoSettings), so that a caller who wants both the auto
/// calibration and its verdict runs the pipeline once. The measurements
/// describe the refinement (AutoFit::refined) when there is one, also when
/// the pipeline reported the Li-Griffiths fit of a single ellipse (whose
/// verdict is degenerate).
template <class Scalar, class Derived>
Diagnostics<Scalar> diagnose(const Eigen::MatrixBase<Derived>& X, const AutoFit<Scalar>& a,
                             const DiagnosticsSettings& set = {}) {
  Diagnostics<Scalar> d;
  d.n_samples = static_cast<std::int64_t>(X.rows());
  const ConditionedScatter<Scalar>& cs = a.scatter;
  const CloudShape<Scalar> shape = cloud_shape(cs);
  d.flatness = shape.flatness;
  d.thin_axis = shape.thin_axis;
  d.thickness = shape.thickness;
  const Calibration<Scalar>& cal = a.has_refined ? a.refined.calibration : a.report.calibration;
  const CellCoverage<Scalar> cells = coverage_cells(X, cal);
  d.cell_mask = cells.mask;
  d.cells_hit = cells.hit;
  d.mean_direction = cells.mean_direction;
  d.radius = cal.mean_radius();
  if (a.has_refined) {
    d.residual_rms = a.refined.rms();
    d.uncertainty = calibration_uncertainty(a.refined, set.uncertainty);
    d.condition = d.uncertainty.condition;
    d.heading_rms_deg = d.uncertainty.heading_rms_deg;
  }
  d.residual_relative = d.radius > 0 ? d.residual_rms / d.radius : Scalar(0);
  d.noise_sigma = a.noise_sigma > 0 ? a.noise_sigma : d.uncertainty.sigma;
  {
    Scalar dis = 0;
    const Calibration<Scalar>* c[3] = {a.has_als ? &a.als : nullptr,
                                       a.has_li_griffiths ? &a.li_griffiths : nullptr, &cal};
    for (int i = 0; i < 3; ++i)
      for (int j = i + 1; j < 3; ++j)
        if (c[i] && c[j]) {
          const Scalar v = (c[i]->b - c[j]->b).norm();
          if (v > dis) dis = v;
        }
    d.disagreement = d.radius > 0 ? dis / d.radius : Scalar(0);
  }

  const int thin = detail::dominant_axis<Scalar>(d.thin_axis);
  const int o1 = (thin + 1) % 3, o2 = (thin + 2) % 3;
  const Scalar thick_ratio = d.noise_sigma > 0 ? d.thickness / d.noise_sigma
                                               : std::numeric_limits<Scalar>::infinity();
  char* out = d.reason;
  const std::size_t cap = sizeof(d.reason);
  if (!a.has_refined || !d.uncertainty.determined ||
      thick_ratio < static_cast<Scalar>(set.min_thickness_over_noise) ||
      d.condition > static_cast<Scalar>(set.max_condition)) {
    d.verdict = Verdict::degenerate;
    std::snprintf(out, cap,
                  "the samples span only a plane (thickness along the sensor's %s axis %.2g, "
                  "%.1f times the noise): a 3-D calibration is not determined; also rotate the "
                  "sensor about its %s and %s axes, or use fit_reduced_2d (hard iron and 2-D "
                  "soft iron in the rotation plane)",
                  detail::axis_name(thin), static_cast<double>(d.thickness),
                  static_cast<double>(thick_ratio), detail::axis_name(o1), detail::axis_name(o2));
    return d;
  }
  d.has_calibration = true;
  d.calibration = cal;
  if (d.residual_relative > static_cast<Scalar>(set.max_residual)) {
    d.verdict = Verdict::poor_fit;
    std::snprintf(out, cap,
                  "the samples scatter by %.1f%% of the radius around the best ellipsoid: the "
                  "field changed during the recording, or there are outliers or magnetic "
                  "disturbances; record again away from iron and currents",
                  100 * static_cast<double>(d.residual_relative));
    return d;
  }
  const bool flat = d.flatness < static_cast<Scalar>(set.min_flatness);
  const bool few_cells = d.cells_hit < set.min_cells;
  const bool disagree = d.disagreement > static_cast<Scalar>(set.max_disagreement);
  if (flat || few_cells || disagree) {
    d.verdict = Verdict::poor_coverage;
    const int len = std::snprintf(
        out, cap, "%d of %d direction cells hit, flatness %.2f, methods disagree by %.1f%%: ",
        d.cells_hit, d.cells_total, static_cast<double>(d.flatness),
        100 * static_cast<double>(d.disagreement));
    char* p = out + (len > 0 ? len : 0);
    const std::size_t rest = cap - static_cast<std::size_t>(len > 0 ? len : 0);
    const Scalar mlen = d.mean_direction.norm();
    if (flat) {
      std::snprintf(p, rest,
                    "the samples are thin along the sensor's %s axis; also rotate the sensor "
                    "about its %s and %s axes (tilt it well beyond the current range)",
                    detail::axis_name(thin), detail::axis_name(o1), detail::axis_name(o2));
    } else if (mlen > Scalar(0.25)) {
      const int k = detail::dominant_axis<Scalar>(d.mean_direction);
      const char sign = d.mean_direction[k] > 0 ? '-' : '+';
      std::snprintf(p, rest,
                    "the field never pointed along the sensor's %c%s axis; turn the sensor over "
                    "(rotate it 180 deg about its %s or %s axis) while recording",
                    sign, detail::axis_name(k), detail::axis_name((k + 1) % 3),
                    detail::axis_name((k + 2) % 3));
    } else {
      std::snprintf(p, rest,
                    "rotate the sensor through more orientations (all faces up and down)");
    }
    return d;
  }
  d.verdict = Verdict::good;
  std::snprintf(out, cap,
                "good: %d of %d direction cells hit, residual %.2f%% of the radius, predicted "
                "heading error %.2f deg RMS at tilts up to %.0f deg",
                d.cells_hit, d.cells_total, 100 * static_cast<double>(d.residual_relative),
                static_cast<double>(d.heading_rms_deg),
                set.uncertainty.heading.max_tilt_deg);
  return d;
}

}  // namespace magcal
