// The core's properties stamped out for float and double (TEMPLATE_TEST_CASE):
// model, scatter, plane, plane solver and the plane fit. Tolerances come from
// Constants<Scalar>, as in Sophus' per-Scalar suites.
#include <cmath>

#include "catch.hpp"
#include "test_util.hpp"

using magcal_test::Coverage;
using magcal_test::Spec;

namespace {

template <class S>
double tol(double scale) {
  return scale * static_cast<double>(magcal::Constants<S>::eps());
}

/// A full tumble with the default soft iron, no noise, raw units ~1.
magcal_test::Case clean_tumble(int n = 400, std::uint64_t seed = 11) {
  Spec s;
  s.coverage = Coverage::full;
  s.n = n;
  s.noise = 0;
  s.seed = seed;
  return magcal_test::make_case(s);
}

}  // namespace

TEMPLATE_TEST_CASE("core: calibration <-> ellipsoid coefficients round-trip", "[core][model]",
                   float, double) {
  using S = TestType;
  magcal::Calibration<S> c;
  c.G << S(1.3), S(0.1), S(-0.05), S(0), S(0.8), S(0.07), S(0), S(0), S(1.1);
  c.b << S(0.4), S(-0.2), S(0.9);
  c.field = S(2);
  const magcal::Vector10<S> k = magcal::calibration_to_coefficients(c);
  const auto back = magcal::ellipsoid_to_calibration<S>(k, c.field);
  REQUIRE(back.ok());
  // G is determined up to a rotation: compare H = G^T G and b.
  const magcal::Matrix3<S> H = c.G.transpose() * c.G;
  const magcal::Matrix3<S> H2 = back->G.transpose() * back->G;
  CHECK(static_cast<double>((H - H2).norm() / H.norm()) < tol<S>(200));
  CHECK(static_cast<double>((c.b - back->b).norm()) < tol<S>(200));
}

TEMPLATE_TEST_CASE("core: streamed scatter equals the batch scatter", "[core][scatter]", float,
                   double) {
  using S = TestType;
  const auto c = clean_tumble();
  magcal::ScatterAccumulator<S> one, rows;
  for (Eigen::Index r = 0; r < c.X.rows(); ++r)
    one.add(magcal::Vector3<S>(c.X.row(r).transpose().cast<S>()));
  const Eigen::Matrix<S, Eigen::Dynamic, 3> Xs = c.X.cast<S>();
  rows.add_rows(Xs);
  REQUIRE(one.count() == c.X.rows());
  REQUIRE(rows.count() == c.X.rows());
  const auto a = one.conditioned();
  const auto b = rows.conditioned();
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  const double scale = static_cast<double>(a->S.cwiseAbs().maxCoeff());
  CHECK(static_cast<double>((a->S - b->S).cwiseAbs().maxCoeff()) < tol<S>(1e3) * scale);
}

TEMPLATE_TEST_CASE("core: the reduced plane solver agrees with the 10x10 reference (Eq. 21)",
                   "[core][plane_solver]", float, double) {
  using S = TestType;
  Spec s;
  s.noise = 0.01;
  s.n = 600;
  const auto c = magcal_test::make_case(s);
  const auto cs = magcal::condition_samples<S>(c.X);
  REQUIRE(cs.ok());
  const auto solver = magcal::PlaneSolver<S>::create(cs.value());
  REQUIRE(solver.ok());
  const magcal::Plane<S> planes[] = {magcal::Plane<S>(0, 0, 1), magcal::Plane<S>(S(0.3), S(-0.5), S(0.8)),
                                     magcal::Plane<S>(S(0.9), S(0.1), S(-0.2))};
  for (const auto& p : planes) {
    const auto fast = solver->solve(p);
    const auto ref = magcal::solve_plane_reference(cs.value(), p);
    REQUIRE(fast.ok());
    REQUIRE(ref.ok());
    CHECK(static_cast<double>(std::abs(fast->lambda - ref->lambda) / ref->lambda) < tol<S>(1e4));
  }
}

TEMPLATE_TEST_CASE("core: fit_plane recovers a known ellipsoid", "[core][paper_fit]", float,
                   double) {
  using S = TestType;
  const auto c = clean_tumble(500, 5);
  const auto fit = magcal::fit_plane<S>(c.X, magcal::Plane<S>(0, 0, 1));
  REQUIRE(fit.ok());
  const Eigen::Matrix3d H = c.H();
  const Eigen::Matrix3d G = fit->calibration.G.template cast<double>();
  const Eigen::Matrix3d H2 = G.transpose() * G;
  const double limit = std::is_same<S, float>::value ? 1e-4 : 1e-9;
  CHECK((H - H2).norm() / H.norm() < limit);
  CHECK((fit->calibration.b.template cast<double>() - c.b).norm() < limit);
  CHECK(static_cast<double>(fit->norm.spread()) < limit);
}

TEMPLATE_TEST_CASE("core: a plane's branch follows Eq. 20 and its constraint is Eq. 14",
                   "[core][plane]", float, double) {
  using S = TestType;
  CHECK(magcal::Plane<S>(S(0.1), S(0.2), S(0.9)).branch() == magcal::Branch::z);
  CHECK(magcal::Plane<S>(S(0.1), S(-0.9), S(0.2)).branch() == magcal::Branch::y);
  CHECK(magcal::Plane<S>(S(-0.9), S(0.1), S(0.2)).branch() == magcal::Branch::x);
  // Ties go to the later axis (z over y over x).
  CHECK(magcal::Plane<S>(S(1), S(1), S(1)).branch() == magcal::Branch::z);
  // k^T M k = 4AB - C^2 for the section conic of an ellipsoid in the plane.
  const magcal::Plane<S> p(S(0.2), S(-0.3), S(0.9));
  const magcal::Matrix10<S> M = magcal::constraint_matrix(p);
  CHECK(static_cast<double>((M - M.transpose()).cwiseAbs().maxCoeff()) == 0.0);
  magcal::Vector10<S> k = magcal::Vector10<S>::Zero();
  k.template head<3>().setOnes();  // a sphere: x^2 + y^2 + z^2 + l = 0
  k[9] = S(-1);
  CHECK(static_cast<double>(k.dot(M * k)) > 0);
}
