// magcal: fitting entry points (fixed plane, the paper's GA) returning a
// calibration with diagnostics, or a reason.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <utility>
#include <vector>

#include "magcal/fitness.hpp"
#include "magcal/ga.hpp"
#include "magcal/model.hpp"
#include "magcal/plane_fit.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// Which solver of Eq. 21 to use.
enum class PlanePath : int { fast = 0, reference = 1 };

struct FitOptions {
  double field = 1.0;            ///< norm of calibrated samples (e.g. 48.5 for uT)
  PlanePath path = PlanePath::fast;
};

/// Spread of the calibrated norm: mean and std of ||G (m - b)|| / field.
template <class Scalar>
struct NormStats {
  Scalar mean = 0;
  Scalar std = 0;
  Scalar spread() const { return mean > 0 ? std / mean : Scalar(0); }
};

/// A calibration and what the fit learned on the way.
template <class Scalar>
struct FitReport {
  Calibration<Scalar> calibration;
  Plane<Scalar> plane;          ///< the intersecting plane used (Eq. 18)
  Scalar lambda = 0;            ///< lambda of Eq. 21 in the units of the input, (units)^4
  Vector10<Scalar> k = Vector10<Scalar>::Zero();  ///< k in input units, k^T M k = 1
  std::int64_t n_samples = 0;
  NormStats<Scalar> norm;       ///< calibrated norm / field
  bool norm_exact = false;      ///< false: from the moments in J^T J (first order)
  GaResult ga;                  ///< filled by the GA (history: Fig. 4)
};

/// Mean and spread of the calibrated norm from J^T J alone (no samples):
/// u = ||G (x - b)||^2 / F^2 is a quadric, so its first two moments are
/// k_u . sum m and k_u^T (J^T J) k_u; the norm is sqrt(u), to first order.
template <class Scalar>
NormStats<Scalar> norm_stats_from_scatter(const ConditionedScatter<Scalar>& cs,
                                          const Calibration<Scalar>& cal) {
  Calibration<Scalar> cc;  // the same calibration in conditioned units
  cc.G = cal.G / cs.scale;
  cc.b = (cal.b - cs.center) * cs.scale;
  cc.field = cal.field;
  Vector10<Scalar> ku = calibration_to_coefficients(cc);
  ku[9] += 1;
  const Scalar N = static_cast<Scalar>(cs.n);
  const Scalar mu = ku.dot(cs.S.col(9)) / N;
  const Scalar m2 = ku.dot(cs.S * ku) / N;
  const Scalar var = m2 - mu * mu > 0 ? m2 - mu * mu : Scalar(0);
  NormStats<Scalar> st;
  st.mean = std::sqrt(mu > 0 ? mu : Scalar(0)) * (1 - var / (8 * mu * mu));
  st.std = std::sqrt(var) / (2 * std::sqrt(mu));
  return st;
}

/// Exact mean and spread of the calibrated norm over samples (rows).
template <class Scalar, class Derived>
NormStats<Scalar> norm_stats(const Calibration<Scalar>& cal, const Eigen::MatrixBase<Derived>& X) {
  NormStats<Scalar> st;
  const Eigen::Index N = X.rows();
  if (N == 0) return st;
  // Two passes (mean, then deviations) in double for accuracy.
  double sum = 0, ss = 0;
  for (Eigen::Index r = 0; r < N; ++r)
    sum += static_cast<double>(cal.apply(X.row(r).transpose().template cast<Scalar>()).norm());
  const double mean = sum / static_cast<double>(N);
  for (Eigen::Index r = 0; r < N; ++r) {
    const double d =
        static_cast<double>(cal.apply(X.row(r).transpose().template cast<Scalar>()).norm()) - mean;
    ss += d * d;
  }
  st.mean = static_cast<Scalar>(mean / cal.field);
  st.std = static_cast<Scalar>(std::sqrt(ss / static_cast<double>(N)) / cal.field);
  return st;
}

namespace detail {

template <class Scalar>
Result<FitReport<Scalar>> finish_plane_fit(const ConditionedScatter<Scalar>& cs,
                                           const PlaneSolution<Scalar>& sol, double field) {
  auto cal = solution_to_calibration<Scalar>(cs, sol.k, static_cast<Scalar>(field));
  if (!cal) return cal.error();
  FitReport<Scalar> rep;
  rep.calibration = cal.value();
  rep.plane = sol.plane;
  rep.lambda = cs.to_input_lambda(sol.lambda);
  rep.k = cs.to_input_coefficients(sol.k);
  rep.n_samples = cs.n;
  rep.norm = norm_stats_from_scatter(cs, rep.calibration);
  return rep;
}

inline Error check_field(double field) {
  if (!(field > 0) || !std::isfinite(field))
    return make_error(ErrorCode::invalid_argument, "field must be positive and finite");
  return Error{};
}

}  // namespace detail

/// Ellipsoid fit on a fixed plane (Eq. 8-21) from a conditioned scatter
/// matrix (batch or streamed).
template <class Scalar>
Result<FitReport<Scalar>> fit_plane(const ConditionedScatter<Scalar>& cs,
                                    const Plane<Scalar>& plane, const FitOptions& opt = {}) {
  if (const Error e = detail::check_field(opt.field)) return e;
  if (opt.path == PlanePath::reference) {
    const auto sol = solve_plane_reference(cs, plane);
    if (!sol) return sol.error();
    return detail::finish_plane_fit(cs, sol.value(), opt.field);
  }
  const auto solver = PlaneSolver<Scalar>::create(cs);
  if (!solver) return solver.error();
  const auto sol = solver->solve(plane);
  if (!sol) return sol.error();
  return detail::finish_plane_fit(cs, sol.value(), opt.field);
}

/// Searches the plane with the GA for any fitness built from the solver
/// (`make_fitness(const PlaneSolver<Scalar>&)`), then fits on the best plane.
/// `polish(const PlaneSolver<Scalar>&, const Eigen::Vector3d& genes)` maps
/// the GA's best genes to the plane actually fitted (e.g. a local optimiser
/// of the same fitness, scale_free_fitness.hpp); rep.ga keeps what the GA found.
template <class Scalar, class MakeFitness, class Polish>
Result<FitReport<Scalar>> fit_ga_with(const ConditionedScatter<Scalar>& cs,
                                      const GaSettings& set, MakeFitness&& make_fitness,
                                      const FitOptions& opt, Polish&& polish) {
  if (const Error e = detail::check_field(opt.field)) return e;
  if (const Error e = set.validate()) return e;
  const auto solver = PlaneSolver<Scalar>::create(cs);
  if (!solver) return solver.error();
  const auto fitness = make_fitness(solver.value());
  auto ga = run_ga(fitness, set);
  if (!ga) return ga.error();
  const Eigen::Vector3d genes = polish(solver.value(), ga->genes);
  const Plane<Scalar> best(genes.template cast<Scalar>());
  auto sol = opt.path == PlanePath::reference ? solve_plane_reference(cs, best)
                                              : solver->solve(best);
  if (!sol) return sol.error();
  auto rep = detail::finish_plane_fit(cs, sol.value(), opt.field);
  if (!rep) return rep;
  rep->ga = std::move(ga.value());
  return rep;
}

template <class Scalar, class MakeFitness>
Result<FitReport<Scalar>> fit_ga_with(const ConditionedScatter<Scalar>& cs,
                                      const GaSettings& set, MakeFitness&& make_fitness,
                                      const FitOptions& opt = {}) {
  return fit_ga_with(cs, set, std::forward<MakeFitness>(make_fitness), opt,
                     [](const PlaneSolver<Scalar>&, const Eigen::Vector3d& g) { return g; });
}

/// The paper's method: GA with simulated annealing over the plane, fitness
/// of Eq. 22-23 (PaperFitness).
template <class Scalar>
Result<FitReport<Scalar>> fit_ga(const ConditionedScatter<Scalar>& cs,
                                 const GaSettings& set = GaSettings::paper(),
                                 const FitOptions& opt = {}) {
  return fit_ga_with(cs, set, [](const PlaneSolver<Scalar>& s) { return PaperFitness<Scalar>(s); },
                     opt);
}

/// Convenience overloads on samples (rows of an N x 3 matrix): two-pass
/// conditioning, and the calibrated-norm statistics computed exactly.
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_plane(const Eigen::MatrixBase<Derived>& X, const Plane<Scalar>& plane,
                                    const FitOptions& opt = {}) {
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  auto rep = fit_plane(cs.value(), plane, opt);
  if (rep) {
    rep->norm = norm_stats(rep->calibration, X);
    rep->norm_exact = true;
  }
  return rep;
}

template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_ga(const Eigen::MatrixBase<Derived>& X,
                                 const GaSettings& set = GaSettings::paper(),
                                 const FitOptions& opt = {}) {
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  auto rep = fit_ga(cs.value(), set, opt);
  if (rep) {
    rep->norm = norm_stats(rep->calibration, X);
    rep->norm_exact = true;
  }
  return rep;
}

}  // namespace magcal
