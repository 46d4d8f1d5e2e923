// magcal: the axis-aligned ("diagonal") ellipsoid: hard iron and one scale
// per sensor axis, no cross-axis soft iron (6 parameters, MotionCal's
// 7-element model less the field strength, which `field` fixes).
// docs/methods.md, "diagonal".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <optional>

#include "magcal/detail/linalg.hpp"
#include "magcal/model.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"
#include "magcal/methods/sphere.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

namespace detail {

/// The algebraic axis-aligned fit on conditioned samples: minimise k^T S k
/// over the quadrics a x^2 + b y^2 + c z^2 + h x + i y + j z + l (the
/// cross terms of Eq. 7 fixed at zero) subject to a + b + c = 1, a linear
/// constraint, so k = S7^-1 e / (e^T S7^-1 e). Returns the 10 coefficients
/// (conditioned units), the cross terms zero.
template <class Scalar>
Result<Vector10<Scalar>> solve_diagonal(const ConditionedScatter<Scalar>& cs) {
  static constexpr int idx[7] = {0, 1, 2, 6, 7, 8, 9};
  Eigen::Matrix<Scalar, 7, 7> S7;
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j < 7; ++j) S7(i, j) = cs.S(idx[i], idx[j]);
  Eigen::Matrix<Scalar, 7, 1> e = Eigen::Matrix<Scalar, 7, 1>::Zero();
  e.template head<3>().setOnes();
  Eigen::Matrix<Scalar, 7, 1> y;
  if (!linear_constrained_minimum<Scalar, 7>(S7, e, y))
    return make_error(ErrorCode::degenerate, "the axis-aligned fit is singular for these samples");
  Vector10<Scalar> k = Vector10<Scalar>::Zero();
  for (int i = 0; i < 7; ++i) k[idx[i]] = y[i];
  return k;
}

/// Gauss-Newton with Levenberg-Marquardt damping over theta = (b, g), G =
/// diag(g), minimising the sum of squared Sampson distances of
/// |G (x - b)|^2 = field^2 (the raw-unit distance to first order, as auto's
/// refinement; a distance in the calibrated frame instead lets thin data
/// flatten the ellipsoid), in units conditioned by the start (x_c =
/// s (x - start.b)). Fixed-size 6x6 normal equations, no heap per iteration.
template <class Scalar, class Derived>
Result<Calibration<Scalar>> refine_diagonal(const Eigen::MatrixBase<Derived>& X,
                                            const Calibration<Scalar>& start, Scalar& final_cost,
                                            int max_iterations = 100) {
  using V6 = Eigen::Matrix<Scalar, 6, 1>;
  using M6 = Eigen::Matrix<Scalar, 6, 6>;
  const Scalar F = start.field;
  // Conditioning: centre on the start's b, scale by a power of two near
  // 1 / radius; then b_c = 0 and g_c = g / s.
  int ex = 0;
  std::frexp(start.mean_radius(), &ex);
  const Scalar s = std::ldexp(Scalar(1), -ex);
  const Vector3<Scalar> c = start.b;
  V6 th;
  th << 0, 0, 0, start.G(0, 0) / s, start.G(1, 1) / s, start.G(2, 2) / s;
  auto pass = [&](const V6& t, M6* A, V6* g) {
    Scalar cost = 0;
    if (A) A->setZero();
    if (g) g->setZero();
    for (Eigen::Index r = 0; r < X.rows(); ++r) {
      const Vector3<Scalar> x = (X.row(r).transpose().template cast<Scalar>() - c) * s;
      // Sampson distance of f = |D u|^2 - F^2, u = x - b: (q - F^2) / (2 w),
      // q = sum d_k^2 u_k^2, w = |grad f| / 2 = sqrt(sum d_k^4 u_k^2).
      const Vector3<Scalar> u = x - t.template head<3>();
      Scalar q = 0, w2 = 0;
      for (int k = 0; k < 3; ++k) {
        const Scalar d2 = t[3 + k] * t[3 + k];
        q += d2 * u[k] * u[k];
        w2 += d2 * d2 * u[k] * u[k];
      }
      const Scalar w = std::sqrt(w2);
      if (!(w > 0)) continue;
      const Scalar res = (q - F * F) / (2 * w);
      cost += res * res;
      if (!A) continue;
      V6 j;
      for (int k = 0; k < 3; ++k) {
        const Scalar d = t[3 + k], d2 = d * d;
        const Scalar dq_db = -2 * d2 * u[k], dw_db = -d2 * d2 * u[k] / w;
        const Scalar dq_dd = 2 * d * u[k] * u[k], dw_dd = 2 * d2 * d * u[k] * u[k] / w;
        j[k] = dq_db / (2 * w) - res * dw_db / w;
        j[3 + k] = dq_dd / (2 * w) - res * dw_dd / w;
      }
      A->noalias() += j * j.transpose();
      *g += res * j;
    }
    return cost;
  };
  M6 A;
  V6 g;
  Scalar cost = pass(th, &A, &g);
  Scalar mu = Scalar(1e-3) * A.diagonal().maxCoeff();
  Scalar nu = 2;
  for (int it = 0; it < max_iterations; ++it) {
    M6 Ad = A;
    Ad.diagonal() += mu * A.diagonal().cwiseMax(Constants<Scalar>::eps());
    const V6 step = Ad.ldlt().solve(-g);
    if (!step.allFinite()) break;
    const V6 trial = th + step;
    const Scalar tc = pass(trial, nullptr, nullptr);
    if (tc < cost) {
      const bool small = step.norm() <= Scalar(10) * Constants<Scalar>::eps() * (th.norm() + 1) ||
                         cost - tc <= Scalar(10) * Constants<Scalar>::eps() * cost;
      th = trial;
      cost = pass(th, &A, &g);
      mu *= Scalar(0.3);
      nu = 2;
      if (small) break;
    } else {
      mu *= nu;
      nu *= 2;
      if (!(mu < std::numeric_limits<Scalar>::max() / 4)) break;
    }
  }
  final_cost = cost;
  Calibration<Scalar> out;
  out.field = F;
  out.b = c + th.template head<3>() / s;
  out.G = Matrix3<Scalar>::Zero();
  for (int k = 0; k < 3; ++k) out.G(k, k) = std::abs(th[3 + k]) * s;
  if (!out.G.allFinite() || !out.b.allFinite() || !(out.G.diagonal().minCoeff() > 0))
    return make_error(ErrorCode::numerical_range, "the axis-aligned refinement diverged");
  return out;
}

}  // namespace detail

/// The axis-aligned ellipsoid: b and G = diag(g) (no cross-axis soft iron;
/// the model of MotionCal's 7-element fit with the field strength fixed),
/// refined on the Sampson distance (refine_diagonal) from two starts,
/// the algebraic fit with the cross terms of Eq. 7 fixed at zero and the
/// sphere fit, keeping the smaller cost (on partial coverage the algebraic
/// start alone can lead the refinement far off). Between the sphere (4
/// parameters) and the full ellipsoid (9): a model auto can fall back to
/// when the samples do not determine the cross terms.
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_diagonal(const Eigen::MatrixBase<Derived>& X,
                                       const FitSettings& opt = {}) {
  if (const Error e = detail::check_field(opt.field)) return e;
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  std::optional<Calibration<Scalar>> starts[2];
  const auto k = detail::solve_diagonal(cs.value());
  if (k) {
    const auto a = solution_to_calibration<Scalar>(cs.value(), k.value(), static_cast<Scalar>(opt.field));
    if (a) {
      Calibration<Scalar> c0 = a.value();
      // The algebraic G is diagonal up to rounding of the symmetric root.
      const Vector3<Scalar> diag = c0.G.diagonal();
      c0.G = diag.asDiagonal();
      starts[0] = c0;
    }
  }
  const auto sp = fit_sphere(cs.value(), opt);
  if (sp) starts[1] = sp->calibration;
  std::optional<Calibration<Scalar>> best;
  Scalar best_cost = std::numeric_limits<Scalar>::infinity();
  Error last = make_error(ErrorCode::not_ellipsoid, "no axis-aligned ellipsoid fits these samples");
  for (const auto& st : starts) {
    if (!st) continue;
    Scalar cost = 0;
    const auto cal = detail::refine_diagonal(X, *st, cost);
    if (!cal) {
      last = cal.error();
      continue;
    }
    if (cost < best_cost) {
      best_cost = cost;
      best = cal.value();
    }
  }
  if (!best) return last;
  FitReport<Scalar> rep = detail::method_report(*best, static_cast<std::int64_t>(X.rows()));
  detail::exact_norm_stats(rep, X);
  return rep;
}

}  // namespace magcal
