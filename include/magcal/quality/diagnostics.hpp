// magcal: is a calibration trustworthy? Coverage, residuals, conditioning
// and agreement between methods, combined into a verdict with a reason a
// person can act on. Judging is a stage after fitting: diagnose() measures
// the calibration it is given and never fits. docs/methods.md, "Diagnostics".
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <optional>

#include "magcal/methods/refine.hpp"
#include "magcal/quality/coverage.hpp"
#include "magcal/quality/uncertainty.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// The verdict of diagnose().
enum class Verdict : int {
  good = 0,       ///< well covered, consistent, determined
  poor_coverage,  ///< determined, but some orientations are missing: expect larger errors
  degenerate,     ///< a 3-D calibration is not determined by these samples
  poor_fit,       ///< the samples are not near one ellipsoid (outliers, changing field)
};

template <>
struct EnumNames<Verdict> {
  static constexpr EnumName<Verdict> table[] = {{Verdict::good, "good"},
                                                {Verdict::poor_coverage, "poor coverage"},
                                                {Verdict::degenerate, "degenerate"},
                                                {Verdict::poor_fit, "poor fit"}};
};

/// "good", "poor coverage", "degenerate", "poor fit": name_of.
inline const char* verdict_name(Verdict v) { return name_of(v); }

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

/// Everything diagnose() measured about one calibration, and its verdict.
template <class Scalar>
struct Diagnostics {
  Verdict verdict = Verdict::degenerate;
  /// A sentence: what is wrong and what to do (or, when good, the figures);
  /// it does not repeat the verdict. Fixed size, no heap.
  char reason[400] = {};
  const char* message() const { return reason; }
  /// Whether the result must be flagged to the user (a warning in Python):
  /// the samples do not determine the 3-D calibration.
  bool warns() const { return verdict == Verdict::degenerate; }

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
  /// RMS residual at the calibration, input units: of DiagnoseInputs::refined
  /// when given (its distance: for auto calibrated-frame when noise_frame is
  /// field, else orthogonal when polished, else Sampson), else the orthogonal
  /// distance.
  Scalar residual_rms = 0;
  Scalar residual_relative = 0;  ///< residual_rms / mean radius
  Scalar radius = 0;             ///< mean radius of the fitted ellipsoid, input units
  /// Noise estimate, input units: DiagnoseInputs::noise_sigma, else from the residual.
  Scalar noise_sigma = 0;
  /// Condition of the scaled Gauss-Newton normal matrix at the calibration.
  Scalar condition = std::numeric_limits<Scalar>::infinity();
  /// Largest hard-iron difference between the calibration and the
  /// alternatives (DiagnoseInputs::alternatives), / radius; NaN without them.
  Scalar disagreement = std::numeric_limits<Scalar>::quiet_NaN();
  Scalar heading_rms_deg = std::numeric_limits<Scalar>::quiet_NaN();  ///< predicted
  CalibrationUncertainty<Scalar> uncertainty;
};

/// What the fit learned that the judge can use (all optional): diagnose()
/// measures what it lacks at the calibration itself.
template <class Scalar>
struct DiagnoseInputs {
  /// An independent noise estimate (e.g. ALS's), input units.
  std::optional<Scalar> noise_sigma;
  /// The refinement that produced the calibration (its residual and normal
  /// matrix are the calibration's).
  std::optional<RefineResult<Scalar>> refined;
  /// Other fits of the same samples, for the disagreement.
  std::optional<Calibration<Scalar>> alternatives[2];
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


namespace detail {

/// The distance diagnose() measures a calibration's residual with when no
/// refinement is given: the exact orthogonal distance.
inline RefineSettings diagnosis_distance() {
  RefineSettings r;
  r.distance = RefineDistance::orthogonal;
  return r;
}

/// A verdict for samples or a calibration that cannot be judged: poor fit
/// for ErrorCode::not_ellipsoid, else degenerate; the reason is the error's
/// sentence (samples spanning a plane also get the reduced model's name).
template <class Scalar>
void diagnose_error(Diagnostics<Scalar>& d, const Error& e) {
  d.verdict = e.code == ErrorCode::not_ellipsoid ? Verdict::poor_fit : Verdict::degenerate;
  format_error(e, d.reason, sizeof(d.reason));
  if (e.code == ErrorCode::degenerate) {
    const std::size_t len = std::strlen(d.reason);
    std::snprintf(d.reason + len, sizeof(d.reason) - len, "%s",
                  "; fit_reduced_2d gives the hard iron and 2-D soft iron in the rotation plane");
  }
}

/// Coverage: the cloud's shape (flatness, thin axis, thickness) and the
/// direction cells the calibrated samples hit.
template <class Scalar, class Derived>
void measure_coverage(const Eigen::MatrixBase<Derived>& X, const ConditionedScatter<Scalar>& cs,
                      const Calibration<Scalar>& cal, Diagnostics<Scalar>& d) {
  const CloudShape<Scalar> shape = cloud_shape(cs);
  d.flatness = shape.flatness;
  d.thin_axis = shape.thin_axis;
  d.thickness = shape.thickness;
  const CellCoverage<Scalar> cells = coverage_cells(X, cal);
  d.cell_mask = cells.mask;
  d.cells_hit = cells.hit;
  d.mean_direction = cells.mean_direction;
  d.radius = cal.mean_radius();
}

/// The fit: residual, Gauss-Newton uncertainty (condition, predicted
/// heading error) and noise, from the refinement's measurements `r`.
template <class Scalar>
void measure_fit(const RefineResult<Scalar>& r, const DiagnoseInputs<Scalar>& in,
                 const DiagnosticsSettings& set, Diagnostics<Scalar>& d) {
  d.residual_rms = r.rms();
  d.uncertainty = calibration_uncertainty(r, set.uncertainty);
  d.condition = d.uncertainty.condition;
  d.heading_rms_deg = d.uncertainty.heading_rms_deg;
  d.residual_relative = d.radius > 0 ? d.residual_rms / d.radius : Scalar(0);
  d.noise_sigma = in.noise_sigma && *in.noise_sigma > 0 ? *in.noise_sigma : d.uncertainty.sigma;
}

/// Largest hard-iron difference between any two of the calibration and the
/// alternatives, / radius; NaN without alternatives.
template <class Scalar>
Scalar hard_iron_disagreement(const Calibration<Scalar>& cal, const DiagnoseInputs<Scalar>& in,
                              Scalar radius) {
  if (!in.alternatives[0] && !in.alternatives[1]) return std::numeric_limits<Scalar>::quiet_NaN();
  Scalar dis = 0;
  const Calibration<Scalar>* c[3] = {in.alternatives[0] ? &*in.alternatives[0] : nullptr,
                                     in.alternatives[1] ? &*in.alternatives[1] : nullptr, &cal};
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      if (c[i] && c[j]) {
        const Scalar v = (c[i]->b - c[j]->b).norm();
        if (v > dis) dis = v;
      }
  return radius > 0 ? dis / radius : Scalar(0);
}

/// The poor-coverage reason: what is missing, and which rotation adds it.
template <class Scalar>
void poor_coverage_reason(Diagnostics<Scalar>& d, bool flat, int thin) {
  char* out = d.reason;
  const std::size_t cap = sizeof(d.reason);
  const int o1 = (thin + 1) % 3, o2 = (thin + 2) % 3;
  const int len =
      std::isnan(d.disagreement)
          ? std::snprintf(out, cap, "%d of %d direction cells hit, flatness %.2f: ", d.cells_hit,
                          d.cells_total, static_cast<double>(d.flatness))
          : std::snprintf(out, cap,
                          "%d of %d direction cells hit, flatness %.2f, methods disagree by "
                          "%.1f%%: ",
                          d.cells_hit, d.cells_total, static_cast<double>(d.flatness),
                          100 * static_cast<double>(d.disagreement));
  char* p = out + (len > 0 ? len : 0);
  const std::size_t rest = cap - static_cast<std::size_t>(len > 0 ? len : 0);
  const Scalar mlen = d.mean_direction.norm();
  if (flat) {
    std::snprintf(p, rest,
                  "the samples are thin along the sensor's %s axis; also rotate the sensor "
                  "about its %s and %s axes (tilt it well beyond the current range)",
                  axis_name(thin), axis_name(o1), axis_name(o2));
  } else if (mlen > Scalar(0.25)) {
    const int k = dominant_axis<Scalar>(d.mean_direction);
    const char sign = d.mean_direction[k] > 0 ? '-' : '+';
    std::snprintf(p, rest,
                  "the field never pointed along the sensor's %c%s axis; turn the sensor over "
                  "(rotate it 180 deg about its %s or %s axis) while recording",
                  sign, axis_name(k), axis_name((k + 1) % 3), axis_name((k + 2) % 3));
  } else {
    std::snprintf(p, rest, "rotate the sensor through more orientations (all faces up and down)");
  }
}

/// The verdict from the measurements, with its reason: degenerate (not
/// determined), poor fit, poor coverage, else good, in that order.
template <class Scalar>
void judge(Diagnostics<Scalar>& d, const DiagnosticsSettings& set) {
  const int thin = dominant_axis<Scalar>(d.thin_axis);
  const int o1 = (thin + 1) % 3, o2 = (thin + 2) % 3;
  const Scalar thick_ratio = d.noise_sigma > 0 ? d.thickness / d.noise_sigma
                                               : std::numeric_limits<Scalar>::infinity();
  char* out = d.reason;
  const std::size_t cap = sizeof(d.reason);
  if (!d.uncertainty.determined || thick_ratio < static_cast<Scalar>(set.min_thickness_over_noise) ||
      d.condition > static_cast<Scalar>(set.max_condition)) {
    d.verdict = Verdict::degenerate;
    std::snprintf(out, cap,
                  "the samples span only a plane (thickness along the sensor's %s axis %.2g, "
                  "%.1f times the noise): a 3-D calibration is not determined; also rotate the "
                  "sensor about its %s and %s axes, or use fit_reduced_2d (hard iron and 2-D "
                  "soft iron in the rotation plane)",
                  axis_name(thin), static_cast<double>(d.thickness),
                  static_cast<double>(thick_ratio), axis_name(o1), axis_name(o2));
    return;
  }
  if (d.residual_relative > static_cast<Scalar>(set.max_residual)) {
    d.verdict = Verdict::poor_fit;
    std::snprintf(out, cap,
                  "the samples scatter by %.1f%% of the radius around the best ellipsoid: the "
                  "field changed during the recording, or there are outliers or magnetic "
                  "disturbances; record again away from iron and currents",
                  100 * static_cast<double>(d.residual_relative));
    return;
  }
  const bool flat = d.flatness < static_cast<Scalar>(set.min_flatness);
  const bool few_cells = d.cells_hit < set.min_cells;
  const bool disagree = d.disagreement > static_cast<Scalar>(set.max_disagreement);
  if (flat || few_cells || disagree) {
    d.verdict = Verdict::poor_coverage;
    poor_coverage_reason(d, flat, thin);
    return;
  }
  d.verdict = Verdict::good;
  std::snprintf(out, cap,
                "%d of %d direction cells hit, residual %.2f%% of the radius, predicted heading "
                "error %.2f deg RMS at tilts up to %.0f deg",
                d.cells_hit, d.cells_total, 100 * static_cast<double>(d.residual_relative),
                static_cast<double>(d.heading_rms_deg), set.uncertainty.heading.max_tilt_deg);
}

}  // namespace detail

/// Judges `calibration` of samples X (rows of an N x 3 matrix); never fits
/// (no ALS, no refinement, no auto). It measures
///  - coverage: flatness sqrt(lambda_min / lambda_max) of the sample
///    covariance and its thin axis; the coverage cells hit by the calibrated
///    directions; the mean calibrated direction;
///  - the residual: of `inputs.refined` when given, else the RMS orthogonal
///    distance at the calibration, relative to the radius;
///  - the condition: of the Gauss-Newton normal matrix (inputs.refined's, or
///    one pass of the refinement's normal equations at the calibration,
///    evaluate_refinement), and the thickness of the cloud relative to the
///    noise (inputs.noise_sigma, else the residual's), as check_not_planar;
///  - disagreement: the largest hard-iron difference between the calibration
///    and inputs.alternatives, relative to the radius (NaN, and not used,
///    without alternatives);
///  - the predicted heading error (uncertainty.hpp);
/// and combines them into a verdict with an actionable reason. Samples that
/// span only a plane are `degenerate` (see fit_reduced_2d for the model such
/// data determine). Never fails: errors (too few samples, exactly planar
/// samples, a singular calibration) become a degenerate verdict whose reason
/// is the error's sentence. Stages: detail::measure_coverage, measure_fit,
/// hard_iron_disagreement, judge.
template <class Scalar, class Derived>
Diagnostics<Scalar> diagnose(const Eigen::MatrixBase<Derived>& X,
                             const Calibration<Scalar>& calibration,
                             const DiagnoseInputs<Scalar>& inputs = {},
                             const DiagnosticsSettings& set = {}) {
  Diagnostics<Scalar> d;
  d.n_samples = static_cast<std::int64_t>(X.rows());
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) {
    detail::diagnose_error(d, cs.error());
    return d;
  }
  detail::measure_coverage(X, cs.value(), calibration, d);
  Result<RefineResult<Scalar>> evaluated = make_error(ErrorCode::invalid_argument, "not evaluated");
  if (!inputs.refined) {
    evaluated = evaluate_refinement(X, calibration, detail::diagnosis_distance());
    if (!evaluated) {
      detail::diagnose_error(d, evaluated.error());
      return d;
    }
  }
  detail::measure_fit(inputs.refined ? *inputs.refined : evaluated.value(), inputs, set, d);
  d.disagreement = detail::hard_iron_disagreement(calibration, inputs, d.radius);
  detail::judge(d, set);
  return d;
}

}  // namespace magcal
