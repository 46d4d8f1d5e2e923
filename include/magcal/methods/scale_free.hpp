// magcal: a GA fitness that ranks intersecting planes by the calibration
// they give rather than by lambda. docs/methods.md, "Scale-free GA fitness".
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "magcal/detail/jacobi.hpp"
#include "magcal/model.hpp"
#include "magcal/paper/fitness.hpp"
#include "magcal/paper/ga.hpp"
#include "magcal/paper/paper_fit.hpp"
#include "magcal/paper/plane_solver.hpp"

namespace magcal {

/// What ScaleFreeFitness measures for a plane's solution k.
enum class PlaneQuality : int {
  /// Mean square of the relative calibrated-norm error,
  /// E[(||G(x - b)|| / mean - 1)^2], in first order: var(u) / (4 E[1 + u]^2)
  /// with u = ||G (x - b)||^2 / F^2 - 1 (invariant to rescaling G).
  norm_spread = 0,
  /// Mean square Sampson distance in conditioned units,
  /// E[u^2] / E[|grad u|^2] (a ratio of means): the first-order geometric
  /// distance, weighing every sample by the same raw noise (refine.hpp).
  sampson = 1,
};

template <>
struct EnumNames<PlaneQuality> {
  static constexpr EnumName<PlaneQuality> table[] = {{PlaneQuality::sampson, "sampson"},
                                                     {PlaneQuality::norm_spread, "norm_spread"}};
};

namespace detail {

/// k with the sign of a positive trace(H), its H (Eq. 5) and centre
/// b = -H^-1 [h i j]^T / 2 (Eq. 6), for plane_quality and IsotropyFitness.
template <class Scalar>
struct CentredQuadric {
  Vector10<Scalar> k;
  Matrix3<Scalar> H;
  Vector3<Scalar> b;
  explicit CentredQuadric(const Vector10<Scalar>& k_in)
      : k(k_in[0] + k_in[1] + k_in[2] < 0 ? Vector10<Scalar>(-k_in) : k_in),
        H(quadric_H<Scalar>(k)),
        b(H.inverse() * k.template segment<3>(6) * Scalar(-0.5)) {}
};

}  // namespace detail

/// Mean-square quality (smaller is better) of conditioned ellipsoid
/// coefficients k on the data of the conditioned scatter S with n samples,
/// from the moments in J^T J alone (no samples; about 200 flops):
/// k is first normalised to the surface's own u-form k_u = k / r^2,
/// k_u . m(x) = (x - b)^T (H / r^2) (x - b) - 1 = u(x), so that
/// E[u] = k_u . S e_10 / n and E[u^2] = k_u^T S k_u / n; the second moments
/// E[x x^T] and E[x] (entries of S, degree <= 2) give E[|grad u|^2].
/// Any normalisation of k gives the same value (hence "scale-free"), unlike
/// lambda = k^T S k under k^T M k = 1, which mostly measures how the plane's
/// constraint normalises k. NaN unless k is a real ellipsoid.
template <class Scalar>
Scalar plane_quality(const Matrix10<Scalar>& S, std::int64_t n, const Vector10<Scalar>& k_in,
                     PlaneQuality q = PlaneQuality::sampson) {
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  if (n <= 0 || !is_real_ellipsoid<Scalar>(k_in)) return nan;
  const detail::CentredQuadric<Scalar> cq(k_in);
  const Vector10<Scalar>& k = cq.k;
  const Matrix3<Scalar>& H = cq.H;
  const Vector3<Scalar>& b = cq.b;
  const Scalar r2 = b.dot(H * b) - k[9];
  if (!(r2 > 0)) return nan;
  const Vector10<Scalar> ku = k / r2;
  const Scalar N = static_cast<Scalar>(n);
  const Scalar mu = ku.dot(S.col(9)) / N;
  const Scalar m2 = ku.dot(S * ku) / N;
  const Scalar floor = Constants<Scalar>::eps() * Constants<Scalar>::eps();
  if (q == PlaneQuality::norm_spread) {
    const Scalar var = m2 - mu * mu;
    const Scalar ev = 1 + mu;
    if (!(ev > 0)) return nan;
    const Scalar ms = var / (4 * ev * ev);
    return ms > floor ? ms : floor;
  }
  // E |grad u|^2 with grad u = 2 H_u x + g_u in the monomial form (H_u =
  // H / r^2, g_u = k_u[6..8]): 4 tr(H_u^2 E[x x^T]) + 4 g_u^T H_u E[x] + |g_u|^2.
  // Not through the centre b = -H^-1 g / 2: for a near-flat fit (H nearly
  // singular, |b| >> 1) b carries the condition of H, and the earlier
  // 4 E[(x - b)^T H_u^2 (x - b)] made such fits look up to 40 % better than
  // they are; the GA then chose them (|b| ~ 1e8 radii on data from a vehicle
  // tilting +-5 deg, docs/methods.md).
  const Matrix3<Scalar> Hn = quadric_H<Scalar>(ku);
  const Vector3<Scalar> gn = ku.template segment<3>(6);
  Matrix3<Scalar> M2;
  M2 << S(0, 9), S(3, 9), S(5, 9),  //
      S(3, 9), S(1, 9), S(4, 9),    //
      S(5, 9), S(4, 9), S(2, 9);
  M2 /= N;
  const Vector3<Scalar> m1 = S.template block<3, 1>(6, 9) / N;
  const Scalar grad2 = 4 * (Hn * Hn * M2).trace() + 4 * gn.dot(Hn * m1) + gn.squaredNorm();
  if (!(grad2 > 0)) return nan;
  const Scalar ms = m2 / grad2;
  return ms > floor ? ms : floor;
}

/// GA fitness (for run_ga / fit_ga_with, fit.hpp) that ranks a plane by the
/// calibration its Eq. 21 solution gives: S = 1 / plane_quality (the mean
/// square error; larger S is better), and the paper's penalty -500 (Eq. 23)
/// when the solution is not a real ellipsoid. Per plane: one
/// PlaneSolver::solve plus about 200 flops, no samples, no heap.
template <class Scalar>
class ScaleFreeFitness {
 public:
  static constexpr double kPenalty = PaperFitness<Scalar>::kPenalty;

  explicit ScaleFreeFitness(const PlaneSolver<Scalar>& solver,
                            PlaneQuality quality = PlaneQuality::sampson)
      : solver_(&solver), quality_(quality) {}

  double operator()(const Eigen::Vector3d& genes) const {
    const auto sol = solver_->solve(Plane<Scalar>(Vector3<Scalar>(genes.cast<Scalar>())));
    if (!sol.ok()) return -kPenalty;
    const Scalar ms = plane_quality<Scalar>(solver_->scatter(), solver_->count(), sol->k, quality_);
    if (!(ms > 0) || !std::isfinite(ms)) return -kPenalty;
    return 1.0 / static_cast<double>(ms);
  }

 private:
  const PlaneSolver<Scalar>* solver_;
  PlaneQuality quality_;
};

/// What polish_plane did.
struct PlanePolish {
  Eigen::Vector3d genes = Eigen::Vector3d(0, 0, 1);  ///< the polished normal (unit length)
  double quality = std::numeric_limits<double>::quiet_NaN();  ///< plane_quality there (double)
  int evaluations = 0;  ///< plane solves spent
  int iterations = 0;   ///< Newton steps taken
};

/// Moves a plane normal to the nearby optimum of plane_quality with a few
/// Newton steps, so that the fitted plane is a property of the data rather
/// than of the GA's path (docs/methods.md, "Polishing the plane"). The
/// quality is very flat in the plane (on tumble data log(quality) changes by
/// ~5e-9 over 0.01 rad): the last GA generations, whose fitness differences
/// are at the rounding level, end anywhere in a ~1e-4 rad neighbourhood, and
/// a rescaled copy of the data (the same conditioned problem up to rounding)
/// ends elsewhere, moving G by ~3e-8 relative. Newton on central
/// differences finds the optimum to the rounding of a difference quotient
/// instead (~1e-7 rad there, G to ~5e-11).
///
/// Works in double whatever Scalar is (a float scatter is cast), on
/// log(quality) over the normal's tangent plane: 3 x 3 stencils (9 solves a
/// step) whose step h starts at 1/8 rad and then is set, as a power of two
/// in [2^-19, 1/8], to where the quadratic term is ~1e-4 (far above the
/// ~1e-12 rounding, inside the quadratic region); steps capped at 0.05 rad;
/// a step that raises log(quality) by more than 1e-10 or a stencil that is
/// not convex shrinks h by 4 instead; at most 12 stencils, and done after a
/// step below 1e-4 h. Returns `genes` (normalised) unchanged when the
/// quality there is not finite or the solver cannot be built.
template <class Scalar>
PlanePolish polish_plane(const PlaneSolver<Scalar>& solver, const Eigen::Vector3d& genes,
                         PlaneQuality quality = PlaneQuality::sampson) {
  PlanePolish out;
  out.genes = genes.normalized();
  ConditionedScatter<double> csd;
  csd.S = solver.scatter().template cast<double>();
  csd.n = solver.count();
  const auto sd = PlaneSolver<double>::create(csd);
  if (!sd) return out;
  const ScaleFreeFitness<double> fitness(sd.value(), quality);
  auto f = [&](const Eigen::Vector3d& n) {
    ++out.evaluations;
    const double s = fitness(n);  // 1 / quality, or the penalty
    return s > 0 ? -std::log(s) : std::numeric_limits<double>::quiet_NaN();
  };
  // kSlack: a step may raise log(quality) by this much (100 times its
  // rounding): such steps are noise, and refusing them would make the end
  // point depend on the start again.
  constexpr double max_step = 0.05, target = 1e-4, kSlack = 1e-10, kMinStep = 1e-6;
  double h = 1.0 / 8;
  constexpr int max_iter = 12;
  Eigen::Vector3d n = out.genes;
  double f0 = f(n);
  if (!std::isfinite(f0)) return out;
  for (int it = 0; it < max_iter; ++it) {
    // Orthonormal tangent basis (t1, t2) at n.
    int e = 0;
    for (int d = 1; d < 3; ++d)
      if (std::abs(n[d]) < std::abs(n[e])) e = d;
    const Eigen::Vector3d t1 = Eigen::Vector3d::Unit(e).cross(n).normalized();
    const Eigen::Vector3d t2 = n.cross(t1);
    auto at = [&](double u, double v) { return f(Eigen::Vector3d(n + u * t1 + v * t2)); };
    const double fpu = at(h, 0), fmu = at(-h, 0), fpv = at(0, h), fmv = at(0, -h);
    const double fpp = at(h, h), fpm = at(h, -h), fmp = at(-h, h), fmm = at(-h, -h);
    const Eigen::Vector2d g((fpu - fmu) / (2 * h), (fpv - fmv) / (2 * h));
    Eigen::Matrix2d H = Eigen::Matrix2d::Zero();
    H(0, 0) = (fpu - 2 * f0 + fmu) / (h * h);
    H(1, 1) = (fpv - 2 * f0 + fmv) / (h * h);
    H(0, 1) = H(1, 0) = (fpp - fpm - fmp + fmm) / (4 * h * h);
    const double det = H.determinant();
    if (!g.allFinite() || !H.allFinite() || !(H(0, 0) > 0) || !(det > 0)) {
      // Not convex at this scale (or the stencil left the real ellipsoids):
      // look closer.
      if ((h /= 4) < kMinStep) break;
      continue;
    }
    // The next stencil step: where the quadratic term of log(quality) is
    // ~1e-4, far above its rounding (~1e-11) yet inside the quadratic
    // region; a power of two so that it does not jitter with rounding.
    {
      const double tr = H(0, 0) + H(1, 1);
      const double lmax = 0.5 * (tr + std::sqrt(std::max(0.0, tr * tr - 4 * det)));
      int ex = 0;
      std::frexp(std::sqrt(target / lmax), &ex);
      h = std::ldexp(1.0, std::min(-3, std::max(-19, ex - 1)));
    }
    Eigen::Vector2d step = Eigen::Vector2d::Zero();
    step[0] = -(H(1, 1) * g[0] - H(0, 1) * g[1]) / det;
    step[1] = -(H(0, 0) * g[1] - H(0, 1) * g[0]) / det;
    const double len = step.norm();
    if (len > max_step) step *= max_step / len;
    const Eigen::Vector3d cand = (n + step[0] * t1 + step[1] * t2).normalized();
    const double fc = f(cand);
    if (!std::isfinite(fc) || fc > f0 + kSlack) {  // uphill: the model was too coarse
      if ((h /= 4) < kMinStep) break;
      continue;
    }
    n = cand;
    f0 = fc;
    ++out.iterations;
    if (step.norm() < 1e-4 * h) break;  // the next step would be at the noise floor
  }
  out.genes = n;
  out.quality = std::exp(f0);
  return out;
}

/// fit_ga_scale_free's test for samples that do not locate the centre: the
/// planes whose quality is within the noise of the best reach a centre more
/// than this many RMS sample spreads (conditioned units) from the samples'
/// mean, or more than twice as far (plus one spread) as the best's own.
constexpr double kFlatReach = 10;

/// GA fitness of fit_ga_scale_free's second stage, over the planes whose
/// solution has quality at most `q_limit` (the best quality plus its noise):
/// the most isotropic bounded one (centre within kMaxCentreDistance; the
/// largest 1 / cond(H), in (0, 1]), or with `reach` the one whose centre is
/// farthest from the samples (|b| in conditioned units, capped at 1e3).
/// Planes above the limit get -quality / q_limit (below -1, graded so that
/// the search is led to the feasible set), and the paper's penalty -500 when
/// the solution is not a real (bounded) ellipsoid.
template <class Scalar>
class IsotropyFitness {
 public:
  IsotropyFitness(const PlaneSolver<Scalar>& solver, double q_limit,
                  PlaneQuality quality = PlaneQuality::sampson, bool reach = false)
      : solver_(&solver), q_limit_(q_limit), quality_(quality), reach_(reach) {}

  double operator()(const Eigen::Vector3d& genes) const {
    const double penalty = -PaperFitness<Scalar>::kPenalty;
    const auto sol = solver_->solve(Plane<Scalar>(Vector3<Scalar>(genes.cast<Scalar>())));
    if (!sol.ok()) return penalty;
    const Scalar q = plane_quality<Scalar>(solver_->scatter(), solver_->count(), sol->k, quality_);
    if (!(q > 0) || !std::isfinite(q)) return penalty;
    const detail::CentredQuadric<Scalar> cq(sol->k);
    const Matrix3<Scalar>& H = cq.H;
    const Vector3<Scalar>& b = cq.b;
    if (!reach_ && !(b.norm() <= static_cast<Scalar>(kMaxCentreDistance))) return penalty;
    if (!std::isfinite(b.norm())) return penalty;
    if (static_cast<double>(q) > q_limit_) return -static_cast<double>(q) / q_limit_;
    if (reach_) return std::min(1e3, static_cast<double>(b.norm()));
    Vector3<Scalar> lam;
    if (detail::jacobi_eigen<Scalar, 3>(H, lam, nullptr) < 0 || !(lam[0] > 0)) return penalty;
    return static_cast<double>(lam[0] / lam[2]);
  }

 private:
  const PlaneSolver<Scalar>* solver_;
  double q_limit_;
  PlaneQuality quality_;
  bool reach_;
};

/// The paper's GA (Eq. 22-24) with ScaleFreeFitness instead of Eq. 22, its
/// best plane polished by polish_plane (`polish = false`: the GA's plane as
/// is). Where the samples do not locate the centre (see kFlatReach), the
/// plane of the most isotropic fit among those within the noise of the best
/// instead (two fast-preset GA runs, IsotropyFitness). FitReport::ga keeps
/// what the first GA found; FitReport::plane is the plane used.
template <class Scalar>
Result<FitReport<Scalar>> fit_ga_scale_free(const ConditionedScatter<Scalar>& cs,
                                            const GaSettings& set = GaSettings::paper(),
                                            const FitSettings& opt = {},
                                            PlaneQuality quality = PlaneQuality::sampson,
                                            bool polish = true) {
  return fit_ga_with(
      cs, set, [quality](const PlaneSolver<Scalar>& s) { return ScaleFreeFitness<Scalar>(s, quality); },
      opt, [quality, polish, &set](const PlaneSolver<Scalar>& s, const Eigen::Vector3d& g) {
        const Eigen::Vector3d p = polish ? polish_plane(s, g, quality).genes : g;
        // Where the samples do not locate the centre (a vehicle that barely
        // tilts), the quality is flat along ever larger ellipsoids and its
        // optimum can be anywhere along them, up to the unbounded limit
        // (docs/methods.md, "ga and ga-scale-free"). The band of planes
        // whose quality is within the noise of the best (the chi^2 95 %
        // quantile of 9 parameters over N - 9) then reaches far-away
        // centres: probe how far (a fast-preset GA), and if it reaches
        // kFlatReach or twice the best's distance, pick the most isotropic
        // bounded fit in the band instead (another fast-preset GA), as
        // auto does among its refined starts.
        const auto sol = s.solve(Plane<Scalar>(Vector3<Scalar>(p.cast<Scalar>())));
        if (!sol) return p;
        const auto e = ellipsoid_to_calibration<Scalar>(sol->k);
        if (!e) return p;
        const double q = static_cast<double>(plane_quality<Scalar>(s.scatter(), s.count(), sol->k, quality));
        const double n = static_cast<double>(s.count());
        if (!(q > 0) || !std::isfinite(q) || !(n > 9)) return p;
        const double q_limit = q * (1 + 16.92 / (n - 9));
        GaSettings probe = GaSettings::fast();
        probe.threads = set.threads;
        probe.seed = set.seed;
        const double centre = static_cast<double>(e->b.norm());
        if (centre <= kMaxCentreDistance) {
          const auto far = run_ga(IsotropyFitness<Scalar>(s, q_limit, quality, true), probe);
          const double reach = far ? far->fitness : 0.0;
          if (!(reach > kFlatReach || reach - centre > std::max(centre, 1.0))) return p;
        }
        const auto r = run_ga(IsotropyFitness<Scalar>(s, q_limit, quality), probe);
        return r && r->fitness > 0 ? r->genes : p;
      });
}

template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_ga_scale_free(const Eigen::MatrixBase<Derived>& X,
                                            const GaSettings& set = GaSettings::paper(),
                                            const FitSettings& opt = {},
                                            PlaneQuality quality = PlaneQuality::sampson,
                                            bool polish = true) {
  const auto cs = condition_samples<Scalar>(X);
  if (!cs) return cs.error();
  auto rep = fit_ga_scale_free(cs.value(), set, opt, quality, polish);
  if (rep) {
    rep->norm = norm_stats(rep->calibration, X);
    rep->norm_exact = true;
  }
  return rep;
}

}  // namespace magcal
