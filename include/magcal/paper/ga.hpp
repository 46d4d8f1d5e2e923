// magcal: genetic algorithm with simulated-annealing screening (Eq. 22-24,
// Table 1), searching the intersecting plane. Generic in the fitness and the
// execution backend.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

#include "magcal/detail/rng.hpp"
#include "magcal/detail/simd.hpp"
#include "magcal/paper/ga_result.hpp"
#include "magcal/parallel/omp.hpp"
#include "magcal/result.hpp"

namespace magcal {

/// GA options. Member defaults are the paper's Table 1 where it gives a
/// value; the operators it leaves open are magcal's choices (docs/ga.md).
struct GaSettings {
  int generations = 400;       ///< Table 1: maximum generation
  int population = 600;        ///< Table 1: population quantity
  double crossover = 0.85;     ///< Table 1: crossover probability
  double mutation = 0.2;       ///< Table 1: initial mutation probability (per gene)
  double temperature = 50.0;   ///< Table 1: initial temperature T (dimensionless, see below)
  /// Geometric cooling T_g = T_0 r^g, with r chosen so that the last
  /// generation runs at temperature * final_temperature_ratio.
  double final_temperature_ratio = 1e-4;
  /// The mutation probability decays linearly to mutation * this ratio.
  double final_mutation_ratio = 0.1;
  /// Gaussian mutation step (gene range is [-1, 1]), decaying geometrically
  /// from mutation_sigma to mutation_sigma_final.
  double mutation_sigma = 0.25;
  double mutation_sigma_final = 1e-3;
  int tournament = 2;          ///< tournament size for parent selection
  std::uint64_t seed = 0;
  /// Threads evaluating the population: 1 (default) serial, 0 all available
  /// (OpenMP), n that many. Results are identical for every value. A paper-
  /// size generation (600 planes) is ~25 us of work, so fork/join overhead
  /// eats most of the gain on small machines, and spinning OpenMP threads
  /// are costly when the cores are shared: parallelism is opt-in.
  int threads = 1;

  /// Table 1 exactly: 400 generations of 600 individuals.
  static GaSettings paper() { return GaSettings{}; }
  /// A lighter search (60 x 80) that reaches the same plane on tumble data.
  static GaSettings fast() {
    GaSettings s;
    s.generations = 60;
    s.population = 80;
    return s;
  }

  /// Checks ranges; returns an ok Error when all are valid.
  Error validate() const {
    if (population < 2)
      return make_error(ErrorCode::invalid_argument, "population must be at least 2");
    if (generations < 1)
      return make_error(ErrorCode::invalid_argument, "generations must be at least 1");
    if (!(crossover >= 0 && crossover <= 1))
      return make_error(ErrorCode::invalid_argument, "crossover probability must be in [0, 1]");
    if (!(mutation >= 0 && mutation <= 1))
      return make_error(ErrorCode::invalid_argument, "mutation probability must be in [0, 1]");
    if (!(temperature > 0) || !std::isfinite(temperature))
      return make_error(ErrorCode::invalid_argument, "temperature must be positive and finite");
    if (!(final_temperature_ratio > 0 && final_temperature_ratio <= 1))
      return make_error(ErrorCode::invalid_argument, "final_temperature_ratio must be in (0, 1]");
    if (!(final_mutation_ratio >= 0 && final_mutation_ratio <= 1))
      return make_error(ErrorCode::invalid_argument, "final_mutation_ratio must be in [0, 1]");
    if (!(mutation_sigma > 0) || !(mutation_sigma_final > 0) || !std::isfinite(mutation_sigma) ||
        !std::isfinite(mutation_sigma_final))
      return make_error(ErrorCode::invalid_argument, "mutation sigmas must be positive");
    if (tournament < 1)
      return make_error(ErrorCode::invalid_argument, "tournament size must be at least 1");
    if (threads < 0) return make_error(ErrorCode::invalid_argument, "threads must be >= 0");
    return Error{};
  }
};


namespace detail {

template <class F, class = void>
struct has_batch_evaluate : std::false_type {};
template <class F>
struct has_batch_evaluate<F, std::void_t<decltype(std::declval<const F&>().evaluate(
                                 std::declval<const Eigen::Vector3d*>(), std::declval<double*>(), 0))>>
    : std::true_type {};

/// Evaluates fitness(genes[i]) into out[i] for i in [begin, end); uses the
/// fitness' batch `evaluate(genes, out, n)` when it has one.
template <class Fitness>
void evaluate_range(const Fitness& fitness, const Eigen::Vector3d* genes, double* out, int begin,
                    int end) {
  if constexpr (has_batch_evaluate<Fitness>::value) {
    fitness.evaluate(genes + begin, out + begin, end - begin);
  } else {
    for (int i = begin; i < end; ++i) out[i] = static_cast<double>(fitness(genes[i]));
  }
}

/// Reflects a gene once at the bounds of [-1, 1] (keeps the distribution
/// smooth there; exact for |x| <= 3, which covers every child of the default
/// settings), then clamps; lane-wise on a Pack<double, L> (L = 1: a double).
/// min(x, 2 - x) is 2 - x exactly when x > 1, max(x, -2 - x) is -2 - x
/// exactly when x < -1: branch-free selects, with std::min / std::max's
/// operand order.
template <int L = 1>
MAGCAL_ALWAYS_INLINE typename Pack<double, L>::V clamp_gene(typename Pack<double, L>::V x) {
  using DP = Pack<double, L>;
  const typename DP::V two = DP::bc(2.0), mtwo = DP::bc(-2.0), one = DP::bc(1.0),
                       mone = DP::bc(-1.0);
  x = DP::select(two - x < x, two - x, x);       // std::min(x, 2 - x)
  x = DP::select(x < mtwo - x, mtwo - x, x);     // std::max(x, -2 - x)
  x = DP::select(mone < x, x, mone);             // std::max(-1.0, x)
  return DP::select(x < one, x, one);            // std::min(1.0, x)
}

inline double median_abs(std::vector<double> v) {
  if (v.empty()) return 1.0;
  for (double& x : v) x = std::abs(x);
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid] > 0 ? v[mid] : 1.0;
}

}  // namespace detail

/// Runs the GA. `fitness(const Eigen::Vector3d& genes)` returns S, larger is
/// better; it must be thread-safe (const) and treat genes as a plane normal.
/// Invalid individuals should return a large negative S (the paper's
/// penalty, Eq. 23). The result depends only on the settings and the seed,
/// never on the backend or thread count: every slot draws from its own
/// random stream and writes only its own slot. All buffers are allocated
/// before the first generation.
template <class Fitness, class Backend>
Result<GaResult> run_ga(const Fitness& fitness, const GaSettings& set, const Backend& backend) {
  if (const Error e = set.validate()) return e;
  const int P = set.population;
  const int G = set.generations;
  std::vector<Eigen::Vector3d> pop(static_cast<std::size_t>(P)), child(static_cast<std::size_t>(P));
  std::vector<double> fit(static_cast<std::size_t>(P)), cfit(static_cast<std::size_t>(P));
  std::vector<int> parent(static_cast<std::size_t>(P));
  std::vector<double> uacc(static_cast<std::size_t>(P));
  GaResult res;
  res.history.reserve(static_cast<std::size_t>(G));

  // Generation 0: uniform in the gene box, away from the zero vector.
  backend.for_range(P, [&](int begin, int end) {
    for (int i = begin; i < end; ++i) {
      detail::Rng rng(set.seed, 0xA11CEull, static_cast<std::uint64_t>(i));
      Eigen::Vector3d g;
      do {
        g = Eigen::Vector3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
      } while (g.squaredNorm() < 1e-2);
      pop[static_cast<std::size_t>(i)] = g;
    }
    detail::evaluate_range(fitness, pop.data(), fit.data(), begin, end);
  });
  res.evaluations += P;

  // Metropolis normalisation: fitness differences are measured in units of
  // the median |S| of generation 0, so T does not depend on the units of the
  // data or on the scale of the fitness.
  {
    std::vector<double> valid;
    valid.reserve(static_cast<std::size_t>(P));
    for (double f : fit)
      if (std::isfinite(f) && f > 0) valid.push_back(f);
    res.fitness_scale = detail::median_abs(valid);
  }
  const double inv_scale = 1.0 / res.fitness_scale;

  int best = static_cast<int>(std::max_element(fit.begin(), fit.end()) - fit.begin());
  Eigen::Vector3d best_genes = pop[static_cast<std::size_t>(best)];
  double best_fit = fit[static_cast<std::size_t>(best)];
  const double cool =
      G > 1 ? std::pow(set.final_temperature_ratio, 1.0 / static_cast<double>(G - 1)) : 1.0;
  const double sig_decay =
      G > 1 ? std::pow(set.mutation_sigma_final / set.mutation_sigma, 1.0 / (G - 1)) : 1.0;

  const detail::FastMod modP(static_cast<std::uint32_t>(P));
  // Per-child randomness (docs/ga.md, "Determinism"): child i of generation
  // g reads its own segment of one SplitMix64 sequence, `tournament` + 6
  // draws long: t draws of two 32-bit candidate indices each, one
  // of four 16-bit decisions (crossover, mutation of each gene), one of
  // three 21-bit BLX uniforms, three mutation normals and one Metropolis
  // uniform. Every draw is made whether it is used or not, so the child's
  // operators are branch-free selects.
  const std::uint64_t stride = static_cast<std::uint64_t>(set.tournament + 6);
  // Probabilities as thresholds on 16-bit uniforms (p rounded to 2^-16).
  auto threshold16 = [](double p) {
    return static_cast<std::uint32_t>(std::llround(p * 65536.0));
  };
  const std::uint32_t cross_thr = threshold16(set.crossover);
  const std::uint64_t seed_key = detail::mix64(set.seed ^ 0x6A09E667F3BCC909ull);

  // The children of slots [begin, end), kL slots at a time across SIMD
  // lanes (structure of arrays: lane l is slot i0 + l). Every slot goes
  // through the same vector code, tail lanes included (their results are
  // dropped), so a child does not depend on the range it is built in, and
  // the integer work (SplitMix64, FastMod) is exact: the draws are those of
  // Rng::segment, next() and below() in the order given above.
  constexpr int kL = detail::simd_lanes<double>();
  using UP = detail::UPack<kL>;
  using DP = detail::Pack<double, kL>;
  using U = typename UP::U;
  using V = typename UP::V;
  using M = typename UP::M;
  const std::uint64_t seg_step = stride * 0x9E3779B97F4A7C15ull;
  const U lane_offset = UP::iota() * seg_step;
  auto make_children = [&](int begin, int end, std::uint64_t base, std::uint32_t mthr,
                           double sig) {
    const double* const fitp = fit.data();  // the previous generation (swapped each one)
    const double* const popp = pop.data()->data();
    const U cthr = UP::bc(cross_thr), mthrv = UP::bc(mthr);
    const U one_bits = UP::bc(0x3FF0000000000000ull);
    const int tour = set.tournament;
    for (int i0 = begin; i0 < end; i0 += kL) {
      U state = UP::bc(base + static_cast<std::uint64_t>(i0) * seg_step) + lane_offset;
      auto draw = [&state]() {
        state += 0x9E3779B97F4A7C15ull;
        U z = state;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
      };
      // Tournaments: candidates 0 .. t-1 for the first parent, t .. 2t-1
      // for the second, two per draw (low half first). Ties keep the
      // earlier candidate.
      U w[2];
      {
        U r = UP::bc(0);
        int t = 0;
        for (int k = 0; k < 2; ++k) {
          U wk = UP::bc(0);
          V fk = DP::bc(0);
          for (int j = 0; j < tour; ++j, ++t) {
            if ((t & 1) == 0) r = draw();
            const U c = modP.mod_lanes(r & 0xFFFFFFFFull);
            r >>= 32;
            const V fc = UP::gather(fitp, c);
            if (j == 0) {
              wk = c, fk = fc;
            } else {
              const M take = fc > fk;
              wk = UP::select(take, c, wk);
              fk = DP::select(take, fc, fk);
            }
          }
          w[k] = wk;
        }
      }
      const U dec = draw();
      const U ub = draw();
      V x[3], m0[3];
      for (int d = 0; d < 3; ++d) {
        x[d] = UP::gather(popp + d, w[0], 3);
        m0[d] = UP::gather(popp + d, w[1], 3);
      }
      // Blend crossover (BLX-0.5) with the mate's sign aligned: (a, b, g)
      // and -(a, b, g) are the same plane. Branch-free selects (the
      // decisions are random).
      const V dot = m0[0] * x[0] + m0[1] * x[1] + m0[2] * x[2];
      const V sgn = UP::as_double((UP::bits(dot) & 0x8000000000000000ull) | one_bits);  // copysign(1, dot)
      const M cross = (dec & 0xFFFFull) < cthr;
      V y[3];
      for (int d = 0; d < 3; ++d) {
        const V md = sgn * m0[d];
        const V lo = DP::select(md < x[d], md, x[d]), hi = DP::select(x[d] < md, md, x[d]);
        // 21-bit uniform: the field placed at the top of a [1, 2) mantissa.
        const V u = UP::as_double((((ub >> (21 * d)) & 0x1FFFFFull) << 31) | one_bits) - 1.0;
        const V blx = (lo - 0.5 * (hi - lo)) + 2.0 * (hi - lo) * u;
        // Mutation: a near-normal step with probability pm per gene: the
        // Irwin-Hall sum of the draw's four 16-bit fields (Rng::normal_from),
        // two fields per 32-bit half at a time.
        const M mut = ((dec >> (16 * (d + 1))) & 0xFFFFull) < mthrv;
        const U rn = draw();
        const U pair = (rn & 0x0000FFFF0000FFFFull) + ((rn >> 16) & 0x0000FFFF0000FFFFull);
        const U sum = (pair & 0xFFFFFFFFull) + (pair >> 32);  // < 2^18
        // sum as a double: exact through the mantissa of 2^52.
        const V sd = UP::as_double(sum | 0x4330000000000000ull) - 0x1.0p52;
        const V step = sig * ((sd - 4 * 32767.5) * (1.7320508075688772 / 65536.0));
        y[d] = detail::clamp_gene<kL>(DP::select(cross, blx, x[d]) +
                                      DP::select(mut, step, DP::bc(0.0)));
      }
      const M tiny = y[0] * y[0] + y[1] * y[1] + y[2] * y[2] < 1e-12;
      for (int d = 0; d < 3; ++d) y[d] = DP::select(tiny, x[d], y[d]);
      // Metropolis uniform, 53 bits (Rng::uniform): the high 52 through a
      // [1, 2) mantissa, the lowest as 0 or 2^-53 (both steps exact).
      const U ru = draw();
      const V ua = (UP::as_double((ru >> 12) | one_bits) - 1.0) +
                   UP::as_double((0 - ((ru >> 11) & 1ull)) & 0x3CA0000000000000ull);
      const int g = end - i0 < kL ? end - i0 : kL;
      for (int l = 0; l < g; ++l) {
        const std::size_t si = static_cast<std::size_t>(i0 + l);
        child[si] = Eigen::Vector3d(DP::get(y[0], l), DP::get(y[1], l), DP::get(y[2], l));
        parent[si] = static_cast<int>(UP::get(w[0], l));
        uacc[si] = DP::get(ua, l);
      }
    }
  };

  for (int gen = 0; gen < G; ++gen) {
    const double frac = G > 1 ? static_cast<double>(gen) / (G - 1) : 0.0;
    const double T = set.temperature * std::pow(cool, gen);
    const double pm = set.mutation * (1.0 - (1.0 - set.final_mutation_ratio) * frac);
    const double sigma = set.mutation_sigma * std::pow(sig_decay, gen);
    const std::uint32_t mut_thr = threshold16(pm);
    const double dscale = inv_scale / T;
    const std::uint64_t base =
        detail::mix64(seed_key ^ (static_cast<std::uint64_t>(gen + 1) * 0xD1B54A32D192ED03ull));

    // Selection, crossover, mutation, evaluation: one stream per slot.
    backend.for_range(P, [&](int begin, int end) {
      make_children(begin, end, base, mut_thr, sigma);
      detail::evaluate_range(fitness, child.data(), cfit.data(), begin, end);
      // Simulated-annealing screening (Eq. 24): the child replaces its
      // parent if it is fitter, else if u < exp((S(y) - S(x)) / T). exp is
      // evaluated only when the bounds 1 + d <= exp(d) <= 1 / (1 - d)
      // (d <= 0) do not decide. Reads only the old population; writes only
      // slots [begin, end).
      for (int i = begin; i < end; ++i) {
        const std::size_t si = static_cast<std::size_t>(i);
        const std::size_t sp = static_cast<std::size_t>(parent[si]);
        const double sy = cfit[si], sx = fit[sp];
        // A fitter child gives d >= 0, so u < 1 + d accepts it too; the
        // comparison sy >= sx only adds equal infinities. Branch-free but
        // for the rare case that needs exp.
        const double d = (sy - sx) * dscale, u = uacc[si];
        bool accept = (sy >= sx) | (u < 1.0 + d);
        if (!accept & !(u * (1.0 - d) >= 1.0)) accept = u < std::exp(d);
        const Eigen::Vector3d& src = accept ? child[si] : pop[sp];
        child[si] = src;
        cfit[si] = accept ? sy : sx;
      }
    });
    res.evaluations += P;
    pop.swap(child);
    fit.swap(cfit);

    // Elitism: the best individual so far survives in slot 0.
    best = static_cast<int>(std::max_element(fit.begin(), fit.end()) - fit.begin());
    if (fit[static_cast<std::size_t>(best)] > best_fit) {
      best_fit = fit[static_cast<std::size_t>(best)];
      best_genes = pop[static_cast<std::size_t>(best)];
    } else {
      pop[0] = best_genes;
      fit[0] = best_fit;
    }
    res.history.push_back(best_fit);
  }
  res.genes = best_genes;
  res.fitness = best_fit;
  return res;
}

/// run_ga with the default backend and `set.threads` threads.
template <class Fitness>
Result<GaResult> run_ga(const Fitness& fitness, const GaSettings& set) {
  if (set.threads == 1) return run_ga(fitness, set, SerialBackend{});
  DefaultBackend be;
#ifdef _OPENMP
  be.num_threads = set.threads;
#endif
  return run_ga(fitness, set, be);
}

}  // namespace magcal
