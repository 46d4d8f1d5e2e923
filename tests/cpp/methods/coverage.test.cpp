// Diagnostics and verdicts, the reduced 2-D model, the single-plane refusal,
// the scale-free GA fitness, and the name-based entry point.
//
// g++ 12 -O3 reports a false -Wmaybe-uninitialized inside Eigen's
// tridiagonalization (SelfAdjointEigenSolver<10x10> of the paper's reference
// path, instantiated here through fit_ga).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include <magcal/methods/registry.hpp>

#include "catch.hpp"
#include "test_util.hpp"
#include "methods_util.hpp"
#include "synthetic.hpp"

using namespace magcal;
using methods_test::bias_error;
using methods_test::Coverage;
using methods_test::make;

namespace {

/// auto's last stage: the verdict of its refinement (AutoSettings::diagnose).
Diagnostics<double> auto_verdict(const Eigen::MatrixXd& X) {
  const auto a = run_auto<double>(X);
  REQUIRE(a.ok());
  REQUIRE(a->diagnostics.has_value());
  return *a->diagnostics;
}

}  // namespace

TEST_CASE("diagnose: verdicts on full, cap and single-plane data", "[methods]") {
  {
    const auto c = make(Coverage::full, 1000, 0.01, 1);
    const auto a = run_auto<double>(c.X);
    REQUIRE(a.ok());
    REQUIRE(a->diagnostics);
    const auto& d = *a->diagnostics;
    INFO(d.message());
    CHECK(d.verdict == Verdict::good);
    CHECK_FALSE(d.warns());
    CHECK(d.cells_hit == 26);
    CHECK(d.flatness > 0.6);
    CHECK(d.noise_sigma == Approx(0.01).epsilon(0.1));
    CHECK(d.heading_rms_deg < 0.2);
    CHECK(bias_error(a->report.calibration, c) < 2e-3);
    // The reason does not repeat the verdict.
    CHECK(std::string(d.message()).rfind("good", 0) == std::string::npos);
  }
  {
    const auto c = make(Coverage::cap, 1000, 0.01, 1, 70);
    const auto d = auto_verdict(c.X);
    INFO(d.message());
    CHECK(d.verdict == Verdict::poor_coverage);
    CHECK(d.warns());  // every verdict but good warns
    CHECK(d.cells_hit < 20);
    // The cap is around the sensor's +z axis: the advice names z.
    CHECK(std::abs(d.thin_axis[2]) > 0.9);
    CHECK(std::string(d.message()).find("z axis") != std::string::npos);
  }
  {
    const auto c = make(Coverage::plane, 1000, 0.01, 1);
    const auto d = auto_verdict(c.X);
    INFO(d.message());
    CHECK(d.verdict == Verdict::degenerate);
    CHECK(d.warns());
    CHECK(std::string(d.message()).find("only a plane") != std::string::npos);
    CHECK(std::string(d.message()).find("fit_reduced_2d") != std::string::npos);
  }
  {
    // Exactly planar samples fail already in conditioning: no fit, but a
    // calibration of them still gets a verdict.
    auto c = make(Coverage::plane, 200, 0.0, 1);
    CHECK(run_auto<double>(c.X).code() == ErrorCode::degenerate);
    const auto d = diagnose<double>(c.X, methods_test::truth(c));
    CHECK(d.verdict == Verdict::degenerate);
    CHECK(d.warns());
    CHECK(std::string(d.message()).find("plane") != std::string::npos);
  }
  {
    // A changing field (two recordings at different strengths) is a poor fit.
    auto a = make(Coverage::full, 500, 0.005, 2);
    auto b = make(Coverage::full, 500, 0.005, 3);
    Eigen::MatrixXd X(1000, 3);
    X << a.X, (b.X.rowwise() - b.b.transpose()) * 1.2 + Eigen::MatrixXd::Ones(500, 1) * b.b.transpose();
    const auto d = auto_verdict(X);
    INFO(d.message());
    CHECK(d.verdict == Verdict::poor_fit);
    CHECK(d.warns());
  }
}

TEST_CASE("single-plane data never yields a 3-D calibration when refused", "[methods]") {
  const auto c = make(Coverage::plane, 1000, 0.01, 5);
  AutoSettings refuse;
  refuse.refuse_planar = true;
  CHECK(run_auto<double>(c.X, refuse).code() == ErrorCode::degenerate);
  for (const char* m :
       {"li-griffiths", "als", "sphere", "minmax", "ga", "ga-scale-free", "plane", "auto"}) {
    MethodSettings opt;
    opt.ga = GaSettings::fast();
    opt.refuse_planar = true;
    const auto r = fit_method<double>(c.X, m, opt);
    INFO(m);
    CHECK(r.code() == ErrorCode::degenerate);
    CHECK(std::string(r.message().c_str()).find("only a plane") != std::string::npos);
  }
  // Tilting only +-20 deg is thin but determined: not refused.
  const auto v = make(Coverage::vehicle, 1000, 0.01, 5, 0, 20);
  CHECK(run_auto<double>(v.X, refuse).ok());
}

TEST_CASE("reduced 2-D model on single-plane data", "[methods]") {
  const auto c = make(Coverage::plane, 1000, 0.005, 8);
  const auto r = fit_reduced_2d<double>(c.X);
  REQUIRE(r.ok());
  CHECK(r->axis == 2);
  // The ellipse centre: hard iron plus the (unobservable) vertical field part.
  const Eigen::Vector3d centre = c.K.col(2) * std::sin(60 * M_PI / 180) + c.b;
  CHECK((r->hard_iron() - centre).norm() < 2e-3);
  CHECK(r->thickness == Approx(0.005).epsilon(0.25));
  // Headings of the noise-free samples, up to the constant offset.
  double s = 0, co = 0;
  std::vector<double> e;
  for (int i = 0; i < c.X.rows(); ++i) {
    const Eigen::Vector3d x0 = c.K * c.truth.row(i).transpose() + c.b;
    const double yaw = std::atan2(c.attitude[i](1, 0), c.attitude[i](0, 0)) * 180 / M_PI;
    double d = r->heading(x0) - yaw;
    d = std::remainder(d, 360.0);
    e.push_back(d);
    s += std::sin(d * M_PI / 180);
    co += std::cos(d * M_PI / 180);
  }
  const double offset = std::atan2(s, co) * 180 / M_PI;
  double ss = 0;
  for (double d : e) ss += std::pow(std::remainder(d - offset, 360.0), 2);
  CHECK(std::sqrt(ss / static_cast<double>(e.size())) < 0.1);
  CHECK(std::abs(r->apply(c.X.row(0).transpose()).norm() - 1) < 0.05);
  // Float, and a line is refused.
  CHECK(fit_reduced_2d<float>(c.X).ok());
  Eigen::MatrixXd line(50, 3);
  for (int i = 0; i < 50; ++i) line.row(i) = Eigen::RowVector3d(i, 2 * i, 1);
  CHECK(fit_reduced_2d<double>(line).code() == ErrorCode::degenerate);
}

TEST_CASE("scale-free GA fitness beats the paper's on partial coverage", "[methods]") {
  GaSettings ga = GaSettings::fast();
  ga.threads = 1;
  for (const Coverage cov : {Coverage::cap, Coverage::vehicle}) {
    double paper = 0, scale_free = 0;
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      const auto c = make(cov, 1000, 0.01, seed, 70, 20);
      const auto cs = condition_samples<double>(c.X);
      REQUIRE(cs.ok());
      const auto p = fit_ga(cs.value(), ga);
      const auto s = fit_ga_scale_free(cs.value(), ga);
      REQUIRE(p.ok());
      REQUIRE(s.ok());
      paper += heading_rms_error(p->calibration, methods_test::truth(c));
      scale_free += heading_rms_error(s->calibration, methods_test::truth(c));
    }
    INFO("coverage " << static_cast<int>(cov) << ": paper " << paper / 3 << " deg, scale-free "
                     << scale_free / 3 << " deg");
    CHECK(scale_free < 0.5 * paper);
  }
  // The functor works with run_ga directly; the spread measure too.
  const auto c = make(Coverage::full, 500, 0.01, 2);
  const auto cs = condition_samples<double>(c.X);
  const auto solver = PlaneSolver<double>::create(cs.value());
  REQUIRE(solver.ok());
  const auto res = run_ga(ScaleFreeFitness<double>(solver.value(), PlaneQuality::norm_spread), ga);
  REQUIRE(res.ok());
  CHECK(res->fitness > 0);
  // plane_quality does not depend on the normalisation of k.
  const auto sol = solver->solve(Plane<double>(0.1, 0.2, 1));
  REQUIRE(sol.ok());
  for (const PlaneQuality q : {PlaneQuality::sampson, PlaneQuality::norm_spread})
    CHECK(plane_quality(cs->S, cs->n, Vector10<double>(-3.0 * sol->k), q) ==
          Approx(plane_quality(cs->S, cs->n, sol->k, q)).epsilon(1e-10));
}

TEST_CASE("plane_quality is the samples' Sampson quality also for near-flat fits", "[methods]") {
  // Sample by sample, in the monomial form u = k_u . m(x) (stable however
  // large the ellipsoid), against the moments of plane_quality.
  auto direct = [](const Eigen::MatrixXd& X, const ConditionedScatter<double>& cs,
                   Vector10<double> k) {
    if (k[0] + k[1] + k[2] < 0) k = -k;
    const Eigen::Matrix3d H = quadric_H<double>(k);
    const Eigen::Vector3d g = k.segment<3>(6);
    double u2 = 0, g2 = 0;
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      const Eigen::Vector3d x = (X.row(i).transpose() - cs.center) * cs.scale;
      const double u = x.dot(H * x) + g.dot(x) + k[9];
      u2 += u * u;
      g2 += (2 * H * x + g).squaredNorm();
    }
    return u2 / g2;  // the scale of k cancels
  };
  // A vehicle tilting +-5 deg, N = 200: the scale-free GA's best plane
  // often gives a near-flat fit (centre 1e6 - 1e12 away, the Sampson
  // optimum there); the quality must be the samples' there too, and at a
  // few fixed planes.
  GaSettings ga = GaSettings::fast();
  ga.threads = 1;
  int far = 0, checked = 0;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    const auto c = make(Coverage::vehicle, 200, 0.01, seed, 90, 5);
    const auto cs = condition_samples<double>(c.X);
    REQUIRE(cs.ok());
    const auto solver = PlaneSolver<double>::create(cs.value());
    REQUIRE(solver.ok());
    const auto best = run_ga(ScaleFreeFitness<double>(solver.value()), ga);
    REQUIRE(best.ok());
    for (const Eigen::Vector3d& nrm : {Eigen::Vector3d(best->genes), Eigen::Vector3d(0, 0, 1),
                                       Eigen::Vector3d(0.3, -0.2, 1), Eigen::Vector3d(1, 1, 1)}) {
      const auto sol = solver->solve(Plane<double>(nrm));
      if (!sol || !is_real_ellipsoid<double>(sol->k)) continue;
      const double q = plane_quality(cs->S, cs->n, sol->k);
      if (!std::isfinite(q)) continue;
      const auto e = ellipsoid_to_calibration<double>(sol->k);
      if (e && e->b.norm() > 1e4) ++far;
      ++checked;
      CHECK(q == Approx(direct(c.X, cs.value(), sol->k)).epsilon(1e-6));
    }
  }
  INFO("checked " << checked << ", far " << far);
  CHECK(checked >= 24);
  CHECK(far >= 1);  // the GA reached near-flat fits
}

TEST_CASE("a near-flat fit is refused and not returned", "[methods]") {
  // solution_to_calibration: an ellipsoid (here a sphere) through the
  // samples' region with its centre 1000 spreads away is not a calibration.
  const auto c = make(Coverage::full, 300, 0.01, 2);
  const auto cs = condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const Eigen::Vector3d far(0, 0, 1000);
  const Vector10<double> k = quadric_coefficients<double>(
      Eigen::Matrix3d::Identity(), Eigen::Vector3d(-2 * far), far.squaredNorm() - 999.0 * 999.0);
  const auto r = solution_to_calibration<double>(cs.value(), k);
  REQUIRE_FALSE(r.ok());
  CHECK(r.code() == ErrorCode::not_ellipsoid);
  CHECK(std::string(r.message().c_str()).find("nearly flat") != std::string::npos);
  CHECK(std::string(r.message().c_str()).find("more orientations") != std::string::npos);  // not cut off
  // The same sphere 50 spreads away is accepted.
  const Eigen::Vector3d near(0, 0, 50);
  CHECK(solution_to_calibration<double>(
            cs.value(), quadric_coefficients<double>(Eigen::Matrix3d::Identity(),
                                                     Eigen::Vector3d(-2 * near),
                                                     near.squaredNorm() - 49.0 * 49.0))
            .ok());
}

TEST_CASE("the scale-free GA where the samples do not locate the centre", "[methods]") {
  // A vehicle tilting +-5 deg at N = 200: the quality is flat along ever
  // larger ellipsoids, and its optimum alone is often a near-flat fit. The
  // second stage (the most isotropic fit within the noise of the best) must
  // give bounded calibrations that beat the paper's GA on heading.
  GaSettings ga = GaSettings::fast();
  ga.threads = 1;
  HeadingTestSettings hts;  // the recorded tilt range
  hts.max_tilt_deg = 5;
  hts.tilt_steps = 5;
  double sf = 0, paper = 0;
  int both = 0;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    const auto c = make(Coverage::vehicle, 200, 0.01, seed, 90, 5);
    const auto r = fit_ga_scale_free<double>(c.X, ga);
    const auto p = fit_ga<double>(c.X, ga);
    REQUIRE(p.ok());
    if (!r) {
      CHECK(r.code() == ErrorCode::not_ellipsoid);
      continue;
    }
    CHECK(bias_error(r->calibration, c) < 1.0);
    const double hs = heading_rms_error(r->calibration, methods_test::truth(c), hts);
    const double hp = heading_rms_error(p->calibration, methods_test::truth(c), hts);
    sf += hs * hs;
    paper += hp * hp;
    ++both;
  }
  INFO("calibrated " << both << " of 12; heading RMS scale-free " << std::sqrt(sf / both)
                     << " deg, paper " << std::sqrt(paper / both) << " deg");
  CHECK(both >= 10);
  CHECK(sf < paper);
}

TEST_CASE("fit_method: names, options, auto", "[methods]") {
  for (int i = 0; i < kMethodCount; ++i) {
    Method m = Method::minmax;
    REQUIRE(parse_method(method_name(static_cast<Method>(i)), m));
    CHECK(static_cast<int>(m) == i);
  }
  Method m = Method::minmax;
  CHECK_FALSE(parse_method("lsq", m));
  CHECK(kMethodCount == 9);
  const auto c = make(Coverage::full, 600, 0.01, 3);
  MethodSettings opt;
  opt.ga = GaSettings::fast();
  opt.ga.threads = 1;
  opt.fit.field = 48.5;
  for (int i = 0; i < kMethodCount; ++i) {
    const auto r = fit_method<double>(c.X, static_cast<Method>(i), opt);
    INFO(method_name(static_cast<Method>(i)));
    REQUIRE(r.ok());
    CHECK(r->calibration.field == 48.5);
    CHECK(r->norm_exact);
    CHECK(r->n_samples == 600);
    CHECK(r->method == static_cast<Method>(i));
    REQUIRE(r->diagnostics);
    // minmax, sphere and diagonal leave (cross-axis) soft iron out: their
    // residual is several times the noise, poor fit.
    const Method mi = static_cast<Method>(i);
    const bool simple = mi == Method::minmax || mi == Method::sphere || mi == Method::diagonal;
    CHECK(r->diagnostics->warns() == simple);
    CHECK(r->automatic.has_value() == (static_cast<Method>(i) == Method::automatic));
  }
  CHECK(fit_method<double>(c.X, "nope").code() == ErrorCode::invalid_argument);
  // refine = true turns any method into its refined version.
  opt.refine = true;
  const auto mm = fit_method<double>(c.X, "minmax", opt);
  const auto au = fit_method<double>(c.X, "auto", opt);
  REQUIRE(mm.ok());
  REQUIRE(au.ok());
  CHECK((mm->calibration.b - au->calibration.b).norm() < 1e-6 * 48.5);
  // auto, diagnose and the dispatch in float.
  const auto auf = run_auto<float>(c.X);
  REQUIRE(auf.ok());
  REQUIRE(auf->diagnostics);
  CHECK(auf->diagnostics->verdict == Verdict::good);
  CHECK(fit_method<float>(c.X, "li-griffiths").ok());
  const auto af = fit_auto<float>(c.X);
  REQUIRE(af.ok());
  CHECK(bias_error(af->calibration, c) < 2e-3);
  const auto run = run_auto<double>(c.X);
  REQUIRE(run.ok());
  CHECK(run->refined.has_value());
  CHECK(run->als.has_value());
  CHECK(run->li_griffiths.has_value());
  CHECK(run->start_refined);
  CHECK(run->start != AutoStart::none);
}

TEST_CASE("auto keeps the most isotropic of equivalent refinements on thin data", "[methods]") {
  // A vehicle tilting +-5 deg: the cost is flat along the undetermined
  // directions; the smallest-cost refinement is often far off, the most
  // isotropic one within the noise of it is not. Heading scored over the
  // recorded tilt range (+-5 deg), median over seeds.
  HeadingTestSettings hs;
  hs.max_tilt_deg = 5;
  hs.tilt_steps = 5;
  AutoSettings as;
  as.refuse_planar = false;
  AutoSettings smallest = as;
  smallest.equivalent_cost = 0;  // the smallest cost only
  std::vector<double> e_pick, e_min;
  for (std::uint64_t seed = 1; seed <= 7; ++seed) {
    const auto c = make(Coverage::vehicle, 1000, 0.01, seed, 0, 5);
    const auto a = run_auto<double>(c.X, as);
    const auto m = run_auto<double>(c.X, smallest);
    REQUIRE(a.ok());
    REQUIRE(m.ok());
    REQUIRE(a->refined);
    REQUIRE(m->refined);
    CHECK(a->refined->cost <= m->refined->cost + as.equivalent_cost * m->refined->sigma2);
    e_pick.push_back(heading_rms_error(a->report.calibration, methods_test::truth(c), hs));
    e_min.push_back(heading_rms_error(m->report.calibration, methods_test::truth(c), hs));
  }
  std::sort(e_pick.begin(), e_pick.end());
  std::sort(e_min.begin(), e_min.end());
  INFO("median heading error, picked " << e_pick[3] << " deg, smallest cost " << e_min[3] << " deg");
  CHECK(e_pick[3] < 1.5);
  CHECK(e_pick[3] <= e_min[3]);
}

TEST_CASE("auto fits a level turntable as one ellipse and keeps the refinement on tilted data",
          "[methods]") {
  // Level heading, the attitudes a turntable covers.
  HeadingTestSettings level;
  level.max_tilt_deg = 0;
  level.tilt_steps = 1;
  AutoSettings as;
  as.refuse_planar = false;
  MethodSettings mo;
  mo.refuse_planar = false;
  for (const double noise : {0.005, 0.01, 0.02}) {
    for (std::uint64_t seed = 1; seed <= 2; ++seed) {
      const auto c = make(Coverage::plane, 1000, noise, seed);
      const auto a = run_auto<double>(c.X, as);
      REQUIRE(a.ok());
      const double e = heading_rms_error(a->report.calibration, methods_test::truth(c), level);
      REQUIRE(a->refined);
      const double e_ref = heading_rms_error(a->refined->calibration, methods_test::truth(c), level);
      INFO("noise " << noise << " seed " << seed << ": thickness / noise "
                    << a->thickness / a->noise_sigma << ", level heading " << e
                    << " deg (refinement " << e_ref << " deg)");
      CHECK(a->model == AutoModel::single_ellipse);
      CHECK(std::string(auto_model_name(a->model)) == "single_ellipse");
      // Judged as today: the refinement's verdict, degenerate.
      REQUIRE(a->diagnostics);
      CHECK(a->diagnostics->verdict == Verdict::degenerate);
      CHECK(a->thickness < 1.5 * a->noise_sigma);
      CHECK(e < 0.5);
      CHECK(e < e_ref);
      // The report is fit_li_griffiths's, and fit_method("auto") says the same.
      const auto lg = fit_li_griffiths<double>(c.X);
      REQUIRE(lg.ok());
      CHECK(a->report.calibration.G == lg->calibration.G);
      CHECK(a->report.calibration.b == lg->calibration.b);
      const auto fm = fit_method<double>(c.X, "auto", mo);
      REQUIRE(fm.ok());
      CHECK(fm->calibration.b == lg->calibration.b);
    }
  }
  // A vehicle tilting +-5 deg at 1 % noise: thin (about 2.5 x noise, below
  // check_not_planar's 3) but thick enough: the refinement is kept.
  const auto v = make(Coverage::vehicle, 1000, 0.01, 1, 0, 5);
  const auto a = run_auto<double>(v.X, as);
  REQUIRE(a.ok());
  INFO("thickness / noise " << a->thickness / a->noise_sigma);
  CHECK(a->thickness > 1.5 * a->noise_sigma);
  CHECK(a->model == AutoModel::refined);
  REQUIRE(a->refined);
  CHECK(a->report.calibration.G == a->refined->calibration.G);
  // The switch can be turned off.
  AutoSettings off = as;
  off.single_ellipse_thickness = 0;
  const auto c = make(Coverage::plane, 1000, 0.01, 1);
  const auto r = run_auto<double>(c.X, off);
  REQUIRE(r.ok());
  CHECK(r->model == AutoModel::refined);
}

TEST_CASE("fit_method gives each method's own entry point bit for bit", "[methods]") {
  // fit_method conditions once and reuses the planarity check's ALS solve.
  const auto c = make(Coverage::cap, 800, 0.01, 4, 70);
  MethodSettings opt;
  opt.fit.field = 48.5;
  opt.ga = GaSettings::fast();
  opt.ga.threads = 1;
  opt.outliers = OutlierMode::none;  // the entry points have no outlier stage
  auto same = [](const auto& x, const Result<FitReport<double>>& y) {
    REQUIRE(x.ok());
    REQUIRE(y.ok());
    CHECK(x->calibration.G == y->calibration.G);
    CHECK(x->calibration.b == y->calibration.b);
    CHECK(x->norm.std == y->norm.std);
  };
  same(fit_method<double>(c.X, "sphere", opt), fit_sphere<double>(c.X, opt.fit));
  same(fit_method<double>(c.X, "li-griffiths", opt), fit_li_griffiths<double>(c.X, opt.fit));
  same(fit_method<double>(c.X, "als", opt), fit_als<double>(c.X, opt.fit));
  same(fit_method<double>(c.X, "ga-scale-free", opt), fit_ga_scale_free<double>(c.X, opt.ga, opt.fit));
  opt.als.max_evaluations = 60;  // not the check's settings: solved again
  same(fit_method<double>(c.X, "als", opt), fit_als<double>(c.X, opt.fit, opt.als));
  opt.refuse_planar = true;
  same(fit_method<double>(c.X, "als", opt), fit_als<double>(c.X, opt.fit, opt.als));
  opt.refuse_planar = false;
  opt.diagnose = false;  // no ALS solved at all
  same(fit_method<double>(c.X, "als", opt), fit_als<double>(c.X, opt.fit, opt.als));
  opt.als = AlsSettings{};
  same(fit_method<double>(c.X, "als", opt), fit_als<double>(c.X, opt.fit));
  opt.diagnose = true;
  same(fit_method<double>(c.X, "plane", opt), fit_plane<double>(c.X, Plane<double>(0, 0, 1), opt.fit));
  same(fit_method<double>(c.X, "minmax", opt), fit_minmax<double>(c.X, opt.fit));
  same(fit_method<double>(c.X, "ga", opt), fit_ga<double>(c.X, opt.ga, opt.fit));
  for (const bool refuse : {false, true}) {
    opt.refuse_planar = refuse;
    same(fit_method<double>(c.X, "auto", opt), fit_auto<double>(c.X, opt.fit));
  }
}
