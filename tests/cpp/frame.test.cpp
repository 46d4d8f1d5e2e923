// The calibrated frame (issue 13, item 2): every fit returns G as the
// symmetric positive-definite root of H = G^T G, so cal.apply() is in the
// sensor's own axes, and heading from it needs no alignment when the true
// soft iron is symmetric (K = R diag(s) R^T). docs/heading.md.
#include "catch.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <vector>

using magcal::Calibration;
using magcal::HeadingAlignment;
using magcal::Method;

namespace {

/// A symmetric soft iron K = R diag(s) R^T, R a random rotation, axis ratio
/// s_max / s_min between 1.5 and 3, and a hard iron of up to 0.6 field.
struct Truth {
  Eigen::Matrix3d K;
  Eigen::Vector3d b;
};

Truth symmetric_truth(std::uint64_t seed) {
  std::mt19937_64 rng(1000 + seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  const Eigen::Quaterniond q(nd(rng), nd(rng), nd(rng), nd(rng));
  const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
  const double ratio = 1.5 + 1.5 * ud(rng);
  const Eigen::Vector3d s(0.7, 0.7 * (1 + (ratio - 1) * ud(rng)), 0.7 * ratio);
  Truth t;
  t.K = R * s.asDiagonal() * R.transpose();
  t.b = Eigen::Vector3d(0.6 * (2 * ud(rng) - 1), 0.6 * (2 * ud(rng) - 1), 0.6 * (2 * ud(rng) - 1));
  return t;
}

magcal_test::Case tumble(const Truth& t, int n, double noise, std::uint64_t seed) {
  magcal_test::Spec s;
  s.n = n;
  s.noise = noise;
  s.seed = seed;
  return magcal_test::make_case(s, t.K, t.b);
}

Calibration<double> truth_of(const magcal_test::Case& c) {
  Calibration<double> t;
  t.G = c.K.inverse();
  t.b = c.b;
  t.field = c.field;
  return t;
}

double asymmetry(const Eigen::Matrix3d& G) { return (G - G.transpose()).norm() / G.norm(); }

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

}  // namespace

TEST_CASE("symmetric_root and triangular_root factor H", "[frame]") {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 50; ++i) {
    Eigen::Matrix3d A;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) A(r, k) = u(rng);
    const Eigen::Matrix3d H = A * A.transpose() + 0.05 * Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d S = magcal::symmetric_root(H);
    CHECK(asymmetry(S) == 0);
    CHECK((S * S - H).norm() <= 1e-13 * H.norm());
    Eigen::Vector3d w;
    magcal::detail::jacobi_eigen<double, 3>(S, w);
    CHECK(w.minCoeff() > 0);  // the positive root
    const Eigen::Matrix3d U = magcal::triangular_root(H);
    CHECK((U.transpose() * U - H).norm() <= 1e-13 * H.norm());
    CHECK(U(1, 0) == 0);
    CHECK(U(2, 0) == 0);
    CHECK(U(2, 1) == 0);
    CHECK(U.diagonal().minCoeff() > 0);
    // Polar decomposition: U = Q S with Q a proper rotation.
    const Eigen::Matrix3d Q = U * S.inverse();
    CHECK((Q.transpose() * Q - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    CHECK(Q.determinant() == Approx(1.0).margin(1e-12));
    // float
    const Eigen::Matrix3f Sf = magcal::symmetric_root(Eigen::Matrix3f(H.cast<float>()));
    CHECK((Sf * Sf - H.cast<float>()).norm() <= 2e-6f * static_cast<float>(H.norm()));
  }
  // Not positive definite: NaN, never a plausible matrix.
  const Eigen::Matrix3d bad = Eigen::Vector3d(1, -1, 2).asDiagonal();
  CHECK_FALSE(magcal::symmetric_root(bad).allFinite());
  CHECK_FALSE(magcal::triangular_root(bad).allFinite());
}

TEST_CASE("Calibration::symmetric and triangular keep H, b and field", "[frame]") {
  const Truth t = symmetric_truth(1);
  Calibration<double> c;
  c.G = t.K.inverse() * 2.5;
  c.b = t.b;
  c.field = 2.5;
  const auto s = c.symmetric(), u = c.triangular();
  CHECK((s.G - c.G).norm() < 1e-13 * c.G.norm());  // a symmetric G is its own root
  CHECK((u.H() - c.H()).norm() < 1e-13 * c.H().norm());
  CHECK(u.b == c.b);
  CHECK(u.field == c.field);
  CHECK((u.symmetric().G - c.G).norm() < 1e-13 * c.G.norm());
  CHECK(u.G(2, 0) == 0);
}

TEST_CASE("ellipsoid_to_calibration returns K^-1 for a symmetric K", "[frame]") {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const Truth t = symmetric_truth(seed);
    const Eigen::Matrix3d G = t.K.inverse();
    Calibration<double> c;
    c.G = G * 3;
    c.b = t.b;
    c.field = 3;
    const auto r = magcal::ellipsoid_to_calibration<double>(
        Eigen::Matrix<double, 10, 1>(-4.5 * magcal::calibration_to_coefficients(c)), 3.0);
    REQUIRE(r.ok());
    CHECK((r->G - 3 * G).norm() < 1e-12 * G.norm());
    CHECK((r->b - t.b).norm() < 1e-12);
    const auto rf = magcal::ellipsoid_to_calibration<float>(
        Eigen::Matrix<float, 10, 1>(magcal::calibration_to_coefficients(c).cast<float>()), 3.0f);
    REQUIRE(rf.ok());
    CHECK((rf->G.cast<double>() - 3 * G).norm() < 1e-4 * G.norm());
  }
}

TEST_CASE("every method returns a symmetric positive-definite G", "[frame]") {
  const Truth t = symmetric_truth(2);
  const auto c = tumble(t, 400, 0.005, 7);
  magcal::MethodSettings opt;
  opt.diagnose = false;
  for (int i = 0; i < magcal::kMethodCount; ++i) {
    const auto m = static_cast<Method>(i);
    INFO(magcal::method_name(m));
    for (const bool refine : {false, true}) {
      opt.refine = refine;
      const auto r = magcal::fit_method<double>(c.X, m, opt);
      REQUIRE(r.ok());
      CHECK(asymmetry(r->calibration.G) < 1e-14);
      Eigen::Vector3d w;
      magcal::detail::jacobi_eigen<double, 3>(r->calibration.G, w);
      CHECK(w.minCoeff() > 0);
    }
  }
  // The refinement hands back the symmetric root of its triangular theta,
  // and calibration_parameters reads it back as that theta.
  const auto als = magcal::fit_als<double>(c.X);
  REQUIRE(als.ok());
  const auto r = magcal::refine(c.X, als->calibration);
  REQUIRE(r.ok());
  CHECK(asymmetry(r->calibration.G) < 1e-14);
  const auto th = magcal::calibration_parameters(r->calibration);
  const auto back = magcal::parameters_to_calibration<double>(th, 1.0);
  CHECK((back.G - r->calibration.triangular().G).norm() < 1e-13);
  CHECK((back.symmetric().G - r->calibration.G).norm() < 1e-13);
}

TEST_CASE("heading from cal.apply() needs no alignment for a symmetric soft iron", "[frame]") {
  // Issue 13 item 2: N = 1000 tumbles, 0.5 % noise, axis ratios up to 3;
  // heading over tilted attitudes (+-30 deg) against the truth, unaligned.
  magcal::HeadingTestSettings hs;
  std::vector<double> none, aligned, tri, predicted;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const Truth t = symmetric_truth(seed);
    const auto c = tumble(t, 1000, 0.005, 40 + seed);
    const auto r = magcal::fit_method<double>(c.X, Method::automatic);
    REQUIRE(r.ok());
    const Calibration<double> truth = truth_of(c);
    const Calibration<double>& cal = r->calibration;
    none.push_back(magcal::heading_rms_error(cal, truth, hs, HeadingAlignment::none));
    aligned.push_back(magcal::heading_rms_error(cal, truth, hs, HeadingAlignment::rotation));
    tri.push_back(magcal::heading_rms_error(cal.triangular(), truth, hs, HeadingAlignment::none));
    REQUIRE(r->diagnostics);
    predicted.push_back(r->diagnostics->uncertainty.heading_rms_deg);
    INFO("seed " << seed << ": unaligned " << none.back() << ", aligned " << aligned.back()
                 << ", triangular unaligned " << tri.back() << ", predicted " << predicted.back());
    CHECK(none.back() <= 0.3);
    // Within noise of the aligned figure: the frame adds no rotation.
    CHECK(none.back() <= aligned.back() + 0.1);
    // The triangular factor rotates the output by a shape-dependent angle.
    CHECK(tri.back() > 1.0);
  }
  INFO("median unaligned " << median(none) << ", aligned " << median(aligned) << ", triangular "
                           << median(tri) << ", predicted " << median(predicted));
  CHECK(median(none) <= 0.15);
  CHECK(median(tri) > 3.0);
  // The prediction scores draws unaligned too: same order as the actual error.
  CHECK(median(predicted) > 0.4 * median(none));
  CHECK(median(predicted) < 2.5 * median(none));
}

TEST_CASE("the reduced 2-D model returns a symmetric G", "[frame]") {
  magcal_test::Spec s;
  s.coverage = magcal_test::Coverage::plane;
  s.n = 300;
  s.noise = 0.002;
  const auto c = magcal_test::make_case(s);
  const auto r = magcal::fit_reduced_2d<double>(c.X);
  REQUIRE(r.ok());
  CHECK(r->G(0, 1) == r->G(1, 0));
  CHECK(r->G.determinant() > 0);
  CHECK(r->G.trace() > 0);
  // Calibrated in-plane vectors have the horizontal field's norm.
  double worst = 0;
  for (int i = 0; i < c.X.rows(); ++i)
    worst = std::max(worst, std::abs(r->apply(Eigen::Vector3d(c.X.row(i).transpose())).norm() - 1));
  CHECK(worst < 0.02);
}
