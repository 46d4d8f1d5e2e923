// The measurement model and its conversions (model.hpp, Eq. 2-7).
#include "catch.hpp"
#include "test_util.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

using magcal::Calibration;
using magcal::ErrorCode;
using Vec10 = magcal::Vector10<double>;

namespace {

Calibration<double> example_calibration() {
  Calibration<double> c;
  c.G << 1.5, 0.2, -0.1,  //
      0.0, 0.8, 0.3,      //
      0.0, 0.0, 1.1;
  c.b = Eigen::Vector3d(0.3, -2.0, 5.0);
  c.field = 1.0;
  return c;
}

/// A random symmetric positive definite H with condition number below ~20.
Eigen::Matrix3d random_spd(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) A(i, j) = u(rng);
  return A * A.transpose() + 0.3 * Eigen::Matrix3d::Identity();
}

}  // namespace

TEST_CASE("Calibration::apply calibrates one sample as G (m - b)", "[model]") {
  const Calibration<double> c = example_calibration();
  const Eigen::Vector3d m(1.3, 0.5, 7.0);
  // d = m - b = (1.0, 2.5, 2.0); G d typed out by hand:
  const Eigen::Vector3d expected(1.5 * 1.0 + 0.2 * 2.5 - 0.1 * 2.0, 0.8 * 2.5 + 0.3 * 2.0, 1.1 * 2.0);
  CHECK((c.apply(m) - expected).norm() < 1e-14);
  CHECK((c.H() - c.G.transpose() * c.G).norm() < 1e-15);
}

TEST_CASE("Calibration::apply on N x 3 matrices, row- and column-major", "[model]") {
  const Calibration<double> c = example_calibration();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd(0.0, 3.0);
  const int N = 17;
  Eigen::MatrixXd Xc(N, 3);  // column-major
  for (int r = 0; r < N; ++r)
    for (int j = 0; j < 3; ++j) Xc(r, j) = nd(rng);
  const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> Xr = Xc;

  Eigen::MatrixXd out_c(N, 3);
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> out_r(N, 3);
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> out_cr(N, 3);
  Eigen::MatrixXf out_f(N, 3);
  out_c.setZero();
  out_r.setZero();
  out_cr.setZero();
  out_f.setZero();
  c.apply(Xc, out_c);
  c.apply(Xr, out_r);
  c.apply(Xc, out_cr);  // column-major in, row-major out
  c.apply(Xr, out_f);   // and a float output
  for (int r = 0; r < N; ++r) {
    const Eigen::Vector3d m = Xc.row(r).transpose();
    const Eigen::Vector3d want = c.G * (m - c.b);
    CHECK((out_c.row(r).transpose() - want).norm() < 1e-13);
    CHECK((out_r.row(r).transpose() - want).norm() < 1e-13);
    CHECK((out_cr.row(r).transpose() - want).norm() < 1e-13);
    CHECK((out_f.row(r).transpose().cast<double>() - want).norm() < 1e-5 * (1 + want.norm()));
  }
  // A block of a larger matrix works as output too (the const_cast idiom).
  Eigen::MatrixXd big = Eigen::MatrixXd::Zero(N, 5);
  c.apply(Xc, big.middleCols(1, 3));
  CHECK((big.middleCols(1, 3) - out_c).norm() < 1e-13);
  CHECK(big.col(0).norm() == 0.0);
  CHECK(big.col(4).norm() == 0.0);
}

TEST_CASE("quadric_coefficients and quadric_H are inverse and evaluate Eq. 7", "[model]") {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int t = 0; t < 20; ++t) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    for (int i = 0; i < 3; ++i)
      for (int j = i; j < 3; ++j) H(i, j) = H(j, i) = u(rng);
    const Eigen::Vector3d g(u(rng), u(rng), u(rng));
    const double l = u(rng);
    const Vec10 k = magcal::quadric_coefficients<double>(H, g, l);
    CHECK((magcal::quadric_H<double>(k) - H).norm() < 1e-15);
    const Eigen::Vector3d x(u(rng), u(rng), u(rng));
    const double direct = x.dot(H * x) + g.dot(x) + l;
    CHECK(std::abs(k.dot(magcal::design_vector<double>(x)) - direct) < 1e-12);
  }
}

TEST_CASE("ellipsoid_to_calibration recovers G and b from a known (H, b)", "[model]") {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  std::uniform_real_distribution<double> pos(0.2, 5.0);
  for (int t = 0; t < 30; ++t) {
    const Eigen::Matrix3d H = random_spd(rng);
    const Eigen::Vector3d b(u(rng), u(rng), u(rng));
    const double r2 = pos(rng);
    const double field = t % 2 ? 1.0 : 48.5;
    // x^T H x - 2 b^T H x + b^T H b - r^2 = 0  (Eq. 4), times a random nonzero factor.
    const double factor = (t % 3 == 0 ? -1.0 : 1.0) * pos(rng);
    const Vec10 k =
        factor * magcal::quadric_coefficients<double>(H, Eigen::Vector3d(-2 * H * b), b.dot(H * b) - r2);
    const auto cal = magcal::ellipsoid_to_calibration<double>(k, field);
    REQUIRE(cal.ok());
    const Eigen::Matrix3d& G = cal->G;
    CHECK(G == G.transpose());  // the symmetric root
    const Eigen::Matrix3d want = H / r2 * field * field;
    CHECK(magcal_test::rel(Eigen::Matrix3d(G.transpose() * G), want) < 1e-12);
    CHECK((cal->b - b).norm() < 1e-12 * (1 + b.norm()));
    CHECK(cal->field == field);
    // G is the unique symmetric positive-definite root of the target H
    // (checked against Eigen's own eigen-solver), and triangular() its
    // unique upper-triangular Cholesky factor.
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(want);
    REQUIRE(es.eigenvalues().minCoeff() > 0);
    CHECK(magcal_test::rel(G, Eigen::Matrix3d(es.operatorSqrt())) < 1e-12);
    const Eigen::Matrix3d U = Eigen::LLT<Eigen::Matrix3d>(want).matrixU();
    CHECK(magcal_test::rel(cal->triangular().G, U) < 1e-12);
    // Points on the ellipsoid calibrate to norm `field`.
    Eigen::LLT<Eigen::Matrix3d> llt(H);
    const Eigen::Vector3d dir = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Matrix3d Uh = llt.matrixU();
    const Eigen::Vector3d x = b + std::sqrt(r2) * Uh.triangularView<Eigen::Upper>().solve(dir);
    CHECK(std::abs(cal->apply(x).norm() - field) < 1e-11 * field);
  }
}

TEST_CASE("sign flip of k gives the same calibration", "[model]") {
  std::mt19937_64 rng(3);
  const Eigen::Matrix3d H = random_spd(rng);
  const Eigen::Vector3d b(0.5, -1.0, 2.0);
  const Vec10 k = magcal::quadric_coefficients<double>(H, Eigen::Vector3d(-2 * H * b), b.dot(H * b) - 1.7);
  const auto c1 = magcal::ellipsoid_to_calibration<double>(k);
  const auto c2 = magcal::ellipsoid_to_calibration<double>(Vec10(-k));
  REQUIRE(c1.ok());
  REQUIRE(c2.ok());
  CHECK((c1->G - c2->G).norm() == 0.0);
  CHECK((c1->b - c2->b).norm() == 0.0);
}

TEST_CASE("calibration_to_coefficients round-trips through ellipsoid_to_calibration", "[model]") {
  Calibration<double> c = example_calibration();
  c.field = 3.0;
  const Vec10 k = magcal::calibration_to_coefficients(c);
  // k . m(x) = ||G (x - b)||^2 / field^2 - 1 at a random point.
  const Eigen::Vector3d x(0.7, -0.4, 2.2);
  const double direct = c.apply(x).squaredNorm() / 9.0 - 1.0;
  CHECK(std::abs(k.dot(magcal::design_vector<double>(x)) - direct) < 1e-12);
  const auto back = magcal::ellipsoid_to_calibration<double>(k, 3.0);
  REQUIRE(back.ok());
  // c.G is upper triangular with a positive diagonal, so it is the Cholesky
  // factor of H; the fit returns the symmetric root of the same H.
  CHECK(magcal_test::rel(back->triangular().G, c.G) < 1e-13);
  CHECK(magcal_test::rel(back->H(), c.H()) < 1e-13);
  CHECK(magcal_test::rel(back->G, c.symmetric().G) < 1e-13);
  CHECK(magcal_test::rel(back->b, c.b) < 1e-13);
  // rescaled changes G only, proportionally.
  const Calibration<double> r = c.rescaled(6.0);
  CHECK(r.field == 6.0);
  CHECK(magcal_test::rel(r.G, Eigen::Matrix3d(2.0 * c.G)) < 1e-15);
  CHECK(r.b == c.b);
  const Calibration<float> f = c.cast<float>();
  CHECK((f.G.cast<double>() - c.G).norm() < 1e-6);
}

TEST_CASE("ellipsoid_to_calibration refuses what is not a real ellipsoid", "[model][errors]") {
  const Eigen::Vector3d b(0.1, 0.2, -0.3);
  SECTION("hyperboloid: H indefinite") {
    const Eigen::Matrix3d H = Eigen::Vector3d(1.0, 2.0, -0.5).asDiagonal();
    const Vec10 k = magcal::quadric_coefficients<double>(H, Eigen::Vector3d(-2 * H * b), b.dot(H * b) - 1);
    for (const Vec10& kk : {k, Vec10(-k)}) {
      const auto c = magcal::ellipsoid_to_calibration<double>(kk);
      REQUIRE_FALSE(c.ok());
      CHECK(c.code() == ErrorCode::not_ellipsoid);
      CHECK(std::string(c.message().c_str()).find("positive definite") != std::string::npos);
    }
  }
  SECTION("hyperboloid with positive trace but negative determinant") {
    Eigen::Matrix3d H;
    H << 1, 0, 0, 0, 1, 1.5, 0, 1.5, 1;  // eigenvalues 1, 2.5, -0.5
    const Vec10 k = magcal::quadric_coefficients<double>(H, Eigen::Vector3d::Zero(), -1.0);
    CHECK(magcal::ellipsoid_to_calibration<double>(k).code() == ErrorCode::not_ellipsoid);
  }
  SECTION("imaginary ellipsoid: r^2 <= 0") {
    const Eigen::Matrix3d H = Eigen::Vector3d(1.0, 2.0, 0.5).asDiagonal();
    for (const double r2 : {-1.0, -1e-3, 0.0}) {
      const Vec10 k = magcal::quadric_coefficients<double>(H, Eigen::Vector3d(-2 * H * b), b.dot(H * b) - r2);
      const auto c = magcal::ellipsoid_to_calibration<double>(k);
      REQUIRE_FALSE(c.ok());
      CHECK(c.code() == ErrorCode::not_ellipsoid);
      CHECK(std::string(c.message().c_str()).find("r^2") != std::string::npos);
    }
  }
  SECTION("degenerate: H singular (a cylinder)") {
    const Eigen::Matrix3d H = Eigen::Vector3d(1.0, 1.0, 0.0).asDiagonal();
    const Vec10 k = magcal::quadric_coefficients<double>(H, Eigen::Vector3d::Zero(), -1.0);
    CHECK(magcal::ellipsoid_to_calibration<double>(k).code() == ErrorCode::not_ellipsoid);
  }
  SECTION("non-finite coefficients") {
    const Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
    const Vec10 k0 = magcal::quadric_coefficients<double>(H, Eigen::Vector3d::Zero(), -1.0);
    for (int i : {0, 4, 9}) {
      for (const double bad : {std::numeric_limits<double>::quiet_NaN(),
                               std::numeric_limits<double>::infinity()}) {
        Vec10 k = k0;
        k[i] = bad;
        const auto c = magcal::ellipsoid_to_calibration<double>(k);
        REQUIRE_FALSE(c.ok());
        CHECK(c.code() == ErrorCode::not_ellipsoid);
        CHECK(std::string(c.message().c_str()).find("non-finite") != std::string::npos);
      }
    }
  }
  SECTION("the zero vector") {
    CHECK(magcal::ellipsoid_to_calibration<double>(Vec10(Vec10::Zero())).code() ==
          ErrorCode::not_ellipsoid);
  }
}

TEST_CASE("Result carries value or error, error names are stable", "[model][errors]") {
  const magcal::Result<int> ok_r(5);
  CHECK(ok_r.ok());
  CHECK(static_cast<bool>(ok_r));
  CHECK(*ok_r == 5);
  CHECK(ok_r.code() == ErrorCode::ok);
  const magcal::Result<int> bad(magcal::make_error(ErrorCode::too_few_samples, "", 3));
  CHECK_FALSE(bad.ok());
  CHECK(bad.error().count == 3);
  CHECK(std::string(bad.message().c_str()).find("got 3") != std::string::npos);
  CHECK(std::string(magcal::error_name(ErrorCode::degenerate)) == "degenerate");
  CHECK(std::string(magcal::error_name(ErrorCode::not_ellipsoid)) == "not_ellipsoid");
  CHECK(std::string(magcal::error_name(ErrorCode::invalid_argument)) == "invalid_argument");
  // A small buffer truncates safely and stays terminated.
  char buf[8];
  magcal::format_error(bad.error(), buf, sizeof(buf));
  CHECK(std::string(buf).size() == 7);
}
