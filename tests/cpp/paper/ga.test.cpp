// The genetic algorithm with simulated-annealing screening (ga.hpp,
// Eq. 22-24, Table 1) and the paper's fitness (fitness.hpp).
#include "catch.hpp"
#include "test_util.hpp"

#include <cstring>

using magcal::GaResult;
using magcal::GaSettings;
using magcal::PaperFitness;
using magcal::Plane;
using magcal::PlaneSolver;
using magcal_test::paper_fitness;
using magcal_test::rel;
using magcal_test::solver_lambda;
using magcal_test::solver_solve;

namespace {

/// S = -(distance of the normalised genes from +-target): maximum 0 at +-target.
struct DirectionFitness {
  Eigen::Vector3d target;
  double operator()(const Eigen::Vector3d& g) const {
    const Eigen::Vector3d u = g.normalized();
    return -std::min((u - target).norm(), (u + target).norm());
  }
};

/// A positive fitness with its maximum at +-target, times a constant factor.
struct ScaledFitness {
  Eigen::Vector3d target;
  double factor;
  double operator()(const Eigen::Vector3d& g) const {
    const double c = g.normalized().dot(target);
    return factor / (1e-3 + 1 - c * c);
  }
};

void require_identical(const GaResult& a, const GaResult& b) {
  CHECK(a.genes == b.genes);
  CHECK(a.fitness == b.fitness);
  CHECK(a.history == b.history);
  CHECK(a.evaluations == b.evaluations);
  CHECK(a.fitness_scale == b.fitness_scale);
}

/// N rho^4, rho the RMS distance of the raw samples from their mean: the
/// fitness is S = N rho^4 / lambda (lambda in the same units as rho).
double n_rho4(const Eigen::MatrixXd& X) {
  const Eigen::RowVector3d mean = X.colwise().mean();
  const double rho2 = (X.rowwise() - mean).rowwise().squaredNorm().mean();
  return static_cast<double>(X.rows()) * rho2 * rho2;
}

magcal_test::Case tumble(double noise = 0.01, int n = 1500, std::uint64_t seed = 3) {
  magcal_test::Spec s;
  s.noise = noise;
  s.n = n;
  s.seed = seed;
  return magcal_test::make_case(s);
}

}  // namespace

TEST_CASE("GaSettings::paper() is Table 1 and validate() checks ranges", "[ga]") {
  const GaSettings p = GaSettings::paper();
  CHECK(p.generations == 400);
  CHECK(p.population == 600);
  CHECK(p.crossover == 0.85);
  CHECK(p.mutation == 0.2);
  CHECK(p.temperature == 50.0);
  const GaSettings d;  // defaults are the paper's
  CHECK(d.generations == 400);
  CHECK(d.population == 600);
  CHECK_FALSE(p.validate());
  const GaSettings f = GaSettings::fast();
  CHECK_FALSE(f.validate());
  CHECK(f.population < p.population);
  CHECK(f.generations < p.generations);

  auto code_of = [](const GaSettings& s) { return s.validate().code; };
  auto detail_of = [](const GaSettings& s) { return std::string(s.validate().detail); };
  GaSettings s;
  s.population = 1;
  CHECK(code_of(s) == magcal::ErrorCode::invalid_argument);
  CHECK(detail_of(s).find("population") != std::string::npos);
  s.population = 2;
  CHECK_FALSE(s.validate());
  s.population = -3;
  CHECK(code_of(s) == magcal::ErrorCode::invalid_argument);
  s = GaSettings();
  s.generations = 0;
  CHECK(code_of(s) == magcal::ErrorCode::invalid_argument);
  CHECK(detail_of(s).find("generations") != std::string::npos);
  for (const double x : {-0.01, 1.01, std::numeric_limits<double>::quiet_NaN()}) {
    s = GaSettings();
    s.crossover = x;
    CHECK(code_of(s) == magcal::ErrorCode::invalid_argument);
    CHECK(detail_of(s).find("crossover") != std::string::npos);
  }
  for (const double x : {0.0, 1.0}) {
    s = GaSettings();
    s.crossover = x;
    CHECK_FALSE(s.validate());
  }
  s = GaSettings();
  s.mutation = 1.5;
  CHECK(detail_of(s).find("mutation") != std::string::npos);
  s = GaSettings();
  s.temperature = 0;
  CHECK(detail_of(s).find("temperature") != std::string::npos);
  s = GaSettings();
  s.tournament = 0;
  CHECK(code_of(s) == magcal::ErrorCode::invalid_argument);
  s = GaSettings();
  s.threads = -1;
  CHECK(code_of(s) == magcal::ErrorCode::invalid_argument);
  // run_ga refuses invalid settings instead of running.
  s = GaSettings();
  s.population = 1;
  const auto r = magcal::run_ga(DirectionFitness{Eigen::Vector3d::UnitZ()}, s);
  REQUIRE_FALSE(r.ok());
  CHECK(r.code() == magcal::ErrorCode::invalid_argument);
  CHECK(std::string(r.message().c_str()).find("population") != std::string::npos);
}

TEST_CASE("run_ga finds the known maximum of an analytic fitness", "[ga]") {
  for (const Eigen::Vector3d& dir :
       {Eigen::Vector3d(0.3, -0.5, 0.8), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-0.6, 0.6, 0.5)}) {
    const Eigen::Vector3d target = dir.normalized();
    GaSettings s = magcal_test::small_ga(3, 60, 80);
    const auto r = magcal::run_ga(DirectionFitness{target}, s);
    REQUIRE(r.ok());
    const Eigen::Vector3d u = r->genes.normalized();
    const double dist = std::min((u - target).norm(), (u + target).norm());
    INFO("target " << target.transpose() << " found " << u.transpose());
    CHECK(dist < 5e-3);
    CHECK(r->fitness == -dist);
    // Every gene stays in the box [-1, 1] of Eq. 18's search.
    CHECK(r->genes.cwiseAbs().maxCoeff() <= 1.0);
  }
}

TEST_CASE("run_ga: history, evaluations and determinism", "[ga]") {
  const ScaledFitness fit{Eigen::Vector3d(0.2, 0.9, -0.4).normalized(), 1.0};
  const GaSettings s = magcal_test::small_ga(42, 30, 25);
  const auto a = magcal::run_ga(fit, s);
  const auto b = magcal::run_ga(fit, s);
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  require_identical(a.value(), b.value());
  REQUIRE(a->history.size() == 25u);
  for (std::size_t i = 1; i < a->history.size(); ++i) CHECK(a->history[i] >= a->history[i - 1]);
  CHECK(a->history.back() == a->fitness);
  CHECK(a->evaluations == 30 * 26);
  CHECK(a->fitness == fit(a->genes));
  // fitness_scale: the median |S| of generation 0 (positive fitness here).
  CHECK(a->fitness_scale > 0);
  // A different seed gives a different search.
  GaSettings s2 = s;
  s2.seed = 43;
  const auto c = magcal::run_ga(fit, s2);
  REQUIRE(c.ok());
  CHECK(c->genes != a->genes);
  CHECK(c->history != a->history);
}

TEST_CASE("Metropolis screening is independent of the fitness' scale", "[ga]") {
  // S and 1024 S (an exact power of two) must give the very same run: the
  // acceptance exp(dS / T) is measured in units of the median |S|.
  const Eigen::Vector3d t = Eigen::Vector3d(0.5, -0.1, 0.7).normalized();
  const GaSettings s = magcal_test::small_ga(5, 30, 30);
  const auto a = magcal::run_ga(ScaledFitness{t, 1.0}, s);
  const auto b = magcal::run_ga(ScaledFitness{t, 1024.0}, s);
  const auto c = magcal::run_ga(ScaledFitness{t, 1.0 / 4096}, s);
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  REQUIRE(c.ok());
  CHECK(b->genes == a->genes);
  CHECK(c->genes == a->genes);
  CHECK(b->fitness == 1024.0 * a->fitness);
  CHECK(b->fitness_scale == 1024.0 * a->fitness_scale);
}

TEST_CASE("GA results do not depend on the backend or the thread count", "[ga]") {
  const auto c = tumble();
  const auto cs = magcal::condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const auto solver = PlaneSolver<double>::create(cs.value());
  REQUIRE(solver.ok());
  const PaperFitness<double> fitness(solver.value());
  GaSettings s = magcal_test::small_ga(11, 50, 20);

  s.threads = 1;
  const auto t1 = magcal::run_ga(fitness, s);
  s.threads = 2;
  const auto t2 = magcal::run_ga(fitness, s);
  s.threads = 0;  // all available (OpenMP if compiled in)
  const auto t0 = magcal::run_ga(fitness, s);
  const auto serial = magcal::run_ga(fitness, s, magcal::SerialBackend{});
  magcal::OmpBackend omp3;
  omp3.num_threads = 3;
  const auto o3 = magcal::run_ga(fitness, s, omp3);
  const auto def = magcal::run_ga(fitness, s, magcal::DefaultBackend{});
  for (const auto* r : {&t1, &t2, &t0, &serial, &o3, &def}) REQUIRE(r->ok());
  for (const auto* r : {&t2, &t0, &serial, &o3, &def}) require_identical(r->value(), t1.value());
#ifdef _OPENMP
  CHECK(omp3.threads() == 3);
#endif
  CHECK(magcal::SerialBackend{}.threads() == 1);
}

TEST_CASE("PaperFitness is S = 1 / lambda_hat, lambda_hat = lambda / (N rho^4) (Eq. 22)", "[ga]") {
  const auto c = tumble(0.01, 1200, 4);
  const auto cs = magcal::condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const auto solver = PlaneSolver<double>::create(cs.value());
  REQUIRE(solver.ok());
  const PaperFitness<double> fit(solver.value());
  const PaperFitness<double> fit_any(solver.value(), false);
  std::mt19937_64 rng(5);
  for (int t = 0; t < 20; ++t) {
    const Eigen::Vector3d n = magcal_test::normal_on_branch(rng, t % 3);
    // Computed in input units: dimensionless, so the same in any units.
    const double lam = cs->to_input_lambda(solver_lambda(*solver, n));
    CHECK(rel(paper_fitness(fit, n), n_rho4(c.X) / lam) < 1e-9);
    CHECK(rel(paper_fitness(fit_any, n), n_rho4(c.X) / lam) < 1e-9);
  }
  // The GA's batch evaluation gives each individual the same S as one at a time.
  std::vector<Eigen::Vector3d> genes;
  for (int t = 0; t < 300; ++t) genes.push_back(magcal_test::normal_on_branch(rng, t % 3));
  genes[17] = Eigen::Vector3d::Zero();
  std::vector<double> batch(genes.size());
  magcal_test::paper_fitness_batch(fit, genes.data(), batch.data(), static_cast<int>(genes.size()));
  for (std::size_t i = 0; i < genes.size(); ++i) CHECK(batch[i] == paper_fitness(fit, genes[i]));
  CHECK(batch[17] == -PaperFitness<double>::kPenalty);
  // An invalid plane gets the penalty (Eq. 23 with |p| >= 0.001).
  CHECK(paper_fitness(fit, Eigen::Vector3d::Zero()) == -PaperFitness<double>::kPenalty);
  CHECK(paper_fitness(fit_any, Eigen::Vector3d::Zero()) == -PaperFitness<double>::kPenalty);
  CHECK(PaperFitness<double>::kPenalty == 500.0);
}

TEST_CASE("is_real_ellipsoid agrees with ellipsoid_to_calibration", "[ga]") {
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int real = 0, not_real = 0;
  for (int t = 0; t < 400; ++t) {
    magcal::Vector10<double> k;
    for (int i = 0; i < 10; ++i) k[i] = u(rng);
    if (t % 2) k.head<3>() = k.head<3>().cwiseAbs() + Eigen::Vector3d::Constant(1.0);  // more ellipsoids
    const bool a = magcal::is_real_ellipsoid<double>(k);
    const bool b = magcal::ellipsoid_to_calibration<double>(k).ok();
    CHECK(a == b);
    (a ? real : not_real)++;
  }
  CHECK(real > 20);
  CHECK(not_real > 20);
}

TEST_CASE("fit_ga minimises lambda over planes better than 200 random planes", "[ga]") {
  const auto c = tumble(0.01, 2000, 7);
  const auto cs = magcal::condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const auto solver = PlaneSolver<double>::create(cs.value());
  REQUIRE(solver.ok());
  const auto fit = magcal::fit_ga(cs.value(), GaSettings::fast());
  REQUIRE(fit.ok());
  const double lam_ga = solver_lambda(*solver, fit->ga.genes);
  // The report's lambda is that plane's lambda in input units, and the GA's
  // fitness is N rho^4 / lambda.
  CHECK(rel(fit->lambda, cs->to_input_lambda(lam_ga)) < 1e-9);
  CHECK(rel(fit->ga.fitness, n_rho4(c.X) / fit->lambda) < 1e-9);
  CHECK(fit->plane.normal == fit->ga.genes);
  CHECK(fit->ga.history.size() == static_cast<std::size_t>(GaSettings::fast().generations));
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int admissible = 0;
  for (int t = 0; t < 200; ++t) {
    const Eigen::Vector3d n(u(rng), u(rng), u(rng));
    const auto sol = solver_solve(*solver, Plane<double>(n));
    if (!sol.ok() || !magcal::is_real_ellipsoid<double>(sol->k)) continue;  // penalised planes
    ++admissible;
    CHECK(lam_ga <= sol->lambda);
  }
  CHECK(admissible > 150);
}

TEST_CASE("fit_ga: same plane and scaled calibration in two units", "[ga]") {
  const auto c = tumble(0.01, 1500, 9);
  const Eigen::MatrixXd X2 = c.X * 1e4;
  const GaSettings s = magcal_test::small_ga(13, 40, 30);
  const auto f1 = magcal::fit_ga<double>(c.X, s);
  const auto f2 = magcal::fit_ga<double>(X2, s);
  REQUIRE(f1.ok());
  REQUIRE(f2.ok());
  CHECK(f2->ga.genes == f1->ga.genes);
  CHECK(rel(f2->calibration.b, Eigen::Vector3d(1e4 * f1->calibration.b)) < 1e-9);
  CHECK(rel(f2->calibration.G, Eigen::Matrix3d(1e-4 * f1->calibration.G)) < 1e-9);
  CHECK(rel(f2->lambda, 1e16 * f1->lambda) < 1e-9);
}

TEST_CASE("fit_ga with GaSettings::fast() and the full paper preset", "[ga][paper]") {
  const auto c = tumble(0.01, 2000, 10);
  const auto fast = magcal::fit_ga<double>(c.X, GaSettings::fast());
  REQUIRE(fast.ok());
  const double u = 0.01 / std::sqrt(2000.0);  // tolerances as in plane_solver.test.cpp
  CHECK((fast->calibration.b - c.b).norm() < 12 * u);
  CHECK((fast->calibration.H() - c.H()).norm() < 42 * u + 30 * 1e-4);
  // Table 1: 400 generations of 600 (240 600 fitness evaluations); the fast
  // 3x3 path makes this a fraction of a second.
  const auto paper = magcal::fit_ga<double>(c.X, GaSettings::paper());
  REQUIRE(paper.ok());
  CHECK(paper->ga.history.size() == 400u);
  CHECK(paper->ga.evaluations == 600 * 401);
  CHECK((paper->calibration.b - c.b).norm() < 12 * u);
  CHECK((paper->calibration.H() - c.H()).norm() < 42 * u + 30 * 1e-4);
  // The long search is at least as good as the short one (up to the
  // last digits: both converge on the same optimum).
  CHECK(paper->ga.fitness >= fast->ga.fitness * (1 - 1e-9));
}

TEST_CASE("FastMod gives x % d exactly (the GA's tournament draws)", "[ga]") {
  std::mt19937_64 rng(5);
  for (const std::uint32_t d : {1u, 2u, 3u, 7u, 80u, 600u, 601u, 1024u, 65537u, 2147483647u,
                                4294967295u}) {
    const magcal::detail::FastMod m(d);
    // mod_lanes lane by lane, as the GA's vectorised child loop uses it (a
    // vector of lanes, and a plain uint64).
    constexpr int L = magcal::detail::simd_lanes<double>();
    using UP = magcal::detail::UPack<L>;
    for (std::uint32_t x : {0u, 1u, d - 1, d, d + 1, 2147483647u, 4294967295u}) {
      CHECK(m.mod_lanes(std::uint64_t{x}) == x % d);
    }
    for (int i = 0; i < 2000; i += L) {
      std::uint32_t xs[L];
      std::uint64_t lanes[L];
      for (int l = 0; l < L; ++l) lanes[l] = xs[l] = static_cast<std::uint32_t>(rng());
      typename UP::U v = UP::bc(0);
      static_assert(sizeof v == sizeof lanes, "one 64-bit lane per value");
      std::memcpy(&v, lanes, sizeof v);
      const typename UP::U r = m.mod_lanes(v);
      for (int l = 0; l < L; ++l) {
        CHECK(m.mod_lanes(std::uint64_t{xs[l]}) == xs[l] % d);
        CHECK(UP::get(r, l) == xs[l] % d);
      }
    }
  }
}

TEST_CASE("SplitMix64 on SIMD lanes draws what the scalar generator draws", "[ga]") {
  using magcal::detail::SplitMix64;
  constexpr int L = magcal::detail::simd_lanes<double>();
  using UP = magcal::detail::UPack<L>;
  using DP = magcal::detail::Pack<double, L>;
  std::mt19937_64 seeds(11);
  for (int rep = 0; rep < 50; ++rep) {
    std::uint64_t s[L];
    for (int l = 0; l < L; ++l) s[l] = seeds();
    typename UP::U v = UP::bc(0);
    std::memcpy(&v, s, sizeof v);
    SplitMix64<typename UP::U> lanes{v};
    for (int k = 0; k < 8; ++k) {
      const typename UP::U r = lanes.next();
      const typename UP::V u = magcal::detail::uniform53<L>(r);
      const typename UP::V z = magcal::detail::irwin_hall4<L>(r);
      for (int l = 0; l < L; ++l) {
        SplitMix64<std::uint64_t> one{s[l]};
        for (int j = 0; j < k; ++j) one.next();
        const std::uint64_t x = one.next();
        CHECK(UP::get(r, l) == x);
        // The definitions: the top 53 bits as a fraction, and the centred,
        // scaled sum of the four 16-bit fields.
        CHECK(DP::get(u, l) == static_cast<double>(x >> 11) * 0x1.0p-53);
        const double sum = static_cast<double>((x & 0xFFFF) + ((x >> 16) & 0xFFFF) +
                                               ((x >> 32) & 0xFFFF) + (x >> 48));
        CHECK(DP::get(z, l) == (sum - 4 * 32767.5) * (1.7320508075688772 / 65536.0));
        CHECK(magcal::detail::uniform53<1>(x) == DP::get(u, l));
      }
    }
  }
  // mix64 is the first draw from a state.
  CHECK(magcal::detail::mix64(0) == SplitMix64<std::uint64_t>{0}.next());
  CHECK(magcal::detail::mix64(0) == 0xE220A8397B1DCDAFull);  // SplitMix64's first output from seed 0
}
