// magcal: the ellipsoid-specific direct least-squares fit of Li & Griffiths
// (2004). docs/methods.md, "li-griffiths".
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "magcal/detail/linalg.hpp"
#include "magcal/paper/plane_solver.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// An ellipsoid fitted without an intersecting plane, in conditioned units
/// (see ConditionedScatter): k (normalised by the method's constraint) and
/// lambda = k^T J^T J k.
template <class Scalar>
struct EllipsoidSolution {
  Vector10<Scalar> k = Vector10<Scalar>::Zero();
  Scalar lambda = std::numeric_limits<Scalar>::quiet_NaN();
};

/// The constraint block C1 of Li & Griffiths (2004, Section 3),
/// k1^T C1 k1 = kappa J - I^2 with I = a + b + c and
/// J = ab + bc + ca - f^2 - g^2 - h^2 (their Eq. 2-3), where the quadric is
/// a x^2 + b y^2 + c z^2 + 2f yz + 2g xz + 2h xy + ... . In magcal's order
/// k1 = [a b c d e f] the cross coefficients are d = 2h (xy), e = 2f (yz) and
/// f = 2g (xz), so their -kappa on the cross terms becomes -kappa / 4.
template <class Scalar>
Matrix6<Scalar> li_griffiths_constraint(Scalar kappa = Scalar(4)) {
  Matrix6<Scalar> C = Matrix6<Scalar>::Zero();
  const Scalar off = kappa / 2 - 1;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) C(i, j) = i == j ? Scalar(-1) : off;
  for (int i = 3; i < 6; ++i) C(i, i) = -kappa / 4;
  return C;
}

/// Li & Griffiths (2004), "Least squares ellipsoid specific fitting": minimise
/// ||J k||^2 subject to 4J - I^2 = 1 (kappa = 4), which only real ellipsoids
/// satisfy. Their 10x10 generalized eigenproblem S k = lambda C k (with
/// S = D D^T, Section 3) is solved in the same reduced form as PlaneSolver:
/// the linear part k2 = (h, i, j, l) is eliminated through the Schur
/// complement R = S11 - S12 S22^-1 S21 (their Eq. 15), leaving the 6x6 symmetric-
/// definite pencil C1 k1 = mu R k1. C1 has exactly one positive eigenvalue,
/// so by Sylvester's inertia exactly one mu is positive: its eigenvector is
/// the one with a positive constraint value (lambda = 1 / mu). Works on the
/// conditioned scatter, so the result is independent of units and offset.
/// kappa = 4 admits every ellipsoid whose shortest axis is at least half its
/// longest; magnetometer soft iron is far milder than that.
template <class Scalar>
Result<EllipsoidSolution<Scalar>> solve_li_griffiths(const ConditionedScatter<Scalar>& cs,
                                                     Scalar kappa = Scalar(4)) {
  if (!(kappa > 3) || !std::isfinite(kappa))
    return make_error(ErrorCode::invalid_argument, "the Li-Griffiths kappa must be > 3");
  const auto solver = PlaneSolver<Scalar>::create(cs);
  if (!solver) return solver.error();
  const Matrix6<Scalar> C1 = li_griffiths_constraint<Scalar>(kappa);
  Vector6<Scalar> k1 = Vector6<Scalar>::Zero();
  if (!detail::largest_pencil_vector<Scalar, 6>(C1, solver->schur(), k1))
    return make_error(ErrorCode::no_positive_eigenvalue,
                      "the Li-Griffiths pencil has no positive eigenvalue");
  EllipsoidSolution<Scalar> sol;
  sol.k.template head<6>() = k1;
  sol.k.template tail<4>() = solver->linear_map() * k1;
  sol.lambda = k1.dot(solver->schur() * k1);
  return sol;
}

/// Li-Griffiths fit as a FitReport (docs/methods.md). The calibration is the
/// ellipsoid of solve_li_griffiths converted by solution_to_calibration.
template <class Scalar>
Result<FitReport<Scalar>> fit_li_griffiths(const ConditionedScatter<Scalar>& cs,
                                           const FitSettings& opt = {}) {
  if (const Error e = detail::check_field(opt.field)) return e;
  const auto sol = solve_li_griffiths(cs);
  if (!sol) return sol.error();
  return detail::finish_method_fit(cs, sol->k, opt.field);
}

template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_li_griffiths(const Eigen::MatrixBase<Derived>& X,
                                           const FitSettings& opt = {}) {
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  auto rep = fit_li_griffiths(cs.value(), opt);
  if (rep) detail::exact_norm_stats(rep.value(), X);
  return rep;
}

}  // namespace magcal
