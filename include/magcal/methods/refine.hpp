// magcal: geometric refinement of a calibration by Levenberg-Marquardt on
// the Sampson distance, the exact orthogonal distance or the calibrated-frame
// distance. docs/methods.md, "refine".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "magcal/detail/jacobi.hpp"
#include "magcal/methods/residuals.hpp"
#include "magcal/model.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"

namespace magcal {


/// Which distance refine() minimises.
enum class RefineDistance : int {
  sampson = 0,     ///< first-order geometric distance (sampson_residual), the cheaper
  orthogonal = 1,  ///< exact distance to the surface (orthogonal_residual)
  /// distance in the calibrated frame, scaled by the mean radius
  /// (calibrated_residual): maximum likelihood for noise in the field
  calibrated = 2,
};

/// "sampson", "orthogonal", "calibrated".
inline const char* refine_distance_name(RefineDistance d) {
  switch (d) {
    case RefineDistance::sampson: return "sampson";
    case RefineDistance::orthogonal: return "orthogonal";
    case RefineDistance::calibrated: return "calibrated";
  }
  return "unknown";
}

/// Options of the Levenberg-Marquardt refinement (member defaults).
struct RefineSettings {
  int max_iterations = 100;    ///< passes over the samples
  double tolerance = 1e-10;    ///< relative decrease of the cost or relative step size
  double initial_damping = 1e-4;  ///< mu_0 relative to the largest diagonal of J^T J
  RefineDistance distance = RefineDistance::sampson;  ///< the residual minimised
};

/// What the refinement found.
template <class Scalar>
struct RefineResult {
  Calibration<Scalar> calibration;
  /// J^T J at the solution in input units, parameters in
  /// calibration_parameters order (the Gauss-Newton normal matrix).
  Matrix9<Scalar> normal = Matrix9<Scalar>::Zero();
  Scalar cost = 0;    ///< sum of squared residuals (RefineSettings::distance), (input units)^2
  Scalar sigma2 = 0;  ///< noise variance estimate cost / (N - 9)
  std::int64_t n = 0;
  int iterations = 0;  ///< passes over the samples
  bool converged = false;
  Scalar rms() const { return n > 0 ? std::sqrt(cost / static_cast<Scalar>(n)) : Scalar(0); }
};

namespace detail {

/// One pass: cost, J^T J and J^T r of the residuals (Sampson, orthogonal or
/// calibrated)
/// of conditioned samples x_c = s (x - c) for conditioned parameters (field
/// 1). Fixed-size accumulators, no heap. A theta whose G^T G is not positive
/// definite gives an infinite cost (the step is rejected).
template <class Scalar, class Derived>
void refine_normal_equations(const Eigen::MatrixBase<Derived>& X, const Vector3<Scalar>& c,
                             Scalar s, const Vector9<Scalar>& theta, RefineDistance distance,
                             Scalar& cost, Matrix9<Scalar>& A, Vector9<Scalar>& g) {
  cost = 0;
  A.setZero();
  g.setZero();
  EllipsoidFrame<Scalar> f;
  if (distance == RefineDistance::orthogonal) {
    f = ellipsoid_frame<Scalar>(theta);
    if (!f.ok) {
      cost = std::numeric_limits<Scalar>::infinity();
      return;
    }
  }
  Vector9<Scalar> j = Vector9<Scalar>::Zero();
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    const Vector3<Scalar> x = (X.row(r).transpose().template cast<Scalar>() - c) * s;
    const Scalar res = distance == RefineDistance::orthogonal
                           ? orthogonal_residual_in<Scalar>(x, theta, f, &j)
                       : distance == RefineDistance::calibrated
                           ? calibrated_residual<Scalar>(x, theta, Scalar(1), &j)
                           : sampson_residual<Scalar>(x, theta, Scalar(1), &j);
    if (!std::isfinite(res)) {
      cost = std::numeric_limits<Scalar>::infinity();
      return;
    }
    cost += res * res;
    A.template selfadjointView<Eigen::Upper>().rankUpdate(j);
    g += res * j;
  }
  A = A.template selfadjointView<Eigen::Upper>();
}

}  // namespace detail

/// Levenberg-Marquardt (Marquardt's diagonal scaling, Nielsen's damping
/// update) over theta = (b, upper-triangular G), 9 parameters, minimising the
/// sum of squared Sampson distances (sampson_residual; the default),
/// orthogonal distances (orthogonal_residual) or calibrated-frame distances
/// (calibrated_residual; RefineSettings::distance), all in raw sensor units,
/// started from any calibration (e.g. an algebraic fit). The samples are
/// conditioned internally (centred on the start's b, scaled by a power of two
/// to a unit radius) so that float works as well as double; every pass
/// accumulates fixed-size 9x9 normal equations, with no heap allocation per
/// iteration. The rows of G keep a positive diagonal.
template <class Scalar, class Derived>
Result<RefineResult<Scalar>> refine(const Eigen::MatrixBase<Derived>& X,
                                    const Calibration<Scalar>& start,
                                    const RefineSettings& set = {}) {
  if (const Error e = detail::check_samples(X)) return e;
  const Scalar F = start.field;
  if (!(F > 0) || !std::isfinite(F))
    return make_error(ErrorCode::invalid_argument, "field must be positive and finite");
  if (!start.G.allFinite() || !start.b.allFinite())
    return make_error(ErrorCode::invalid_argument, "the start calibration is not finite");
  if (set.max_iterations < 1 || !(set.tolerance > 0) || !(set.initial_damping > 0))
    return make_error(ErrorCode::invalid_argument,
                      "max_iterations, tolerance and initial_damping must be positive");
  if (set.distance != RefineDistance::sampson && set.distance != RefineDistance::orthogonal &&
      set.distance != RefineDistance::calibrated)
    return make_error(ErrorCode::invalid_argument,
                      "RefineSettings::distance must be sampson, orthogonal or calibrated");
  Vector9<Scalar> t0 = calibration_parameters(start);
  const Scalar det = t0[3] * t0[6] * t0[8];
  if (!(std::abs(det) > 0) || !std::isfinite(det))
    return make_error(ErrorCode::invalid_argument, "the start calibration's G is singular");
  // Conditioning: c = start b, s a power of two near 1 / mean radius.
  const Vector3<Scalar> c = start.b;
  const Scalar radius = F / std::cbrt(std::abs(det));
  int ex = 0;
  std::frexp(radius, &ex);
  const Scalar s = std::ldexp(Scalar(1), -ex);
  Vector9<Scalar> th = Vector9<Scalar>::Zero();
  th.template tail<6>() = t0.template tail<6>() / (F * s);
  // Rows with a negative diagonal are flipped (same ||G (x - b)||).
  if (th[3] < 0) th.template segment<3>(3) *= -1;
  if (th[6] < 0) th.template segment<2>(6) *= -1;
  if (th[8] < 0) th[8] *= -1;

  RefineResult<Scalar> res;
  res.n = static_cast<std::int64_t>(X.rows());
  Scalar cost = 0;
  Matrix9<Scalar> A = Matrix9<Scalar>::Zero();
  Vector9<Scalar> g = Vector9<Scalar>::Zero();
  detail::refine_normal_equations<Scalar>(X, c, s, th, set.distance, cost, A, g);
  int passes = 1;
  if (!std::isfinite(cost))
    return make_error(ErrorCode::numerical_range, "the refinement's cost is not finite at the start");
  const Scalar tol = static_cast<Scalar>(set.tolerance);
  Scalar mu = static_cast<Scalar>(set.initial_damping) * A.diagonal().maxCoeff();
  Scalar nu = 2;
  Matrix9<Scalar> An = Matrix9<Scalar>::Zero();
  Vector9<Scalar> gn = Vector9<Scalar>::Zero();
  Matrix9<Scalar> M = Matrix9<Scalar>::Zero();
  Vector9<Scalar> D = Vector9<Scalar>::Zero();
  bool converged = false;
  while (passes < set.max_iterations && !converged) {
    const Scalar dmax = A.diagonal().maxCoeff();
    D = A.diagonal().cwiseMax(Constants<Scalar>::eps() * dmax);
    M = A;
    M.diagonal() += mu * D;
    Eigen::LDLT<Matrix9<Scalar>> ldlt(M);
    const Vector9<Scalar> delta = ldlt.solve(Vector9<Scalar>(-g));
    if (!delta.allFinite()) break;
    if (delta.norm() <= tol * (th.norm() + tol)) {
      converged = true;
      break;
    }
    const Vector9<Scalar> tn = th + delta;
    Scalar cn = 0;
    detail::refine_normal_equations<Scalar>(X, c, s, tn, set.distance, cn, An, gn);
    ++passes;
    // Reduction the linear model predicts for cost = sum r^2.
    const Scalar pred = delta.dot(Vector9<Scalar>(mu * D.cwiseProduct(delta) - g));
    if (std::isfinite(cn) && cn < cost) {
      const Scalar rho = pred > 0 ? (cost - cn) / pred : Scalar(1);
      const Scalar rel = (cost - cn) / cost;
      th = tn;
      cost = cn;
      A = An;
      g = gn;
      const Scalar q = 2 * rho - 1;
      mu *= std::max(Scalar(1) / 3, Scalar(1) - q * q * q);
      nu = 2;
      if (rel <= tol) converged = true;
    } else {
      mu *= nu;
      nu *= 2;
      if (nu > Scalar(1e12)) converged = true;  // no descent left: at the minimum to rounding
    }
  }
  // Positive diagonal again (a step may cross zero).
  if (th[3] < 0) th.template segment<3>(3) *= -1;
  if (th[6] < 0) th.template segment<2>(6) *= -1;
  if (th[8] < 0) th[8] *= -1;

  // Back to input units: b = c + b_c / s, G = F s U; r = r_c / s.
  Vector9<Scalar> t = Vector9<Scalar>::Zero();
  t.template head<3>() = c + th.template head<3>() / s;
  t.template tail<6>() = th.template tail<6>() * (F * s);
  res.calibration = parameters_to_calibration<Scalar>(t, F);
  Vector9<Scalar> Dr = Vector9<Scalar>::Ones();
  Dr.template tail<6>().setConstant(Scalar(1) / (F * s * s));
  res.normal = Dr.asDiagonal() * A * Dr.asDiagonal();
  res.cost = cost / (s * s);
  res.sigma2 = res.n > 9 ? res.cost / static_cast<Scalar>(res.n - 9) : Scalar(0);
  res.iterations = passes;
  res.converged = converged;
  if (!res.calibration.G.allFinite() || !res.calibration.b.allFinite())
    return make_error(ErrorCode::numerical_range, "the refinement diverged");
  return res;
}

/// refine() as a FitReport (plane default, lambda NaN, k normalised as
/// ||G (x - b)||^2 / field^2 - 1, exact norm statistics).
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_refined(const Eigen::MatrixBase<Derived>& X,
                                      const Calibration<Scalar>& start,
                                      const RefineSettings& set = {}) {
  const auto r = refine(X, start, set);
  if (!r) return r.error();
  FitReport<Scalar> rep = detail::method_report(r->calibration, r->n);
  detail::exact_norm_stats(rep, X);
  return rep;
}

}  // namespace magcal
