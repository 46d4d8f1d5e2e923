// magcal: the adjusted least squares (ALS) ellipsoid estimator of Kukush,
// Markovsky & Van Huffel (2004), computed from J^T J alone.
// docs/methods.md, "als".
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "magcal/detail/jacobi.hpp"
#include "magcal/detail/linalg.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

namespace detail {

/// Exponents (p, q, r) of x^p y^q z^r for each entry of the design vector of
/// Eq. 16, [x^2 y^2 z^2 xy yz xz x y z 1].
inline const int (&design_exponents())[10][3] {
  static const int e[10][3] = {{2, 0, 0}, {0, 2, 0}, {0, 0, 2}, {1, 1, 0}, {0, 1, 1},
                               {1, 0, 1}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, 0}};
  return e;
}

/// Coefficient of sigma^(2j) x^(p - 2j) in the polynomial t_p(x; sigma^2) with
/// E t_p(x0 + w) = x0^p for w ~ N(0, sigma^2) (the probabilists' Hermite
/// polynomials with variance sigma^2): t_0 = 1, t_1 = x, t_2 = x^2 - s,
/// t_3 = x^3 - 3 s x, t_4 = x^4 - 6 s x^2 + 3 s^2 (s = sigma^2).
inline double hermite_coefficient(int p, int j) {
  static const double c[5][3] = {{1, 0, 0}, {1, 0, 0}, {1, -1, 0}, {1, -3, 0}, {1, -6, 3}};
  return c[p][j];
}

}  // namespace detail

/// The bias-corrected scatter matrix of ALS as a polynomial in the noise
/// variance t = sigma^2 (conditioned units): psi(t) = psi0 + t psi1 + t^2 psi2,
/// with E psi(t) = sum m(x0) m(x0)^T when the samples are x = x0 + w,
/// w ~ N(0, t I) (Kukush, Markovsky & Van Huffel 2004, the ALS estimator).
template <class Scalar>
struct AlsScatter {
  Matrix10<Scalar> psi0 = Matrix10<Scalar>::Zero();  ///< = J^T J
  Matrix10<Scalar> psi1 = Matrix10<Scalar>::Zero();
  Matrix10<Scalar> psi2 = Matrix10<Scalar>::Zero();
  Matrix10<Scalar> at(Scalar t) const { return psi0 + t * psi1 + (t * t) * psi2; }
};

/// psi(t) from J^T J alone. Entry (i, j) of J^T J is the raw moment
/// sum x^p y^q z^r with (p, q, r) = e_i + e_j of degree <= 4 (e_i: exponents
/// of design entry i), and every monomial of degree <= 4 occurs in J^T J, so
/// the moment table is read off its entries. Noise is independent per
/// coordinate, so the unbiased estimate of x0^p y0^q z0^r is
/// t_p(x) t_q(y) t_r(z) (detail::hermite_coefficient), a combination of
/// lower moments with coefficients in t.
template <class Scalar>
AlsScatter<Scalar> als_scatter(const ConditionedScatter<Scalar>& cs) {
  const auto& e = detail::design_exponents();
  Scalar mom[5][5][5] = {};
  for (int i = 0; i < 10; ++i)
    for (int j = i; j < 10; ++j)
      mom[e[i][0] + e[j][0]][e[i][1] + e[j][1]][e[i][2] + e[j][2]] = cs.S(i, j);
  AlsScatter<Scalar> out;
  for (int i = 0; i < 10; ++i)
    for (int j = i; j < 10; ++j) {
      const int a[3] = {e[i][0] + e[j][0], e[i][1] + e[j][1], e[i][2] + e[j][2]};
      Scalar c[3] = {0, 0, 0};  // coefficients of t^0, t^1, t^2
      for (int j0 = 0; 2 * j0 <= a[0]; ++j0)
        for (int j1 = 0; 2 * j1 <= a[1]; ++j1)
          for (int j2 = 0; 2 * j2 <= a[2]; ++j2) {
            const double w = detail::hermite_coefficient(a[0], j0) *
                             detail::hermite_coefficient(a[1], j1) *
                             detail::hermite_coefficient(a[2], j2);
            c[j0 + j1 + j2] +=
                static_cast<Scalar>(w) * mom[a[0] - 2 * j0][a[1] - 2 * j1][a[2] - 2 * j2];
          }
      out.psi0(i, j) = out.psi0(j, i) = c[0];
      out.psi1(i, j) = out.psi1(j, i) = c[1];
      out.psi2(i, j) = out.psi2(j, i) = c[2];
    }
  return out;
}

/// ALS solution in conditioned units, with the noise estimate.
template <class Scalar>
struct AlsSolution {
  Vector10<Scalar> k = Vector10<Scalar>::Zero();  ///< null vector of psi(t), ||k|| = 1
  Scalar sigma2 = 0;       ///< t: the noise variance in conditioned units
  Scalar noise_sigma = 0;  ///< the noise standard deviation in input units, sqrt(t) / s
  int evaluations = 0;     ///< smallest-eigenvalue evaluations spent on t
};

/// Options of the ALS noise-variance search.
struct AlsSettings {
  /// Known noise standard deviation in input units; <= 0: estimate it.
  double noise_sigma = 0;
  int max_evaluations = 200;
};

namespace detail {
template <class Scalar>
Scalar smallest_eigenvalue(const Matrix10<Scalar>& A) {
  Vector10<Scalar> w = Vector10<Scalar>::Zero();
  jacobi_eigen<Scalar, 10>(A, w);
  return w[0];
}
}  // namespace detail

/// Adjusted least squares (Kukush, Markovsky & Van Huffel 2004, "Consistent
/// estimation in an implicit quadratic measurement error model"; for the
/// ellipsoid: Markovsky, Kukush & Van Huffel 2004, "Consistent least squares
/// fitting of ellipsoids"). Ordinary algebraic least squares is biased
/// because E m(x) m(x)^T != m(x0) m(x0)^T under noise; psi(t) removes that
/// bias (als_scatter). With the noise variance unknown, t is estimated as the
/// smallest t > 0 that makes psi(t) singular, lambda_min(psi(t)) = 0 (found
/// by bracketing on a geometric grid, then bisection with secant steps), and
/// the ellipsoid is the null vector of psi(t). Consistent as N -> infinity for
/// isotropic Gaussian noise, where every algebraic fit (the paper's Eq. 21,
/// Li-Griffiths) keeps a bias of order sigma^2 / radius^2; for small N its
/// variance is larger. The result is not guaranteed to be an ellipsoid
/// (ErrorCode::not_ellipsoid then).
template <class Scalar>
Result<AlsSolution<Scalar>> solve_als(const ConditionedScatter<Scalar>& cs,
                                      const AlsSettings& set = {}) {
  if (set.max_evaluations < 4)
    return make_error(ErrorCode::invalid_argument, "max_evaluations must be at least 4");
  const AlsScatter<Scalar> ps = als_scatter(cs);
  if (!ps.psi0.allFinite() || !ps.psi1.allFinite() || !ps.psi2.allFinite())
    return make_error(ErrorCode::numerical_range,
                      "the ALS moments overflow this floating-point type; use double");
  const Scalar scale = ps.psi0.diagonal().cwiseAbs().maxCoeff();
  AlsSolution<Scalar> sol;
  Scalar t = 0;
  if (set.noise_sigma > 0) {
    t = static_cast<Scalar>(set.noise_sigma) * cs.scale;
    t *= t;
  } else {
    auto f = [&](Scalar tt) {
      ++sol.evaluations;
      return detail::smallest_eigenvalue<Scalar>(ps.at(tt));
    };
    const Scalar tiny = Scalar(64) * Constants<Scalar>::eps() * scale;
    Scalar flo = f(Scalar(0));
    if (flo > tiny) {
      // Bracket: conditioned samples have RMS radius in [1/2, 1), so a noise
      // variance above 1 is meaningless.
      Scalar lo = 0, hi = Scalar(1e-10);
      Scalar fhi = f(hi);
      while (fhi > 0 && hi < Scalar(1)) {
        lo = hi;
        flo = fhi;
        hi *= 4;
        fhi = f(hi);
      }
      if (fhi > 0)
        return make_error(ErrorCode::degenerate,
                          "the ALS moment matrix stays definite for every noise level: the "
                          "samples are not near an ellipsoid");
      // Illinois-style regula falsi with bisection fallback.
      const Scalar rel = std::max(Scalar(1e-12), Scalar(16) * Constants<Scalar>::eps());
      int side = 0;
      while (sol.evaluations < set.max_evaluations && hi - lo > rel * hi) {
        Scalar m = (lo * fhi - hi * flo) / (fhi - flo);
        if (!(m > lo && m < hi) || !std::isfinite(m)) m = (lo + hi) / 2;
        // Keep the bracket shrinking geometrically.
        if (m - lo < (hi - lo) / 16 || hi - m < (hi - lo) / 16) m = (lo + hi) / 2;
        const Scalar fm = f(m);
        if (fm > 0) {
          lo = m;
          flo = fm;
          if (side == -1) fhi /= 2;
          side = -1;
        } else {
          hi = m;
          fhi = fm;
          if (side == 1) flo /= 2;
          side = 1;
        }
      }
      t = (lo + hi) / 2;
    }
  }
  Vector10<Scalar> w = Vector10<Scalar>::Zero();
  Matrix10<Scalar> V = Matrix10<Scalar>::Identity();
  if (detail::jacobi_eigen<Scalar, 10>(ps.at(t), w, &V) < 0)
    return make_error(ErrorCode::no_positive_eigenvalue, "the eigen solver did not converge");
  sol.k = V.col(0);
  sol.sigma2 = t;
  sol.noise_sigma = std::sqrt(t) / cs.scale;
  return sol;
}

/// ALS fit as a FitReport (docs/methods.md, "als").
template <class Scalar>
Result<FitReport<Scalar>> fit_als(const ConditionedScatter<Scalar>& cs, const FitSettings& opt = {},
                                  const AlsSettings& set = {}) {
  if (const Error e = detail::check_field(opt.field)) return e;
  const auto sol = solve_als(cs, set);
  if (!sol) return sol.error();
  return detail::finish_method_fit(cs, sol->k, opt.field);
}

/// fit_als from a solve_als result already computed on the same `cs` (e.g.
/// the one check_not_planar used): the same report without a second solve.
template <class Scalar>
Result<FitReport<Scalar>> fit_als(const ConditionedScatter<Scalar>& cs,
                                  const Result<AlsSolution<Scalar>>& sol,
                                  const FitSettings& opt = {}) {
  if (const Error e = detail::check_field(opt.field)) return e;
  if (!sol) return sol.error();
  return detail::finish_method_fit(cs, sol->k, opt.field);
}

template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_als(const Eigen::MatrixBase<Derived>& X, const FitSettings& opt = {},
                                  const AlsSettings& set = {}) {
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  auto rep = fit_als(cs.value(), opt, set);
  if (rep) detail::exact_norm_stats(rep.value(), X);
  return rep;
}

}  // namespace magcal
