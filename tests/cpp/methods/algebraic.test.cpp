// The algebraic methods beyond the paper: minmax, sphere, Li-Griffiths, ALS.
#include <cmath>
#include <random>

#include <magcal/methods/als.hpp>
#include <magcal/methods/minmax.hpp>
#include <magcal/methods/sphere.hpp>
#include <magcal/methods/li_griffiths.hpp>

#include "catch.hpp"
#include "test_util.hpp"
#include "methods_util.hpp"
#include "synthetic.hpp"

using namespace magcal;
using methods_test::bias_error;
using methods_test::Coverage;
using methods_test::make;
using methods_test::shape_error;

namespace {

/// Noise-free samples on the ellipsoid x = K u + b that include the six
/// axis extremes (so min-max is exact when K is diagonal).
Eigen::MatrixXd with_extremes(const Eigen::Matrix3d& K, const Eigen::Vector3d& b, int n) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd;
  Eigen::MatrixXd X(n, 3);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d u(nd(rng), nd(rng), nd(rng));
    if (i < 6) u = Eigen::Vector3d::Unit(i % 3) * (i < 3 ? 1.0 : -1.0);
    X.row(i) = (K * u.normalized() + b).transpose();
  }
  return X;
}

}  // namespace

TEST_CASE("minmax and sphere are exact on the shapes they model", "[methods]") {
  const Eigen::Vector3d b(0.4, -0.25, 0.6);
  const Eigen::Matrix3d K = Eigen::Vector3d(1.2, 0.9, 1.05).asDiagonal();
  const auto mm = fit_minmax<double>(with_extremes(K, b, 200));
  REQUIRE(mm.ok());
  CHECK((mm->calibration.b - b).norm() < 1e-12);
  CHECK((mm->calibration.G - Eigen::Matrix3d(K.inverse())).norm() < 1e-12);
  CHECK(std::isnan(mm->lambda));
  CHECK(mm->norm_exact);

  const Eigen::Matrix3d Ks = 1.3 * Eigen::Matrix3d::Identity();
  const auto sp = fit_sphere<double>(with_extremes(Ks, b, 200), FitSettings{48.5});
  REQUIRE(sp.ok());
  CHECK((sp->calibration.b - b).norm() < 1e-10);
  CHECK((sp->calibration.G - 48.5 / 1.3 * Eigen::Matrix3d::Identity()).norm() < 1e-8);
  // k is normalised as ||G (x - b)||^2 / field^2 - 1.
  CHECK(sp->k.dot(design_vector<double>(Eigen::Vector3d(b + Eigen::Vector3d(1.3, 0, 0)))) ==
        Approx(0).margin(1e-10));

  // An axis that never changes is refused.
  Eigen::MatrixXd flat = with_extremes(K, b, 50);
  flat.col(2).setConstant(0.3);
  CHECK(fit_minmax<double>(flat).code() == ErrorCode::degenerate);
}

TEST_CASE("Li-Griffiths constraint is 4J - I^2 in magcal's coefficient order", "[methods]") {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> nd;
  const Matrix6<double> C1 = li_griffiths_constraint<double>();
  for (int t = 0; t < 5; ++t) {
    Vector6<double> k;
    for (int i = 0; i < 6; ++i) k[i] = nd(rng);
    // Li & Griffiths: a x^2 + b y^2 + c z^2 + 2f yz + 2g xz + 2h xy; magcal d = 2h, e = 2f, f = 2g.
    const double a = k[0], b = k[1], c = k[2], h = k[3] / 2, f = k[4] / 2, g = k[5] / 2;
    const double I = a + b + c, J = a * b + b * c + c * a - f * f - g * g - h * h;
    CHECK(k.dot(C1 * k) == Approx(4 * J - I * I).epsilon(1e-12));
  }
}

TEST_CASE("Li-Griffiths and ALS recover noise-free ellipsoids exactly", "[methods]") {
  for (const Coverage cov : {Coverage::full, Coverage::cap, Coverage::vehicle}) {
    const auto c = make(cov, 400, 0.0, 11, 70);
    const auto cs = condition_samples<double>(c.X);
    REQUIRE(cs.ok());
    const auto lg = fit_li_griffiths(cs.value());
    REQUIRE(lg.ok());
    CHECK(bias_error(lg->calibration, c) < 1e-8);
    CHECK(shape_error(lg->calibration, c) < 1e-8);
    const auto sol = solve_li_griffiths(cs.value());
    REQUIRE(sol.ok());
    CHECK(sol->k.head<6>().dot(li_griffiths_constraint<double>() * sol->k.head<6>()) ==
          Approx(1).epsilon(1e-10));
    const auto als = solve_als(cs.value());
    REQUIRE(als.ok());
    CHECK(als->sigma2 == 0);
    const auto ar = fit_als(cs.value());
    REQUIRE(ar.ok());
    CHECK(bias_error(ar->calibration, c) < 1e-8);
    CHECK(shape_error(ar->calibration, c) < 1e-8);
  }
}

TEST_CASE("Li-Griffiths and ALS: noisy recovery within noise-scaled tolerances", "[methods]") {
  const int n = 2000;
  const double sigma = 0.01;
  const double unit = sigma / std::sqrt(static_cast<double>(n));  // ~ one standard error
  const auto c = make(Coverage::full, n, sigma, 5);
  const auto lg = fit_li_griffiths<double>(c.X);
  const auto als = fit_als<double>(c.X);
  REQUIRE(lg.ok());
  REQUIRE(als.ok());
  CHECK(bias_error(lg->calibration, c) < 10 * unit);
  CHECK(bias_error(als->calibration, c) < 10 * unit);
  CHECK(shape_error(als->calibration, c) < 20 * unit);
  // On full coverage Li-Griffiths' bias is in the shape, of order sigma^2.
  CHECK(shape_error(lg->calibration, c) < 20 * unit + 20 * sigma * sigma);
  // The ALS noise estimate is consistent.
  const auto cs = condition_samples<double>(c.X);
  const auto sol = solve_als(cs.value());
  REQUIRE(sol.ok());
  CHECK(sol->noise_sigma == Approx(sigma).epsilon(0.05));
}

TEST_CASE("ALS moments are read off J^T J and remove the noise bias", "[methods]") {
  const double sigma = 0.02;
  const auto c = make(Coverage::cap, 4000, sigma, 9, 90);
  const auto cs = condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const AlsScatter<double> ps = als_scatter(cs.value());
  CHECK((ps.psi0 - cs->S).norm() < 1e-12 * cs->S.norm());
  // Direct evaluation of psi(t) with the Hermite polynomials per coordinate.
  const double t = 0.003;
  auto he = [t](int p, double x) {
    switch (p) {
      case 0: return 1.0;
      case 1: return x;
      case 2: return x * x - t;
      case 3: return x * x * x - 3 * t * x;
      default: return x * x * x * x - 6 * t * x * x + 3 * t * t;
    }
  };
  const auto& e = detail::design_exponents();
  Matrix10<double> direct = Matrix10<double>::Zero();
  for (Eigen::Index r = 0; r < c.X.rows(); ++r) {
    const Eigen::Vector3d x = (c.X.row(r).transpose() - cs->center) * cs->scale;
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j < 10; ++j)
        direct(i, j) += he(e[i][0] + e[j][0], x[0]) * he(e[i][1] + e[j][1], x[1]) *
                        he(e[i][2] + e[j][2], x[2]);
  }
  CHECK((ps.at(t) - direct).norm() < 1e-9 * direct.norm());
  // At the true noise level the true ellipsoid is (nearly) a null vector of
  // psi, while the uncorrected scatter matrix keeps a residual of order sigma^2.
  Calibration<double> tc = methods_test::truth(c);
  Calibration<double> cc;  // the truth in conditioned units
  cc.G = tc.G / cs->scale;
  cc.b = (tc.b - cs->center) * cs->scale;
  const Vector10<double> k0 = calibration_to_coefficients(cc);
  const double s2 = sigma * sigma * cs->scale * cs->scale;
  const double biased = k0.dot(cs->S * k0);
  const double corrected = k0.dot(ps.at(s2) * k0);
  CHECK(std::abs(corrected) < 0.05 * biased);
  // A known noise level is used as given.
  AlsSettings known;
  known.noise_sigma = sigma;
  const auto sol = solve_als(cs.value(), known);
  REQUIRE(sol.ok());
  CHECK(sol->noise_sigma == Approx(sigma).epsilon(1e-12));
}

TEST_CASE("ALS is consistent where Li-Griffiths is biased (hemisphere, high noise)",
          "[methods]") {
  double lg_err = 0, als_err = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const auto c = make(Coverage::cap, 5000, 0.02, seed, 90);
    const auto cs = condition_samples<double>(c.X);
    const auto lg = fit_li_griffiths(cs.value());
    const auto als = fit_als(cs.value());
    REQUIRE(lg.ok());
    REQUIRE(als.ok());
    lg_err += bias_error(lg->calibration, c);
    als_err += bias_error(als->calibration, c);
  }
  CHECK(als_err < 0.25 * lg_err);
}

TEST_CASE("Li-Griffiths and ALS work in float", "[methods]") {
  const auto c = make(Coverage::full, 1000, 0.01, 4);
  const auto lg = fit_li_griffiths<float>(c.X);
  const auto als = fit_als<float>(c.X);
  const auto sp = fit_sphere<float>(c.X);
  const auto mm = fit_minmax<float>(c.X);
  REQUIRE(lg.ok());
  REQUIRE(als.ok());
  REQUIRE(sp.ok());
  REQUIRE(mm.ok());
  const auto lgd = fit_li_griffiths<double>(c.X);
  const auto alsd = fit_als<double>(c.X);
  CHECK((lg->calibration.b.cast<double>() - lgd->calibration.b).norm() < 1e-4);
  CHECK((als->calibration.b.cast<double>() - alsd->calibration.b).norm() < 1e-4);
  CHECK(shape_error(als->calibration, c) < 0.01);
}

TEST_CASE("algebraic methods report errors instead of failing", "[methods]") {
  Eigen::MatrixXd few = Eigen::MatrixXd::Random(5, 3);
  CHECK(fit_li_griffiths<double>(few).code() == ErrorCode::too_few_samples);
  CHECK(fit_als<double>(few).code() == ErrorCode::too_few_samples);
  CHECK(fit_minmax<double>(few).code() == ErrorCode::too_few_samples);
  Eigen::MatrixXd bad = make(Coverage::full, 50, 0.01).X;
  bad(7, 1) = std::nan("");
  const auto r = fit_sphere<double>(bad);
  CHECK(r.code() == ErrorCode::non_finite);
  CHECK(r.error().index == 7);
  CHECK(fit_minmax<double>(bad).code() == ErrorCode::non_finite);
  const auto c = make(Coverage::full, 100, 0.01);
  CHECK(fit_li_griffiths<double>(c.X, FitSettings{-1.0}).code() == ErrorCode::invalid_argument);
}
