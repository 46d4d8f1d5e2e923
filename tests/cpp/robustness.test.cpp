// Hardening (docs/robustness.md): streaming, chunked and per-thread merged
// accumulation against the batch fit; units; extreme offsets and scales;
// float against double and float's refusal of what it cannot resolve;
// duplicated samples.
#include <thread>

#include "catch.hpp"
#include "test_util.hpp"

using magcal::ErrorCode;
using magcal::Plane;
using magcal::ScatterAccumulator;
using magcal_test::rel;

namespace {

magcal_test::Case full_case(double noise, int n, std::uint64_t seed, double scale = 1.0,
                            const Eigen::Vector3d& offset = Eigen::Vector3d(0.4, -0.25, 0.6)) {
  magcal_test::Spec s;
  s.noise = noise;
  s.n = n;
  s.seed = seed;
  auto c = magcal_test::make_case(s, magcal_test::default_K(), offset);
  c.X *= scale;
  c.b *= scale;
  c.K *= scale;
  return c;
}

bool contains(const char* text, const char* what) {
  return std::string(text).find(what) != std::string::npos;
}

const Plane<double> kPlanes[] = {Plane<double>(0, 0, 1), Plane<double>(0.9, -0.3, 0.2),
                                 Plane<double>(0.1, 1.0, -0.4)};

}  // namespace

TEST_CASE("sample by sample and chunked and per-thread merged sums give the batch fit to 1e-12",
          "[robustness][scatter]") {
  // Unit scale with a small offset, and microtesla with 20 fields of hard iron.
  for (const double offset : {1.0, 20.0}) {
    const auto c = full_case(0.01, 3000, 31, offset == 1.0 ? 1.0 : 48.0,
                             Eigen::Vector3d(0.4, -0.25, 0.6) * offset);
    const Eigen::MatrixXd& X = c.X;
    const auto batch = magcal::condition_samples<double>(X);
    REQUIRE(batch.ok());

    ScatterAccumulator<double> one;  // one sample at a time
    for (Eigen::Index r = 0; r < X.rows(); ++r) one.add(Eigen::Vector3d(X.row(r).transpose()));

    ScatterAccumulator<double> chunked;  // uneven chunks through add_rows
    for (Eigen::Index r = 0, len = 1; r < X.rows(); r += len, len = len * 3 % 257 + 1)
      chunked.add_rows(X.middleRows(r, std::min<Eigen::Index>(len, X.rows() - r)));

    // Four threads, each its own accumulator over a quarter, then merged.
    ScatterAccumulator<double> part[4];
    std::vector<std::thread> pool;
    const Eigen::Index q = X.rows() / 4;
    for (int t = 0; t < 4; ++t)
      pool.emplace_back([&, t] {
        const Eigen::Index end = t == 3 ? X.rows() : (t + 1) * q;
        part[t].add_rows(X.middleRows(t * q, end - t * q));
      });
    for (auto& th : pool) th.join();
    ScatterAccumulator<double> merged;
    for (const auto& p : part) merged.merge(p);

    for (const ScatterAccumulator<double>* acc : {&one, &chunked, &merged}) {
      REQUIRE(acc->count() == X.rows());
      const auto cs = acc->conditioned();
      REQUIRE(cs.ok());
      for (const Plane<double>& p : kPlanes) {
        const auto fb = magcal::fit_plane(batch.value(), p);
        const auto fs = magcal::fit_plane(cs.value(), p);
        REQUIRE(fb.ok());
        REQUIRE(fs.ok());
        INFO("offset " << offset << " plane " << p.normal.transpose());
        CHECK(rel(fs->calibration.b, fb->calibration.b) < 1e-12);
        CHECK(rel(fs->calibration.G, fb->calibration.G) < 1e-12);
      }
    }
  }
}

TEST_CASE("nT and uT and gauss and raw counts give the same calibration to 1e-9",
          "[robustness][units]") {
  const auto c = full_case(0.005, 1500, 32, 48.0);  // microtesla
  const std::pair<const char*, double> units[] = {{"nT", 1e3}, {"gauss", 1e-2}, {"counts", 1 / 0.15}};
  const auto gs = magcal_test::small_ga(5, 40, 25);
  const auto pa = magcal::fit_plane<double>(c.X, kPlanes[1]);
  const auto ga = magcal::fit_ga<double>(c.X, gs);
  const auto sa = magcal::fit_ga_scale_free<double>(c.X, gs);
  REQUIRE(pa.ok());
  REQUIRE(ga.ok());
  REQUIRE(sa.ok());
  for (const auto& [name, k] : units) {
    INFO(name);
    const Eigen::MatrixXd Y = c.X * k;
    const auto pb = magcal::fit_plane<double>(Y, kPlanes[1]);
    const auto gb = magcal::fit_ga<double>(Y, gs);
    const auto sb = magcal::fit_ga_scale_free<double>(Y, gs);
    REQUIRE(pb.ok());
    REQUIRE(gb.ok());
    REQUIRE(sb.ok());
    CHECK(rel(pb->calibration.b, Eigen::Vector3d(k * pa->calibration.b)) < 1e-9);
    CHECK(rel(pb->calibration.G, Eigen::Matrix3d(pa->calibration.G / k)) < 1e-9);
    CHECK(rel(gb->calibration.b, Eigen::Vector3d(k * ga->calibration.b)) < 1e-9);
    CHECK(rel(gb->calibration.G, Eigen::Matrix3d(ga->calibration.G / k)) < 1e-9);
    CHECK(std::abs(gb->norm.spread() - ga->norm.spread()) < 1e-9);
    // The scale-free GA's plane is polished to the optimum (polish_plane).
    CHECK(rel(sb->calibration.b, Eigen::Vector3d(k * sa->calibration.b)) < 1e-9);
    CHECK(rel(sb->calibration.G, Eigen::Matrix3d(sa->calibration.G / k)) < 1e-9);
  }
}

TEST_CASE("the polished scale-free plane does not depend on the GA path", "[robustness][ga]") {
  const auto c = full_case(0.005, 1500, 36, 48.0);
  const auto cs = magcal::condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const auto solver = magcal::PlaneSolver<double>::create(cs.value());
  REQUIRE(solver.ok());
  const magcal::ScaleFreeFitness<double> fitness(solver.value());
  Eigen::Matrix3d first_G = Eigen::Matrix3d::Zero();
  for (const std::uint64_t seed : {1, 2, 3}) {
    INFO("seed " << seed);
    // Other seeds and sizes end on other planes of the flat optimum.
    const auto ga = magcal::run_ga(fitness, magcal_test::small_ga(seed, 30 + 10 * int(seed), 25));
    REQUIRE(ga.ok());
    const auto p = magcal::polish_plane(solver.value(), ga->genes);
    // No worse than the GA's plane (up to the rounding of the quality).
    CHECK(p.quality <= (1 + 1e-9) / ga->fitness);
    const auto f = magcal::fit_plane(cs.value(), Plane<double>(p.genes));
    REQUIRE(f.ok());
    if (seed == 1) first_G = f->calibration.G;
    CHECK(rel(f->calibration.G, first_G) < 1e-9);
  }
}

TEST_CASE("huge offsets and tiny and huge units are fitted exactly", "[robustness][units]") {
  SECTION("hard iron 1000 radii away (double)") {
    const auto c = full_case(0.0, 800, 33, 1.0, Eigen::Vector3d(600, -700, 400));
    for (const Plane<double>& p : kPlanes) {
      const auto f = magcal::fit_plane<double>(c.X, p);
      REQUIRE(f.ok());
      CHECK((f->calibration.b - c.b).norm() < 1e-8);
      CHECK(rel(f->calibration.H(), c.H()) < 1e-8);
    }
    const auto g = magcal::fit_ga<double>(c.X, magcal_test::small_ga());
    REQUIRE(g.ok());
    CHECK(g->norm.spread() < 1e-8);
  }
  SECTION("units of 1e-9 and 1e9, double and float") {
    const auto c = full_case(0.005, 1200, 34);
    const auto fd = magcal::fit_plane<double>(c.X, kPlanes[2]);
    const auto ff = magcal::fit_plane<float>(c.X, Plane<float>(kPlanes[2].normal.cast<float>()));
    REQUIRE(fd.ok());
    REQUIRE(ff.ok());
    for (const double k : {1e-9, 1e9}) {
      INFO("unit " << k);
      const Eigen::MatrixXd Y = c.X * k;
      const auto d = magcal::fit_plane<double>(Y, kPlanes[2]);
      const auto f = magcal::fit_plane<float>(Y, Plane<float>(kPlanes[2].normal.cast<float>()));
      REQUIRE(d.ok());
      REQUIRE(f.ok());
      CHECK(rel(d->calibration.b, Eigen::Vector3d(k * fd->calibration.b)) < 1e-9);
      CHECK(rel(d->calibration.G, Eigen::Matrix3d(fd->calibration.G / k)) < 1e-9);
      // float: the same as float at unit scale, to float rounding.
      CHECK(rel(Eigen::Vector3d(f->calibration.b.cast<double>() / k),
                Eigen::Vector3d(ff->calibration.b.cast<double>())) < 1e-5);
      CHECK(rel(Eigen::Matrix3d(f->calibration.G.cast<double>() * k),
                Eigen::Matrix3d(ff->calibration.G.cast<double>())) < 1e-4);
      const auto g = magcal::fit_ga<float>(Y, magcal_test::small_ga());
      REQUIRE(g.ok());
      CHECK(g->norm.spread() < 0.02);
    }
  }
}

TEST_CASE("float refuses samples it cannot resolve and double fits them", "[robustness][float]") {
  const auto base = full_case(0.0, 1000, 35);
  // Offsets in radii: float (24 bits) resolves 1e3 and 1e4; at 1e6 the
  // samples are rounded to about a tenth of the radius.
  for (const double ratio : {1e3, 1e4}) {
    const Eigen::MatrixXd X = base.X.rowwise() + Eigen::RowVector3d(0.6, -0.7, 0.4) * ratio;
    const auto d = magcal::fit_plane<double>(X, kPlanes[0]);
    const auto f = magcal::fit_plane<float>(X, Plane<float>(0, 0, 1));
    INFO("ratio " << ratio);
    REQUIRE(d.ok());
    REQUIRE(f.ok());
    CHECK((f->calibration.b.cast<double>() - d->calibration.b).norm() < 2e-7 * ratio);
    CHECK(rel(Eigen::Matrix3d(f->calibration.H().cast<double>()), d->calibration.H()) < 5e-7 * ratio);
  }
  const Eigen::MatrixXd X = base.X.rowwise() + Eigen::RowVector3d(0.6, -0.7, 0.4) * 1e6;
  const auto d = magcal::fit_plane<double>(X, kPlanes[0]);
  REQUIRE(d.ok());
  CHECK((d->calibration.b - (base.b + Eigen::Vector3d(0.6, -0.7, 0.4) * 1e6)).norm() < 1e-5);
  const auto f = magcal::fit_plane<float>(X, Plane<float>(0, 0, 1));
  const auto g = magcal::fit_ga<float>(X, magcal_test::small_ga());
  ScatterAccumulator<float> acc;
  acc.add_rows(X);
  const auto a = acc.conditioned();
  for (const magcal::Error& e : {f.error(), g.error(), a.error()}) {
    CHECK(e.code == ErrorCode::numerical_range);
    char buf[320];
    magcal::format_error(e, buf, sizeof buf);
    CHECK(contains(buf, "offset is too large for their spread"));
    CHECK(contains(buf, "use double, or subtract an approximate offset"));
  }
  // Subtracting an approximate offset, as the message says, makes float work.
  const Eigen::RowVector3d mean = X.colwise().mean();
  const Eigen::MatrixXd Xc = X.rowwise() - mean;
  const auto fc = magcal::fit_plane<float>(Xc, Plane<float>(0, 0, 1));
  REQUIRE(fc.ok());
  CHECK((fc->calibration.b.cast<double>() + mean.transpose() - d->calibration.b).norm() < 1e-4);
}

TEST_CASE("duplicated samples are no error and only reweight", "[robustness]") {
  const auto c = full_case(0.01, 600, 36);
  Eigen::MatrixXd X2(2 * c.X.rows(), 3);
  X2 << c.X, c.X;
  for (const Plane<double>& p : kPlanes) {
    const auto a = magcal::fit_plane<double>(c.X, p);
    const auto b = magcal::fit_plane<double>(X2, p);
    REQUIRE(a.ok());
    REQUIRE(b.ok());
    CHECK(rel(b->calibration.b, a->calibration.b) < 1e-12);
    CHECK(rel(b->calibration.G, a->calibration.G) < 1e-12);
  }
  // Ten copies of one sample beside a few real ones are not "identical samples".
  Eigen::MatrixXd Y(40, 3);
  Y.topRows(30) = c.X.topRows(30);
  Y.bottomRows(10).rowwise() = c.X.row(0);
  CHECK(magcal::fit_plane<double>(Y, kPlanes[0]).ok());
}
