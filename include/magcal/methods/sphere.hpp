// magcal: the sphere fit (hard iron only), the classic baseline with the
// fewest unknowns. docs/methods.md, "sphere".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>

#include "magcal/model.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// Coefficients (conditioned units) of the sphere fit: the linear least-squares
/// problem |x|^2 = 2 b . x + c, i.e. k = [1 1 1 0 0 0 g l] with the linear part
/// (g, l) = -S22^-1 S21 [1 1 1 0 0 0]^T from the blocks of J^T J (Eq. 17).
template <class Scalar>
Result<Vector10<Scalar>> solve_sphere(const ConditionedScatter<Scalar>& cs) {
  Vector6<Scalar> e;
  e << 1, 1, 1, 0, 0, 0;
  const Eigen::Matrix<Scalar, 4, 4> S22 = cs.S.template bottomRightCorner<4, 4>();
  const Eigen::Matrix<Scalar, 4, 6> S21 = cs.S.template bottomLeftCorner<4, 6>();
  Eigen::LDLT<Eigen::Matrix<Scalar, 4, 4>> l22(S22);
  if (l22.info() != Eigen::Success || !(l22.vectorD().minCoeff() > 0))
    return make_error(ErrorCode::degenerate,
                      "the samples lie on a line: rotate the sensor through many orientations");
  Vector10<Scalar> k = Vector10<Scalar>::Zero();
  k.template head<6>() = e;
  k.template tail<4>() = -l22.solve(S21 * e);
  return k;
}

/// Sphere fit (hard iron only): b and the radius R from the linear least
/// squares of |x|^2 = 2 b . x + c (R^2 = c + |b|^2), G = (field / R) I.
/// Biased whenever the soft iron is not isotropic (the ellipsoid is fitted
/// by a sphere), but 4 unknowns instead of 9 make it the most stable fit on
/// very small or badly covered data sets.
template <class Scalar>
Result<FitReport<Scalar>> fit_sphere(const ConditionedScatter<Scalar>& cs,
                                     const FitSettings& opt = {}) {
  if (const Error e = detail::check_field(opt.field)) return e;
  const auto k = solve_sphere(cs);
  if (!k) return k.error();
  return detail::finish_method_fit(cs, k.value(), opt.field);
}

template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_sphere(const Eigen::MatrixBase<Derived>& X,
                                     const FitSettings& opt = {}) {
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  auto rep = fit_sphere(cs.value(), opt);
  if (rep) detail::exact_norm_stats(rep.value(), X);
  return rep;
}

}  // namespace magcal
