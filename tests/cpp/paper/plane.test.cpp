// The intersecting plane, its branches (Eq. 18-20) and the ellipse
// constraint 4AB - C^2 = k^T M k (Eq. 9-14).
#include "catch.hpp"
#include "test_util.hpp"

#include <Eigen/SVD>

using magcal::Branch;
using magcal::Plane;
using Vec10 = magcal::Vector10<double>;

namespace {

/// The point of the plane a x + b y + g z + z0 = 1 (Eq. 18; (a, b, g) the
/// normal of `plane`, whose branch is taken) with free coordinates (u, v)
/// (plane.hpp's order: x-branch (y, z), y-branch (x, z), z-branch (x, y));
/// the eliminated one solves the plane's equation directly. The offset z0
/// is not part of Plane: it does not enter the constraint, which the tests
/// below check by substituting with one.
Eigen::Vector3d point_on(const Plane<double>& plane, double z0, double u, double v) {
  const int e = static_cast<int>(plane.branch());
  const int iu = e == 0 ? 1 : 0, iv = e == 2 ? 1 : 2;
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  x[iu] = u;
  x[iv] = v;
  const Eigen::Vector3d& n = plane.normal;
  x[e] = (1 - z0 - n[iu] * u - n[iv] * v) / n[e];
  return x;
}

/// The second-order part (A, B, C) of f(u, v) = k . m(x(u, v)) on the plane,
/// by central finite differences (exact for a quadratic up to rounding).
Eigen::Vector3d conic_by_substitution(const Vec10& k, const Plane<double>& plane, double z0,
                                      double u, double v, double h = 0.5) {
  auto f = [&](double uu, double vv) {
    return k.dot(magcal::design_vector<double>(point_on(plane, z0, uu, vv)));
  };
  const double A = (f(u + h, v) - 2 * f(u, v) + f(u - h, v)) / (2 * h * h);
  const double B = (f(u, v + h) - 2 * f(u, v) + f(u, v - h)) / (2 * h * h);
  const double C = (f(u + h, v + h) - f(u + h, v - h) - f(u - h, v + h) + f(u - h, v - h)) / (4 * h * h);
  return Eigen::Vector3d(A, B, C);
}

Vec10 random_k(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Vec10 k;
  for (int i = 0; i < 10; ++i) k[i] = u(rng);
  return k;
}

}  // namespace

TEST_CASE("Plane::branch picks the largest |coefficient|, ties go to z then y", "[plane]") {
  CHECK(Plane<double>(1.0, 0.5, 0.2).branch() == Branch::x);
  CHECK(Plane<double>(-3.0, 0.5, 2.9).branch() == Branch::x);
  CHECK(Plane<double>(0.1, -2.0, 1.0).branch() == Branch::y);
  CHECK(Plane<double>(0.3, 0.3, -0.9).branch() == Branch::z);
  CHECK(Plane<double>(0.0, 0.0, 1.0).branch() == Branch::z);
  CHECK(Plane<double>().branch() == Branch::z);  // default normal (0, 0, 1)
  // Ties (documented in plane.hpp): the later axis wins, z over y over x.
  CHECK(Plane<double>(1.0, 1.0, 1.0).branch() == Branch::z);
  CHECK(Plane<double>(-1.0, 1.0, -1.0).branch() == Branch::z);
  CHECK(Plane<double>(1.0, -1.0, 0.5).branch() == Branch::y);
  CHECK(Plane<double>(2.0, 0.5, -2.0).branch() == Branch::z);
  CHECK(Plane<double>(0.1, 2.0, 2.0).branch() == Branch::z);
}

TEST_CASE("Plane::slopes are Eq. 19/20's ratios for each branch", "[plane]") {
  const Plane<double> px(4.0, 1.0, -2.0), py(1.0, -4.0, 2.0), pz(1.0, 2.0, -4.0);
  CHECK(px.slopes()[0] == -1.0 / 4.0);  // x = -(b/a) y - (g/a) z - ...
  CHECK(px.slopes()[1] == 2.0 / 4.0);
  CHECK(py.slopes()[0] == 1.0 / 4.0);  // y = -(a/b) x - (g/b) z - ...
  CHECK(py.slopes()[1] == 2.0 / 4.0);
  CHECK(pz.slopes()[0] == 1.0 / 4.0);  // z = -(a/g) x - (b/g) y - ... (Eq. 19)
  CHECK(pz.slopes()[1] == 2.0 / 4.0);
  CHECK(Plane<double>(1, 2, 3).valid());
  CHECK_FALSE(Plane<double>(0, 0, 0).valid());
  CHECK_FALSE(Plane<double>(std::numeric_limits<double>::quiet_NaN(), 0, 1).valid());
  CHECK_FALSE(Plane<double>(std::numeric_limits<double>::infinity(), 0, 1).valid());
}

TEST_CASE("section_map gives the conic of the quadric on the plane, by substitution",
          "[plane]") {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  int seen[3] = {0, 0, 0};
  for (int t = 0; t < 90; ++t) {
    const int axis = t % 3;
    const Plane<double> plane(magcal_test::normal_on_branch(rng, axis));
    const double z0 = u(rng);
    REQUIRE(static_cast<int>(plane.branch()) == axis);
    ++seen[axis];
    const Vec10 k = random_k(rng);
    const Eigen::Vector3d abc = magcal::section_map(plane) * k.head<6>();
    const double u0 = u(rng), v0 = u(rng);
    const Eigen::Vector3d fd = conic_by_substitution(k, plane, z0, u0, v0);
    CHECK((abc - fd).norm() < 1e-9 * (1 + abc.norm()));
    // The rest of f is affine in (u, v): f - (A u^2 + B v^2 + C u v) has
    // vanishing second differences everywhere, checked at a second point.
    auto f = [&](double uu, double vv) {
      return k.dot(magcal::design_vector<double>(point_on(plane, z0, uu, vv))) -
             (abc[0] * uu * uu + abc[1] * vv * vv + abc[2] * uu * vv);
    };
    const double uu = u(rng), vv = u(rng);
    const double lin = f(uu, vv) - f(0, 0);
    const double lin_pred = (f(1, 0) - f(0, 0)) * uu + (f(0, 1) - f(0, 0)) * vv;
    CHECK(std::abs(lin - lin_pred) < 1e-9 * (1 + std::abs(lin)));
  }
  CHECK(seen[0] == 30);
  CHECK(seen[1] == 30);
  CHECK(seen[2] == 30);
}

TEST_CASE("z-branch constraint_block is the paper's Eq. 14", "[plane]") {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int t = 0; t < 10; ++t) {
    // Eq. 8 writes the plane as m_z = a m_x + b m_y + g, i.e. Eq. 19 with
    // a = -a18/g18, b = -b18/g18.
    const Eigen::Vector3d n(u(rng), u(rng), 1.5 + u(rng) * 0.4);
    const Plane<double> plane(n);
    REQUIRE(plane.branch() == Branch::z);
    const double a = -n[0] / n[2], b = -n[1] / n[2];
    magcal::Matrix6<double> M11;
    M11 << 0, 2, 2 * b * b, 0, 2 * b, 0,       //
        2, 0, 2 * a * a, 0, 0, 2 * a,          //
        2 * b * b, 2 * a * a, 0, -2 * a * b, 0, 0,  //
        0, 0, -2 * a * b, -1, -a, -b,          //
        2 * b, 0, 0, -a, -a * a, a * b,        //
        0, 2 * a, 0, -b, a * b, -b * b;
    CHECK((magcal::constraint_block(plane) - M11).norm() < 1e-14);
    // Eq. 10 typed in literally as well.
    Vec10 k;
    for (int i = 0; i < 10; ++i) k[i] = u(rng);
    const double A = k[0] + a * a * k[2] + a * k[5];
    const double B = k[1] + b * b * k[2] + b * k[4];
    const double C = 2 * a * b * k[2] + k[3] + a * k[4] + b * k[5];
    CHECK((magcal::section_map(plane) * k.head<6>() - Eigen::Vector3d(A, B, C)).norm() < 1e-14);
  }
}

TEST_CASE("k^T M k = 4AB - C^2, M has rank 3, and 4AB - C^2 = 4 n^T adj(H) n", "[plane]") {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int t = 0; t < 60; ++t) {
    const Plane<double> plane(magcal_test::normal_on_branch(rng, t % 3));
    const double z0 = u(rng);
    const Vec10 k = random_k(rng);
    const Eigen::Vector3d abc = conic_by_substitution(k, plane, z0, u(rng), u(rng));
    const double disc = 4 * abc[0] * abc[1] - abc[2] * abc[2];
    const magcal::Matrix10<double> M = magcal::constraint_matrix(plane);
    CHECK(std::abs(k.dot(M * k) - disc) < 1e-9 * (1 + std::abs(disc)));
    CHECK((M.topLeftCorner<6, 6>() - magcal::constraint_block(plane)).norm() == 0.0);
    CHECK(M.bottomRows<4>().norm() == 0.0);
    CHECK(M.rightCols<4>().norm() == 0.0);
    CHECK((M - M.transpose()).norm() == 0.0);

    // Rank 3 (and one positive eigenvalue: the constraint is indefinite).
    Eigen::JacobiSVD<magcal::Matrix10<double>> svd(M);
    const auto sv = svd.singularValues();
    CHECK(sv[2] > 1e-6 * sv[0]);
    CHECK(sv[3] < 1e-12 * sv[0]);

    // 4AB - C^2 = 4 n^T adj(H) n, n the normal scaled so that its eliminated
    // component is 1, built from the slopes: x_e = p u + q v + ...
    const int e = static_cast<int>(plane.branch());
    const int iu = e == 0 ? 1 : 0, iv = e == 2 ? 1 : 2;
    Eigen::Vector3d nn = Eigen::Vector3d::Zero();
    nn[e] = 1;
    nn[iu] = -plane.slopes()[0];
    nn[iv] = -plane.slopes()[1];
    CHECK((nn - plane.normal / plane.normal[e]).norm() < 1e-14);
    const Eigen::Matrix3d H = magcal::quadric_H<double>(k);
    const Eigen::Matrix3d adj = magcal_test::adjugate(H);
    CHECK((adj * H - H.determinant() * Eigen::Matrix3d::Identity()).norm() < 1e-12);
    CHECK(std::abs(disc - 4 * nn.dot(adj * nn)) < 1e-9 * (1 + std::abs(disc)));
  }
}
