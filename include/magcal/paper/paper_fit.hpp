// magcal: fitting entry points (fixed plane, the paper's GA) returning a
// calibration with diagnostics, or a reason.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <utility>
#include <vector>

#include "magcal/paper/fitness.hpp"
#include "magcal/paper/ga.hpp"
#include "magcal/paper/plane_solver.hpp"
#include "magcal/report.hpp"

namespace magcal {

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


}  // namespace detail

/// Ellipsoid fit on a fixed plane (Eq. 8-21) from a conditioned scatter
/// matrix (batch or streamed).
template <class Scalar>
Result<FitReport<Scalar>> fit_plane(const ConditionedScatter<Scalar>& cs,
                                    const Plane<Scalar>& plane, const FitSettings& opt = {}) {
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
                                      const FitSettings& opt, Polish&& polish) {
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
                                      const FitSettings& opt = {}) {
  return fit_ga_with(cs, set, std::forward<MakeFitness>(make_fitness), opt,
                     [](const PlaneSolver<Scalar>&, const Eigen::Vector3d& g) { return g; });
}

/// The paper's method: GA with simulated annealing over the plane, fitness
/// of Eq. 22-23 (PaperFitness).
template <class Scalar>
Result<FitReport<Scalar>> fit_ga(const ConditionedScatter<Scalar>& cs,
                                 const GaSettings& set = GaSettings::paper(),
                                 const FitSettings& opt = {}) {
  return fit_ga_with(cs, set, [](const PlaneSolver<Scalar>& s) { return PaperFitness<Scalar>(s); },
                     opt);
}

/// Convenience overloads on samples (rows of an N x 3 matrix): two-pass
/// conditioning, and the calibrated-norm statistics computed exactly.
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_plane(const Eigen::MatrixBase<Derived>& X, const Plane<Scalar>& plane,
                                    const FitSettings& opt = {}) {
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
                                 const FitSettings& opt = {}) {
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
