// magcal: the min-max baseline (per-axis offset and scale from the extremes).
// docs/methods.md, "minmax".
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "magcal/model.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"

namespace magcal {

/// Min-max calibration (the paper's reference [6], Yun et al. 2008): per axis
/// b_i = (max_i + min_i) / 2 and G = diag(field / r_i) with the half range
/// r_i = (max_i - min_i) / 2. Models offset and per-axis scale only (no
/// cross-axis soft iron) and is exact only when every axis has seen both
/// extremes of the field, i.e. with full coverage and no noise.
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_minmax(const Eigen::MatrixBase<Derived>& X,
                                     const FitSettings& opt = {}) {
  if (const Error e = detail::check_field(opt.field)) return e;
  if (const Error e = detail::check_samples(X)) return e;
  Vector3<Scalar> lo = X.row(0).transpose().template cast<Scalar>();
  Vector3<Scalar> hi = lo;
  for (Eigen::Index r = 1; r < X.rows(); ++r) {
    const Vector3<Scalar> x = X.row(r).transpose().template cast<Scalar>();
    lo = lo.cwiseMin(x);
    hi = hi.cwiseMax(x);
  }
  const Vector3<Scalar> half = (hi - lo) / 2;
  const Scalar scale = half.maxCoeff();
  if (!(half.minCoeff() > Constants<Scalar>::degenerate_tol() * scale))
    return make_error(ErrorCode::degenerate,
                      "an axis never changes (min == max): rotate the sensor so that every "
                      "axis points both along and against the field");
  Calibration<Scalar> cal;
  cal.field = static_cast<Scalar>(opt.field);
  cal.b = (hi + lo) / 2;
  cal.G = (Vector3<Scalar>::Constant(cal.field).cwiseQuotient(half)).asDiagonal();
  FitReport<Scalar> rep = detail::method_report(cal, static_cast<std::int64_t>(X.rows()));
  detail::exact_norm_stats(rep, X);
  return rep;
}

}  // namespace magcal
