// Geometric refinement (Sampson distance, Levenberg-Marquardt) and the
// uncertainty it predicts.
#include <cmath>
#include <random>

#include <magcal/als.hpp>
#include <magcal/li_griffiths.hpp>
#include <magcal/refine.hpp>
#include <magcal/uncertainty.hpp>

#include "catch.hpp"
#include "methods_instances.hpp"
#include "methods_util.hpp"
#include "synthetic.hpp"

using namespace magcal;
using methods_test::bias_error;
using methods_test::Coverage;
using methods_test::make;
using methods_test::shape_error;

namespace {

Calibration<double> upper_truth(const magcal_test::Case& c) {
  return parameters_to_calibration<double>(calibration_parameters(methods_test::truth(c)),
                                           c.field);
}

}  // namespace

TEST_CASE("Sampson residual: analytic Jacobian matches finite differences", "[methods]") {
  std::mt19937_64 rng(21);
  std::normal_distribution<double> nd;
  const auto c = make(Coverage::full, 20, 0.02, 3);
  const Vector9<double> t0 = calibration_parameters(methods_test::truth(c));
  for (int trial = 0; trial < 8; ++trial) {
    Vector9<double> th = t0;
    for (int i = 0; i < 9; ++i) th[i] += 0.05 * nd(rng);
    const Eigen::Vector3d x = c.X.row(trial).transpose();
    const double field = trial % 2 ? 48.5 : 1.0;
    Vector9<double> th_f = th;
    th_f.tail<6>() *= field;
    Vector9<double> J = Vector9<double>::Zero();
    sampson_residual<double>(x, th_f, field, &J);
    for (int i = 0; i < 9; ++i) {
      const double h = 1e-6 * std::max(1.0, std::abs(th_f[i]));
      Vector9<double> p = th_f, m = th_f;
      p[i] += h;
      m[i] -= h;
      const double fd = (sampson_residual<double>(x, p, field) -
                         sampson_residual<double>(x, m, field)) / (2 * h);
      CHECK(J[i] == Approx(fd).epsilon(1e-6).margin(1e-9));
    }
  }
}

TEST_CASE("Sampson residual of a sphere is its first-order distance", "[methods]") {
  const double R = 2.0, d = 0.01;
  Calibration<double> s;
  s.G = Eigen::Matrix3d::Identity() / R;
  s.b = Eigen::Vector3d(1, 2, 3);
  const Vector9<double> th = calibration_parameters(s);
  const Eigen::Vector3d x = s.b + Eigen::Vector3d(0, R + d, 0);
  CHECK(sampson_residual<double>(x, th, 1.0) == Approx(d * (2 * R + d) / (2 * (R + d))));
}

TEST_CASE("refinement recovers noise-free ellipsoids exactly from a poor start", "[methods]") {
  for (const Coverage cov : {Coverage::full, Coverage::cap}) {
    const auto c = make(cov, 500, 0.0, 2, 70);
    Calibration<double> start = upper_truth(c);
    start.b += Eigen::Vector3d(0.03, -0.02, 0.04);
    start.G *= 1.05;
    start.G(0, 1) += 0.02;
    const auto r = refine(c.X, start);
    REQUIRE(r.ok());
    CHECK(r->converged);
    CHECK(bias_error(r->calibration, c) < 1e-8);
    CHECK(shape_error(r->calibration, c) < 1e-8);
    CHECK(r->rms() < 1e-8);
  }
}

TEST_CASE("refinement from the truth on cap data stays at the truth", "[methods]") {
  const int n = 2000;
  const double sigma = 0.01;
  const double unit = sigma / std::sqrt(static_cast<double>(n));
  const auto c = make(Coverage::cap, n, sigma, 4, 70);
  const auto r = refine(c.X, methods_test::truth(c));
  REQUIRE(r.ok());
  // A 70 deg cap leaves the hard iron along z poorly determined: the
  // standard error is ~10x that of full coverage, but there is no drift.
  CHECK(bias_error(r->calibration, c) < 60 * unit);
  CHECK(shape_error(r->calibration, c) < 60 * unit);
  // Li-Griffiths on the same data is biased far beyond that; the refinement
  // started from it reaches the same minimum as from the truth.
  const auto lg = fit_li_griffiths<double>(c.X);
  REQUIRE(lg.ok());
  CHECK(bias_error(lg->calibration, c) > 3 * bias_error(r->calibration, c));
  const auto rl = refine(c.X, lg->calibration);
  REQUIRE(rl.ok());
  CHECK((rl->calibration.b - r->calibration.b).norm() < 1e-6);
  CHECK((rl->calibration.H() - r->calibration.H()).norm() < 1e-6);
  // Noise estimate and normalisation.
  CHECK(std::sqrt(r->sigma2) == Approx(sigma).epsilon(0.1));
}

TEST_CASE("refinement works in float and with a field scale", "[methods]") {
  const auto c = make(Coverage::vehicle, 1000, 0.01, 6);
  const auto lg = fit_li_griffiths<double>(c.X);
  REQUIRE(lg.ok());
  const auto rd = refine(c.X, lg->calibration);
  const auto rf = refine(c.X, lg->calibration.cast<float>());
  REQUIRE(rd.ok());
  REQUIRE(rf.ok());
  CHECK((rf->calibration.b.cast<double>() - rd->calibration.b).norm() < 1e-4);
  const auto r48 = refine(c.X, lg->calibration.rescaled(48.5));
  REQUIRE(r48.ok());
  CHECK((r48->calibration.b - rd->calibration.b).norm() < 1e-8);
  CHECK((r48->calibration.G / 48.5 - rd->calibration.G).norm() < 1e-8);
  const auto rep = fit_refined(c.X, lg->calibration);
  REQUIRE(rep.ok());
  CHECK(rep->norm_exact);
  CHECK(rep->norm.mean == Approx(1).epsilon(1e-3));
  Calibration<double> bad = lg->calibration;
  bad.G.setZero();
  CHECK(refine(c.X, bad).code() == ErrorCode::invalid_argument);
}

TEST_CASE("heading error removes the unobservable rotation only", "[methods]") {
  const auto c = make(Coverage::full, 10, 0.0);
  const Calibration<double> t = methods_test::truth(c);
  CHECK(heading_rms_error(upper_truth(c), t) < 1e-9);
  Calibration<double> shifted = upper_truth(c);
  shifted.b += Eigen::Vector3d(0.02, 0, 0);
  CHECK(heading_rms_error(shifted, t) > 0.3);
}

TEST_CASE("predicted heading error matches the measured one within 1.5x", "[methods]") {
  for (const Coverage cov : {Coverage::full, Coverage::cap}) {
    double measured = 0, predicted = 0;
    const int seeds = 12;
    for (int s = 0; s < seeds; ++s) {
      const auto c = make(cov, 1000, 0.01, 300 + static_cast<std::uint64_t>(s), 90);
      const auto start = fit_als<double>(c.X);
      REQUIRE(start.ok());
      const auto r = refine(c.X, start->calibration);
      REQUIRE(r.ok());
      const auto u = calibration_uncertainty(r.value());
      REQUIRE(u.determined);
      const double m = heading_rms_error(r->calibration, methods_test::truth(c));
      measured += m * m;
      predicted += u.heading_rms_deg * u.heading_rms_deg;
      CHECK(u.sigma == Approx(0.01).epsilon(0.1));
    }
    const double ratio = std::sqrt(measured / predicted);
    INFO("coverage " << static_cast<int>(cov) << ": measured / predicted = " << ratio);
    CHECK(ratio < 1.5);
    CHECK(ratio > 1 / 1.5);
  }
}
