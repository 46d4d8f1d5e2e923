// Fitting entry points (fit.hpp): errors as values, diagnostics, float.
#include "catch.hpp"
#include "test_util.hpp"

using magcal::ErrorCode;
using magcal::FitSettings;
using magcal::GaSettings;
using magcal::Plane;
using magcal_test::rel;

namespace {

bool contains(const char* text, const char* what) { return std::string(text).find(what) != std::string::npos; }

magcal_test::Case tumble(double noise = 0.01, int n = 1000, std::uint64_t seed = 2) {
  magcal_test::Spec s;
  s.noise = noise;
  s.n = n;
  s.seed = seed;
  return magcal_test::make_case(s);
}

/// Runs all four sample/scatter entry points and checks the error of each.
template <class Check>
void for_each_entry_point(const Eigen::MatrixXd& X, const FitSettings& opt, const GaSettings& set,
                          Check&& check) {
  check("fit_plane(X)", magcal::fit_plane<double>(X, Plane<double>(0.1, 0.2, 1.0), opt));
  check("fit_ga(X)", magcal::fit_ga<double>(X, set, opt));
  const auto cs = magcal::condition_samples<double>(X);
  if (cs.ok()) {
    check("fit_plane(cs)", magcal::fit_plane(cs.value(), Plane<double>(0.1, 0.2, 1.0), opt));
    check("fit_ga(cs)", magcal::fit_ga(cs.value(), set, opt));
  }
}

}  // namespace

TEST_CASE("fit entry points: too few samples", "[fit][errors]") {
  const auto c = tumble();
  const Eigen::MatrixXd X = c.X.topRows(5);
  int n = 0;
  for_each_entry_point(X, FitSettings(), magcal_test::small_ga(), [&](const char* what, const auto& r) {
    INFO(what);
    ++n;
    REQUIRE_FALSE(r.ok());
    CHECK(r.code() == ErrorCode::too_few_samples);
    CHECK(r.error().count == 5);
    CHECK(contains(r.message().c_str(), "too few samples: got 5, need at least 10"));
  });
  CHECK(n == 2);
}

TEST_CASE("fit entry points: non-finite samples", "[fit][errors]") {
  const auto c = tumble();
  Eigen::MatrixXd X = c.X;
  X(3, 0) = std::numeric_limits<double>::quiet_NaN();
  X(9, 2) = std::numeric_limits<double>::infinity();
  for_each_entry_point(X, FitSettings(), magcal_test::small_ga(), [&](const char* what, const auto& r) {
    INFO(what);
    REQUIRE_FALSE(r.ok());
    CHECK(r.code() == ErrorCode::non_finite);
    CHECK(r.error().count == 2);
    CHECK(r.error().index == 3);
    CHECK(contains(r.message().c_str(), "2 non-finite value(s)"));
    CHECK(contains(r.message().c_str(), "row 3"));
  });
  // float: a value that overflows float is non-finite there too.
  Eigen::MatrixXd Y = c.X;
  Y(4, 1) = 1e300;
  const auto rf = magcal::fit_plane<float>(Y, Plane<float>(0, 0, 1));
  CHECK(rf.code() == ErrorCode::non_finite);
  CHECK(rf.error().index == 4);
}

TEST_CASE("fit entry points: degenerate (planar) data", "[fit][errors]") {
  magcal_test::Spec s;
  s.coverage = magcal_test::Coverage::plane;
  s.n = 500;
  s.noise = 0.0;  // exactly planar (see the report: a noisy turntable is not refused)
  const auto c = magcal_test::make_case(s);
  int n = 0;
  for_each_entry_point(c.X, FitSettings(), magcal_test::small_ga(), [&](const char* what, const auto& r) {
    INFO(what);
    ++n;
    REQUIRE_FALSE(r.ok());
    CHECK(r.code() == ErrorCode::degenerate);
    CHECK(contains(r.message().c_str(), "plane"));
  });
  CHECK(n >= 2);
}

TEST_CASE("fit entry points: invalid field, plane and GA options", "[fit][errors]") {
  const auto c = tumble();
  for (const double field : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(),
                             std::numeric_limits<double>::infinity()}) {
    FitSettings opt;
    opt.field = field;
    for_each_entry_point(c.X, opt, magcal_test::small_ga(), [&](const char* what, const auto& r) {
      INFO(what << " field " << field);
      REQUIRE_FALSE(r.ok());
      CHECK(r.code() == ErrorCode::invalid_argument);
      CHECK(contains(r.message().c_str(), "field must be positive"));
    });
  }
  // An invalid plane normal.
  for (const Plane<double>& p : {Plane<double>(0, 0, 0), Plane<double>(std::numeric_limits<double>::quiet_NaN(), 0, 1)}) {
    FitSettings ref;
    ref.path = magcal::PlanePath::reference;
    for (const FitSettings& o : {FitSettings(), ref}) {
      const auto r = magcal::fit_plane<double>(c.X, p, o);
      REQUIRE_FALSE(r.ok());
      CHECK(r.code() == ErrorCode::invalid_argument);
      CHECK(contains(r.message().c_str(), "plane normal"));
    }
  }
  // Bad GA options.
  struct Bad {
    GaSettings s;
    const char* word;
  };
  std::vector<Bad> bad;
  GaSettings s = magcal_test::small_ga();
  s.population = 1;
  bad.push_back({s, "population"});
  s = magcal_test::small_ga();
  s.generations = 0;
  bad.push_back({s, "generations"});
  s = magcal_test::small_ga();
  s.crossover = 2;
  bad.push_back({s, "crossover"});
  s = magcal_test::small_ga();
  s.mutation = -0.5;
  bad.push_back({s, "mutation"});
  for (const Bad& b : bad) {
    for_each_entry_point(c.X, FitSettings(), b.s, [&](const char* what, const auto& r) {
      if (std::string(what).find("fit_ga") == std::string::npos) return;  // fit_plane ignores GA options
      INFO(what << " " << b.word);
      REQUIRE_FALSE(r.ok());
      CHECK(r.code() == ErrorCode::invalid_argument);
      CHECK(contains(r.message().c_str(), "invalid argument"));
      CHECK(contains(r.message().c_str(), b.word));
    });
  }
}

TEST_CASE("a quadric that is no ellipsoid: not_ellipsoid, or a visibly bad fit", "[fit][errors]") {
  // Samples on a hyperboloid of one sheet (noise 1e-3). On the plane z = 0
  // the section is a circle, so the constrained solution is the hyperboloid
  // itself: fit_plane must refuse it.
  const Eigen::MatrixXd X = magcal_test::hyperboloid_samples();
  for (const magcal::PlanePath path : {magcal::PlanePath::fast, magcal::PlanePath::reference}) {
    FitSettings opt;
    opt.path = path;
    const auto f = magcal::fit_plane<double>(X, Plane<double>(0, 0, 1), opt);
    REQUIRE_FALSE(f.ok());
    CHECK(f.code() == ErrorCode::not_ellipsoid);
    CHECK(contains(f.message().c_str(), "not an ellipsoid"));
  }
  // The GA penalises such planes (Eq. 23) and settles on a plane whose
  // constrained solution is an ellipsoid, if one exists: then the report
  // must show that it does not fit (spread of the norm >> the noise).
  const auto g = magcal::fit_ga<double>(X, magcal_test::small_ga());
  if (g.ok()) {
    CHECK(g->norm.spread() > 30 * 1e-3);
  } else {
    CHECK(g.code() == ErrorCode::not_ellipsoid);
  }
}

TEST_CASE("FitReport: field, k, lambda and norm statistics", "[fit]") {
  const auto c = tumble(0.01, 2000, 5);
  FitSettings opt;
  opt.field = 48.5;
  const auto f = magcal::fit_plane<double>(c.X, Plane<double>(0.3, 0.1, 1.0), opt);
  REQUIRE(f.ok());
  CHECK(f->n_samples == 2000);
  CHECK(f->norm_exact);
  CHECK(f->calibration.field == 48.5);
  // Calibrated samples have norm ~ 48.5; NormStats are relative to the field.
  Eigen::MatrixXd Y(c.X.rows(), 3);
  f->calibration.apply(c.X, Y);
  CHECK(std::abs(Y.rowwise().norm().mean() / 48.5 - f->norm.mean) < 1e-12);
  CHECK(std::abs(f->norm.mean - 1) < 1e-3);
  // k is in input units with k^T M k = 1, and lambda = sum (k . m(x))^2.
  const auto M = magcal::constraint_matrix(f->plane);
  CHECK(std::abs(f->k.dot(M * f->k) - 1) < 1e-9);
  CHECK(rel(static_cast<double>(magcal_test::lambda_direct(f->k, c.X)), f->lambda) < 1e-8);
  // k describes the calibration's ellipsoid (up to scale).
  const auto back = magcal::ellipsoid_to_calibration<double>(f->k, 48.5);
  REQUIRE(back.ok());
  CHECK(rel(back->b, f->calibration.b) < 1e-9);
  CHECK(rel(back->G, f->calibration.G) < 1e-9);
  // The scatter-only (first-order) norm statistics are close to the exact ones.
  const auto cs = magcal::condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const auto fs = magcal::fit_plane(cs.value(), Plane<double>(0.3, 0.1, 1.0), opt);
  REQUIRE(fs.ok());
  CHECK_FALSE(fs->norm_exact);
  CHECK(std::abs(fs->norm.mean - f->norm.mean) < 1e-4);
  CHECK(rel(fs->norm.std, f->norm.std) < 0.02);
  const auto exact = magcal::norm_stats(f->calibration, c.X);
  CHECK(exact.mean == f->norm.mean);
  CHECK(exact.std == f->norm.std);
}

TEST_CASE("float fits agree with double within float tolerances", "[fit][float]") {
  const auto c = tumble(0.01, 2000, 6);
  const Plane<double> pd(0.2, -0.3, 1.0);
  const Plane<float> pf(0.2f, -0.3f, 1.0f);
  const auto fd = magcal::fit_plane<double>(c.X, pd);
  const auto ff = magcal::fit_plane<float>(c.X, pf);
  REQUIRE(fd.ok());
  REQUIRE(ff.ok());
  CHECK(rel(Eigen::Vector3d(ff->calibration.b.cast<double>()), fd->calibration.b) < 1e-4);
  CHECK(rel(Eigen::Matrix3d(ff->calibration.H().cast<double>()), fd->calibration.H()) < 1e-3);
  CHECK(std::abs(static_cast<double>(ff->norm.spread()) - fd->norm.spread()) < 1e-4);

  const GaSettings s = magcal_test::small_ga(3);
  const auto gd = magcal::fit_ga<double>(c.X, s);
  const auto gf = magcal::fit_ga<float>(c.X, s);
  REQUIRE(gd.ok());
  REQUIRE(gf.ok());
  CHECK(rel(Eigen::Vector3d(gf->calibration.b.cast<double>()), gd->calibration.b) < 1e-4);
  CHECK(rel(Eigen::Matrix3d(gf->calibration.H().cast<double>()), gd->calibration.H()) < 1e-3);
  // Both are close to the truth, too.
  CHECK((gf->calibration.b.cast<double>() - c.b).norm() < 12 * 0.01 / std::sqrt(2000.0));

  // float with a large offset (e.g. raw counts near 1e4): conditioning keeps it usable.
  const Eigen::MatrixXd Xo = (c.X * 1000.0).rowwise() + Eigen::RowVector3d(8000, -5000, 3000);
  const auto od = magcal::fit_plane<double>(Xo, pd);
  const auto of = magcal::fit_plane<float>(Xo, pf);
  REQUIRE(od.ok());
  REQUIRE(of.ok());
  CHECK(rel(Eigen::Vector3d(of->calibration.b.cast<double>()), od->calibration.b) < 1e-4);
  CHECK(rel(Eigen::Matrix3d(of->calibration.H().cast<double>()), od->calibration.H()) < 1e-2);
}
