// magcal: the `auto` pipeline, the most accurate calibration magcal can
// give: consistent algebraic starts, then geometric refinement.
// docs/methods.md, "auto".
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>

#include "magcal/detail/jacobi.hpp"
#include "magcal/methods/als.hpp"
#include "magcal/methods/li_griffiths.hpp"
#include "magcal/methods/noise_frame.hpp"
#include "magcal/methods/refine.hpp"
#include "magcal/methods/sphere.hpp"
#include "magcal/quality/coverage.hpp"
#include "magcal/quality/diagnostics.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// Options of the auto pipeline.
struct AutoSettings {
  FitSettings fit;            ///< field (the path is not used)
  RefineSettings refine;
  AlsSettings als;
  /// Refuse samples spanning a single plane (check_not_planar with the ALS
  /// noise estimate): ErrorCode::degenerate instead of a 3-D calibration
  /// that the samples do not determine. Off by default (one policy for every
  /// method): such samples get a calibration whose diagnostics say
  /// degenerate (Diagnostics::warns()).
  bool refuse_planar = false;
  /// Refinements whose Sampson cost is within this many noise variances of
  /// the smallest are taken as equally good fits, and the most isotropic of
  /// them is kept (16.9: the 95 % quantile of chi^2 with 9 degrees of freedom).
  double equivalent_cost = 16.9;
  /// Samples thinner than this many noise sigmas off their plane (cloud_shape's
  /// thickness over the noise estimate) trace a single ellipse: the report is
  /// then the Li-Griffiths fit, not the refinement (AutoModel::single_ellipse;
  /// docs/methods.md, "Single-plane samples"). Measured ratios: 1.06-1.48 on
  /// level turntables, >= 1.56 for a vehicle tilting +-5 deg at 2 % noise.
  /// 0 turns the switch off. Only reachable with refuse_planar off, or when
  /// ALS gives no noise estimate (the refinement's is used then).
  double single_ellipse_thickness = 1.5;
  /// Polish the chosen Sampson refinement by refining it again on the exact
  /// orthogonal distance (RefineDistance::orthogonal): maximum likelihood for
  /// isotropic sensor noise, without the Sampson fit's O(sigma^2) shape bias
  /// (docs/methods.md, "auto"). Only where the samples determine the minimum:
  /// at least two starts refined, all to the same point within
  /// `polish_agreement`. On thin data, where the starts part, the cost is flat
  /// along the undetermined directions and the polish would move along them.
  /// Only when `refine.distance` is sampson (with orthogonal or calibrated
  /// every start is refined on that distance, and nothing is polished).
  bool orthogonal_polish = true;
  /// Largest difference between the refinements, relative to the radius (b /
  /// radius, G radius / field), for which they count as one minimum. Measured
  /// (docs/methods.md): <= 1e-5 wherever the data determine the fit, mostly
  /// 1e-3 - 1 on a vehicle that tilts +-5 deg.
  double polish_agreement = 1e-5;
  /// Also fit the model whose noise is in the field, not the sensor
  /// (RefineDistance::calibrated, started from the orthogonal fit), and keep
  /// it where the samples make it significantly likelier
  /// (compare_noise_frames: Vuong's z above `noise_frame_z`; docs/methods.md,
  /// "Noise frame"). Only where the orthogonal polish ran (the samples
  /// determine the fit); `AutoFit::noise_frame` says which model was kept.
  bool select_noise_frame = true;
  /// The Vuong statistic the field model must exceed to replace the sensor
  /// model (1.96: 5 % two-sided, the test's usual level). The sensor model is
  /// the default because a wrong switch costs more than a missed one on thin
  /// data (docs/methods.md: at z > 0, 5 % of the benchmark's sensor-noise
  /// runs switched, some with several times the heading error).
  double noise_frame_z = 1.96;
  /// Judge the result as the last stage (diagnose(), AutoFit::diagnostics).
  bool diagnose = true;
  DiagnosticsSettings diagnostics;  ///< the verdict's thresholds
};

/// Which calibration run_auto reported (AutoFit::model).
enum class AutoModel : int {
  refined = 0,     ///< the geometric refinement from AutoFit::start (the usual case)
  single_ellipse,  ///< Li-Griffiths: the samples trace one ellipse (single_ellipse_thickness)
  algebraic,       ///< no refinement succeeded: ALS, else Li-Griffiths, unrefined
  sphere,          ///< nothing else succeeded: the sphere fit
};

template <>
struct EnumNames<AutoModel> {
  static constexpr EnumName<AutoModel> table[] = {{AutoModel::refined, "refined"},
                                                  {AutoModel::single_ellipse, "single_ellipse"},
                                                  {AutoModel::algebraic, "algebraic"},
                                                  {AutoModel::sphere, "sphere"}};
};

/// "refined", "single_ellipse", "algebraic", "sphere": name_of.
inline const char* auto_model_name(AutoModel m) { return name_of(m); }

/// The start of the calibration run_auto reported (AutoFit::start).
enum class AutoStart : int {
  none = 0,      ///< no start: the Li-Griffiths fit of a single ellipse without a refinement
  als,           ///< adjusted least squares (als.hpp)
  li_griffiths,  ///< Li-Griffiths (li_griffiths.hpp)
  sphere,        ///< the sphere fit (sphere.hpp)
};

template <>
struct EnumNames<AutoStart> {
  static constexpr EnumName<AutoStart> table[] = {{AutoStart::none, "none"},
                                                  {AutoStart::als, "als"},
                                                  {AutoStart::li_griffiths, "li_griffiths"},
                                                  {AutoStart::sphere, "sphere"}};
};

namespace detail {

/// sqrt(largest / smallest eigenvalue) of G^T G: 1 for a sphere.
template <class Scalar>
Scalar calibration_condition(const Calibration<Scalar>& c) {
  Vector3<Scalar> w = Vector3<Scalar>::Zero();
  jacobi_eigen<Scalar, 3>(Matrix3<Scalar>(c.G.transpose() * c.G), w, nullptr);
  return w[0] > 0 ? std::sqrt(w[2] / w[0]) : std::numeric_limits<Scalar>::infinity();
}

}  // namespace detail

/// Everything the auto pipeline computed on the way.
template <class Scalar>
struct AutoFit {
  FitReport<Scalar> report;  ///< the chosen calibration (refined when possible)
  /// The chosen refinement (also when `report` is the single-ellipse fit).
  std::optional<RefineResult<Scalar>> refined;
  std::optional<Calibration<Scalar>> li_griffiths;  ///< the Li-Griffiths start
  std::optional<Calibration<Scalar>> als;           ///< the ALS start
  Scalar noise_sigma = 0;  ///< the ALS noise estimate, input units (0 if ALS failed)
  /// Out-of-plane RMS spread of the samples (cloud_shape), input units.
  Scalar thickness = 0;
  /// The start the reported calibration came from: of the chosen refinement
  /// when `start_refined`, else of the unrefined algebraic or sphere fit
  /// reported (AutoModel::algebraic, sphere); `none` when nothing was refined
  /// and the report is the single-ellipse fit.
  AutoStart start = AutoStart::none;
  bool start_refined = false;
  /// `refined` is the orthogonal-distance polish of the chosen Sampson
  /// refinement (AutoSettings::orthogonal_polish); its cost and sigma2 are then
  /// orthogonal distances.
  bool polished = false;
  /// The noise model of `refined` (AutoSettings::select_noise_frame): field
  /// when the calibrated-frame fit is significantly likelier
  /// (noise_frames.z > noise_frame_z); `refined` is then that fit
  /// (RefineDistance::calibrated), its cost and sigma2 calibrated_residual's.
  NoiseFrame noise_frame = NoiseFrame::sensor;
  /// The comparison of the orthogonal and calibrated-frame fits
  /// (compare_noise_frames); `ok` false when none was made.
  NoiseFrameComparison<Scalar> noise_frames;
  /// Which calibration `report` holds, and why (a static sentence, never null).
  AutoModel model = AutoModel::refined;
  const char* model_reason = "";
  ConditionedScatter<Scalar> scatter;
  /// The last stage's verdict (AutoSettings::diagnose): of the refinement
  /// when there is one, else of the reported calibration.
  std::optional<Diagnostics<Scalar>> diagnostics;
};

namespace detail {

/// The starts of the refinement, in AutoStart order less `none`: ALS,
/// Li-Griffiths, sphere; `lg_k` the Li-Griffiths solution (conditioned) when
/// it converted to `cal[1]`.
template <class Scalar>
struct AutoStarts {
  std::optional<Calibration<Scalar>> cal[3];
  std::optional<Vector10<Scalar>> lg_k;
};

inline AutoStart auto_start(int i) { return static_cast<AutoStart>(i + 1); }

/// Stage 1: conditions the samples, solves ALS (the noise estimate; the
/// single-plane refusal with refuse_planar), Li-Griffiths and the sphere fit.
template <class Scalar, class Derived>
Error condition_and_start(const Eigen::MatrixBase<Derived>& X, const AutoSettings& set,
                          AutoFit<Scalar>& out, AutoStarts<Scalar>& st) {
  if (const Error e = check_field(set.fit.field)) return e;
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  out.scatter = cs.value();
  out.thickness = cloud_shape(cs.value()).thickness;
  const Scalar field = static_cast<Scalar>(set.fit.field);
  const auto als = solve_als(cs.value(), set.als);
  if (als) {
    out.noise_sigma = als->noise_sigma;
    if (set.refuse_planar)
      if (const Error e = check_not_planar<Scalar>(cs.value(), als->noise_sigma)) return e;
    const auto c = solution_to_calibration<Scalar>(cs.value(), als->k, field);
    if (c) out.als = c.value();
  }
  const auto lg = solve_li_griffiths(cs.value());
  if (lg) {
    const auto c = solution_to_calibration<Scalar>(cs.value(), lg->k, field);
    if (c) {
      out.li_griffiths = c.value();
      st.lg_k = lg->k;
    }
  }
  st.cal[0] = out.als;
  st.cal[1] = out.li_griffiths;
  // The sphere is a third start: isotropic, it never fails on
  // non-degenerate data, and on thin data it keeps the refinement near the
  // simplest shape the samples allow.
  const auto sp = fit_sphere(cs.value(), set.fit);
  if (sp) st.cal[2] = sp->calibration;
  return Error{};
}

/// Stage 2: refines (set.refine) from every start; returns the index of the
/// smallest cost, -1 if none succeeded.
template <class Scalar, class Derived>
int refine_starts(const Eigen::MatrixBase<Derived>& X, const AutoSettings& set,
                  const AutoStarts<Scalar>& st, std::optional<RefineResult<Scalar>> (&refined)[3]) {
  int best = -1;
  for (int i = 0; i < 3; ++i) {
    if (!st.cal[i]) continue;
    const auto r = refine(X, *st.cal[i], set.refine);
    if (!r) continue;
    refined[i] = r.value();
    if (best < 0 || refined[i]->cost < refined[best]->cost) best = i;
  }
  return best;
}

/// Stage 3: where the samples determine the calibration, every start
/// reaches the same minimum. Where they do not (thin data: a vehicle that
/// barely tilts), the cost is flat along the undetermined directions and the
/// smallest cost is as much noise as signal: among the refinements whose
/// cost is within `equivalent_cost` noise variances (the 95 % quantile of
/// chi^2 with 9 degrees of freedom, 16.9 sigma^2) of the smallest, keep the
/// most isotropic G (smallest condition of G^T G) -- the simplest
/// calibration the data allow. Sees only the samples, never a truth.
template <class Scalar>
int pick_equivalent(const std::optional<RefineResult<Scalar>> (&refined)[3], int best,
                    const AutoSettings& set) {
  const Scalar sigma2 = refined[best]->sigma2;
  const Scalar limit = refined[best]->cost + set.equivalent_cost * sigma2;
  int pick = best;
  Scalar pick_cond = calibration_condition(refined[best]->calibration);
  for (int i = 0; i < 3; ++i) {
    if (!refined[i] || i == best || !(refined[i]->cost <= limit)) continue;
    const Scalar ci = calibration_condition(refined[i]->calibration);
    if (ci < pick_cond) {
      pick = i;
      pick_cond = ci;
    }
  }
  return pick;
}

/// Whether at least two starts were refined and all reached the same point
/// (one minimum, determined by the samples): largest difference in b /
/// radius and G radius / field within `polish_agreement`.
template <class Scalar>
bool starts_agree(const std::optional<RefineResult<Scalar>> (&refined)[3], int best,
                  const AutoSettings& set) {
  int n_ok = 0;
  Scalar spread = 0;
  const Calibration<Scalar>& ref = refined[best]->calibration;
  const Scalar radius = ref.mean_radius();
  const Scalar field = static_cast<Scalar>(set.fit.field);
  for (int i = 0; i < 3; ++i) {
    if (!refined[i]) continue;
    ++n_ok;
    for (int k = i + 1; k < 3; ++k) {
      if (!refined[k]) continue;
      const Calibration<Scalar>& a = refined[i]->calibration;
      const Calibration<Scalar>& c = refined[k]->calibration;
      const Scalar db = (a.b - c.b).cwiseAbs().maxCoeff() / radius;
      const Scalar dG = (a.G - c.G).cwiseAbs().maxCoeff() * radius / field;
      spread = std::max(spread, std::max(db, dG));
    }
  }
  return n_ok >= 2 && spread <= static_cast<Scalar>(set.polish_agreement);
}

/// Stage 4: polishes the chosen Sampson refinement on the orthogonal
/// distance where the starts agree. The Sampson minimum is within
/// O(sigma^2) of the orthogonal one: a few passes. A failed polish keeps the
/// Sampson refinement.
template <class Scalar, class Derived>
void polish_orthogonal(const Eigen::MatrixBase<Derived>& X, const AutoSettings& set, bool agree,
                       AutoFit<Scalar>& out) {
  if (!set.orthogonal_polish || !agree || set.refine.distance != RefineDistance::sampson) return;
  RefineSettings ortho = set.refine;
  ortho.distance = RefineDistance::orthogonal;
  const auto r = refine(X, out.refined->calibration, ortho);
  if (r) {
    out.refined = r.value();
    out.polished = true;
  }
}

/// Stage 5: two non-nested noise models with the same nine parameters: keep
/// the sensor model unless Vuong's test finds the field model (the
/// calibrated-frame refinement of the polished fit) significantly likelier.
template <class Scalar, class Derived>
void choose_noise_frame(const Eigen::MatrixBase<Derived>& X, const AutoSettings& set,
                        AutoFit<Scalar>& out) {
  if (set.refine.distance == RefineDistance::calibrated) out.noise_frame = NoiseFrame::field;
  if (!set.select_noise_frame || !out.polished) return;
  RefineSettings cal = set.refine;
  cal.distance = RefineDistance::calibrated;
  const auto r = refine(X, out.refined->calibration, cal);
  if (!r) return;
  out.noise_frames = compare_noise_frames(X, out.refined->calibration, r->calibration);
  if (out.noise_frames.ok && out.noise_frames.z > static_cast<Scalar>(set.noise_frame_z)) {
    out.refined = r.value();
    out.noise_frame = NoiseFrame::field;
  }
}

/// Stage 6: which calibration to report (AutoFit::model): the Li-Griffiths
/// fit when the samples trace a single ellipse (thinner than
/// single_ellipse_thickness times the noise: the ALS estimate, else the
/// refinement's), else the refinement, else the algebraic fit, else the
/// sphere fit.
template <class Scalar>
Error choose_model(const AutoSettings& set, const AutoStarts<Scalar>& st, AutoFit<Scalar>& out) {
  const ConditionedScatter<Scalar>& cs = out.scatter;
  const Scalar noise = out.noise_sigma > 0
                           ? out.noise_sigma
                           : (out.refined ? std::sqrt(out.refined->sigma2) : Scalar(0));
  const bool single_ellipse =
      st.lg_k && noise > 0 && out.thickness < static_cast<Scalar>(set.single_ellipse_thickness) * noise;
  if (single_ellipse) {
    // The same report as fit_li_griffiths on these samples.
    auto rep = finish_method_fit(cs, *st.lg_k, set.fit.field);
    if (!rep) return rep.error();  // not reached: li_griffiths converted the same k
    out.report = std::move(rep.value());
    out.model = AutoModel::single_ellipse;
    out.model_reason =
        "the samples trace a single ellipse (their thickness off the plane is below "
        "single_ellipse_thickness times the noise): the Li-Griffiths fit, which keeps the "
        "shape nearest a sphere along the directions one ellipse leaves free; the geometric "
        "refinement wanders along them";
  } else if (out.refined) {
    out.report = method_report(out.refined->calibration, out.refined->n);
    out.model = AutoModel::refined;
    out.model_reason =
        out.noise_frame == NoiseFrame::field && out.noise_frames.ok
            ? "the geometric refinement of the start named in start (Sampson, then orthogonal "
              "distance), refitted with the noise in the field (calibrated-frame distance), "
              "which the samples make significantly likelier"
        : out.polished
            ? "the geometric refinement of the start named in start (Sampson distance, then "
              "polished on the orthogonal distance)"
            : "the geometric refinement of the start named in start";
  } else if (out.als || out.li_griffiths) {
    out.report = method_report(out.als ? *out.als : *out.li_griffiths, cs.n);
    out.start = out.als ? AutoStart::als : AutoStart::li_griffiths;
    out.start_refined = false;
    out.model = AutoModel::algebraic;
    out.model_reason = "no refinement succeeded: the algebraic fit named in start, unrefined";
  } else {
    const auto sp = fit_sphere(cs, set.fit);
    if (!sp) return sp.error();
    out.report = sp.value();
    out.start = AutoStart::sphere;
    out.start_refined = false;
    out.model = AutoModel::sphere;
    out.model_reason = "neither ALS nor Li-Griffiths gave an ellipsoid: the sphere fit";
  }
  return Error{};
}

}  // namespace detail

/// What the auto pipeline learned that its judge uses: the ALS noise
/// estimate, the chosen refinement, and the ALS and Li-Griffiths fits as
/// alternatives.
template <class Scalar>
DiagnoseInputs<Scalar> diagnose_inputs(const AutoFit<Scalar>& a) {
  DiagnoseInputs<Scalar> in;
  if (a.noise_sigma > 0) in.noise_sigma = a.noise_sigma;
  in.refined = a.refined;
  in.alternatives[0] = a.als;
  in.alternatives[1] = a.li_griffiths;
  return in;
}

/// diagnose() of an auto pipeline already run on the same samples X (e.g.
/// with AutoSettings::diagnose off): judges the refinement (AutoFit::refined)
/// when there is one, also when the pipeline reported the Li-Griffiths fit of
/// a single ellipse (whose verdict is degenerate), else the reported
/// calibration; with diagnose_inputs(a).
template <class Scalar, class Derived>
Diagnostics<Scalar> diagnose(const Eigen::MatrixBase<Derived>& X, const AutoFit<Scalar>& a,
                             const DiagnosticsSettings& set = {}) {
  return diagnose(X, a.refined ? a.refined->calibration : a.report.calibration,
                  diagnose_inputs(a), set);
}

/// The auto pipeline on samples (rows of an N x 3 matrix), in named stages
/// (detail::):
///  1. condition_and_start: condition the samples (scatter.hpp) and solve
///     ALS (als.hpp), the consistent algebraic fit, which also estimates the
///     noise; with refuse_planar, refuse samples spanning a single plane
///     (check_not_planar, coverage.hpp); solve Li-Griffiths
///     (li_griffiths.hpp), the ellipsoid-specific one that never fails on
///     non-degenerate data, and the sphere fit;
///  2. refine_starts: refine (refine.hpp, Sampson distance) from each start
///     that is a real ellipsoid;
///  3. pick_equivalent: among the refinements whose cost is within
///     `equivalent_cost` noise variances of the smallest, keep the one with
///     the most isotropic G (on well-covered data all starts reach the same
///     minimum; on thin data the cost is flat along the undetermined
///     directions and this picks the simplest fit);
///  4. polish_orthogonal: if at least two starts were refined and all
///     reached the same point (`polish_agreement`, starts_agree), polish it
///     on the exact orthogonal distance (`orthogonal_polish`), the
///     maximum-likelihood fit for isotropic noise, which removes the Sampson
///     fit's O(sigma^2) shape bias;
///  5. choose_noise_frame: where it was polished, also refine it on the
///     calibrated-frame distance (noise in the field) and keep that where the
///     samples make it significantly likelier (`select_noise_frame`,
///     compare_noise_frames);
///  6. choose_model: if the samples are thinner off their plane than
///     `single_ellipse_thickness` times the noise (the ALS estimate, else the
///     refinement's), they trace one ellipse, which leaves four of the nine
///     parameters free: the refinement wanders along them (5-100 deg of
///     heading error on a level turntable), the Li-Griffiths constraint keeps
///     them at the shape nearest a sphere (0.03-0.2 deg), so the report is the
///     Li-Griffiths fit (`refined` still describes the refinement); if no
///     refinement succeeds, the best algebraic fit, then the sphere fit.
///     `model` and `model_reason` say which fit was reported;
///  7. finish: exact norm statistics, and with `diagnose` the verdict
///     (diagnose(X, AutoFit), AutoFit::diagnostics).
/// Chosen by measurement (bench/methods_accuracy.cpp, docs/methods.md).
template <class Scalar, class Derived>
Result<AutoFit<Scalar>> run_auto(const Eigen::MatrixBase<Derived>& X, const AutoSettings& set = {}) {
  AutoFit<Scalar> out;
  detail::AutoStarts<Scalar> st;
  if (const Error e = detail::condition_and_start(X, set, out, st)) return e;
  std::optional<RefineResult<Scalar>> refined[3];
  const int best = detail::refine_starts(X, set, st, refined);
  if (best >= 0) {
    const int pick = detail::pick_equivalent(refined, best, set);
    out.refined = refined[pick];
    out.start = detail::auto_start(pick);
    out.start_refined = true;
    detail::polish_orthogonal(X, set, detail::starts_agree(refined, best, set), out);
    detail::choose_noise_frame(X, set, out);
  }
  if (const Error e = detail::choose_model(set, st, out)) return e;
  // Stage 7, finish.
  detail::exact_norm_stats(out.report, X);
  if (set.diagnose) out.diagnostics = diagnose(X, out, set.diagnostics);
  return out;
}

/// The auto pipeline as a FitReport (plane default, lambda NaN, k normalised
/// as ||G (x - b)||^2 / field^2 - 1); not judged (AutoSettings::diagnose off).
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_auto(const Eigen::MatrixBase<Derived>& X, const FitSettings& opt = {}) {
  AutoSettings set;
  set.fit = opt;
  set.diagnose = false;
  auto r = run_auto<Scalar>(X, set);
  if (!r) return r.error();
  return std::move(r.value().report);
}

}  // namespace magcal
