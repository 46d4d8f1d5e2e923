// The plane-constrained fit of Eq. 21: 10x10 reference path vs reduced 3x3
// fast path, invariances of the plane, and recovery of known ellipsoids.
#include "catch.hpp"
#include "test_util.hpp"

using magcal::ConditionedScatter;
using magcal::FitSettings;
using magcal::Plane;
using magcal::PlanePath;
using magcal::PlaneSolver;
using magcal_test::Coverage;
using magcal_test::rel;
using magcal_test::rel_up_to_sign;
using magcal_test::solver_lambda;
using magcal_test::solver_solve;

namespace {

magcal_test::Case make(Coverage cov, double noise, int n, std::uint64_t seed = 1,
                       double field = 1.0) {
  magcal_test::Spec s;
  s.coverage = cov;
  s.noise = noise;
  s.n = n;
  s.seed = seed;
  s.field = field;
  return magcal_test::make_case(s);
}

const char* name(Coverage c) {
  switch (c) {
    case Coverage::full: return "full";
    case Coverage::cap: return "cap";
    case Coverage::vehicle: return "vehicle";
    case Coverage::plane: return "plane";
  }
  return "?";
}

}  // namespace

TEST_CASE("reference and fast paths agree on lambda and k for random planes",
          "[plane_fit]") {
  std::mt19937_64 rng(17);
  for (const Coverage cov : {Coverage::full, Coverage::cap, Coverage::vehicle}) {
    for (const double noise : {0.005, 0.01, 0.02}) {
      const auto c = make(cov, noise, 1500, 3);
      const auto cs = magcal::condition_samples<double>(c.X);
      REQUIRE(cs.ok());
      const auto solver = PlaneSolver<double>::create(cs.value());
      REQUIRE(solver.ok());
      int branches[3] = {0, 0, 0};
      for (int t = 0; t < 45; ++t) {
        const Plane<double> plane(magcal_test::normal_on_branch(rng, t % 3));
        ++branches[static_cast<int>(plane.branch())];
        const auto ref = magcal::solve_plane_reference(cs.value(), plane);
        const auto fast = solver_solve(*solver, plane);
        INFO(name(cov) << " noise " << noise << " normal " << plane.normal.transpose());
        REQUIRE(ref.ok());
        REQUIRE(fast.ok());
        CHECK(rel(fast->lambda, ref->lambda) < 1e-9);
        CHECK(rel(solver_lambda(*solver, plane.normal), ref->lambda) < 1e-9);
        CHECK(rel_up_to_sign(fast->k, ref->k) < 1e-9);
        // Both satisfy the constraint k^T M k = 1 and lambda = k^T J^T J k.
        const auto M = magcal::constraint_matrix(plane);
        CHECK(std::abs(fast->k.dot(M * fast->k) - 1) < 1e-9);
        CHECK(std::abs(ref->k.dot(M * ref->k) - 1) < 1e-9);
        CHECK(rel(fast->k.dot(cs->S * fast->k), fast->lambda) < 1e-9);
        // And it is the minimiser: a feasible perturbation of k is worse.
        magcal::Vector10<double> kp = fast->k + 1e-3 * magcal::Vector10<double>::Random();
        kp /= std::sqrt(kp.dot(M * kp));
        CHECK(kp.dot(cs->S * kp) >= fast->lambda);
      }
      CHECK(branches[0] == 15);
      CHECK(branches[1] == 15);
      CHECK(branches[2] == 15);
    }
  }
}

TEST_CASE("lambda_batch: a plane's result does not depend on its neighbours", "[plane_fit]") {
  // Hyperboloid samples: about half of all planes give no real ellipsoid,
  // so the ellipsoid test is exercised both ways.
  const Eigen::MatrixXd X = magcal_test::hyperboloid_samples();
  const auto cs = magcal::condition_samples<double>(X);
  REQUIRE(cs.ok());
  const auto solver = PlaneSolver<double>::create(cs.value());
  REQUIRE(solver.ok());
  // 601 normals (more than one 256-plane chunk, not a multiple of the SIMD
  // block), all branches, with invalid ones interspersed.
  std::mt19937_64 rng(22);
  std::vector<Eigen::Vector3d> n;
  for (int i = 0; i < 601; ++i) {
    if (i % 97 == 5) {
      n.push_back(Eigen::Vector3d::Zero());
    } else if (i % 101 == 7) {
      n.push_back(Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 1, 0));
    } else {
      n.push_back(magcal_test::normal_on_branch(rng, (i * 7) % 3));
    }
  }
  const int N = static_cast<int>(n.size());
  std::vector<double> lam(n.size()), lam_rev(n.size());
  bool valid[601], valid_rev[601];
  magcal_test::solver_lambda_batch(*solver, n.data(), lam.data(), N, valid);
  std::vector<Eigen::Vector3d> rev(n.rbegin(), n.rend());
  magcal_test::solver_lambda_batch(*solver, rev.data(), lam_rev.data(), N, valid_rev);
  std::vector<double> lam_novalid(n.size());
  magcal_test::solver_lambda_batch(*solver, n.data(), lam_novalid.data(), N, nullptr);
  int admissible = 0, refused = 0, invalid = 0;
  for (int i = 0; i < N; ++i) {
    const int j = N - 1 - i;
    INFO("plane " << i << " normal " << n[i].transpose());
    if (!Plane<double>(n[i]).valid()) {
      ++invalid;
      CHECK(std::isnan(lam[i]));
      CHECK_FALSE(valid[i]);
      CHECK_FALSE(magcal_test::solver_admissible(*solver, n[i]));
      continue;
    }
    // Bit for bit: alone, reversed, with or without the ellipsoid test.
    CHECK(lam[i] == solver_lambda(*solver, n[i]));
    CHECK(lam[i] == lam_rev[j]);
    CHECK(lam[i] == lam_novalid[i]);
    CHECK(valid[i] == valid_rev[j]);
    CHECK(valid[i] == magcal_test::solver_admissible(*solver, n[i]));
    // The kernel agrees with the full solution and with the ellipsoid test on its k.
    const auto sol = solver_solve(*solver, Plane<double>(n[i]));
    REQUIRE(sol.ok());
    CHECK(rel(lam[i], sol->lambda) < 1e-9);
    const bool real = magcal::is_real_ellipsoid<double>(sol->k);
    CHECK(valid[i] == real);
    CHECK(real == magcal::ellipsoid_to_calibration<double>(sol->k).ok());
    (valid[i] ? admissible : refused)++;
  }
  CHECK(invalid == 13);
  // Both kinds occur, so the ellipsoid test is exercised both ways.
  CHECK(admissible > 100);
  CHECK(refused > 100);
}

TEST_CASE("fit_plane: reference and fast path give the same calibration", "[plane_fit]") {
  const auto c = make(Coverage::full, 0.01, 2000, 5);
  FitSettings ref;
  ref.path = PlanePath::reference;
  for (const Plane<double>& p : {Plane<double>(0, 0, 1), Plane<double>(1, 0.2, 0.3),
                                 Plane<double>(-0.2, 0.9, 0.4)}) {
    const auto a = magcal::fit_plane<double>(c.X, p);
    const auto b = magcal::fit_plane<double>(c.X, p, ref);
    REQUIRE(a.ok());
    REQUIRE(b.ok());
    CHECK(rel(a->calibration.b, b->calibration.b) < 1e-9);
    CHECK(rel(a->calibration.G, b->calibration.G) < 1e-9);
    CHECK(rel(a->lambda, b->lambda) < 1e-9);
    CHECK(rel_up_to_sign(a->k, b->k) < 1e-9);
  }
}

TEST_CASE("lambda depends on the direction of the normal only, -n is the same plane",
          "[plane_fit]") {
  const auto c = make(Coverage::cap, 0.01, 1000, 7);
  const auto cs = magcal::condition_samples<double>(c.X);
  REQUIRE(cs.ok());
  const auto solver = PlaneSolver<double>::create(cs.value());
  REQUIRE(solver.ok());
  std::mt19937_64 rng(8);
  for (int t = 0; t < 30; ++t) {
    const Eigen::Vector3d n = magcal_test::normal_on_branch(rng, t % 3);
    const double l0 = solver_lambda(*solver, n);
    const auto s0 = solver_solve(*solver, Plane<double>(n));
    REQUIRE(s0.ok());
    CHECK(solver_lambda(*solver, Eigen::Vector3d(-n)) == l0);  // same slopes, bit for bit
    for (const double scale : {1e-3, 0.37, 7.0, -2.5, 1e4}) {
      const Eigen::Vector3d m = scale * n;
      CHECK(rel(solver_lambda(*solver, m), l0) < 1e-12);
      const auto s = solver_solve(*solver, Plane<double>(m));
      REQUIRE(s.ok());
      CHECK(rel_up_to_sign(s->k, s0->k) < 1e-12);
    }
  }
  // An invalid normal is refused, not answered.
  CHECK(std::isnan(solver_lambda(*solver, Eigen::Vector3d::Zero())));
  CHECK(std::isnan(solver_lambda(*solver, Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 0, 1))));
  CHECK(solver_solve(*solver, Plane<double>(0, 0, 0)).code() == magcal::ErrorCode::invalid_argument);
  CHECK(magcal::solve_plane_reference(cs.value(), Plane<double>(0, 0, 0)).code() ==
        magcal::ErrorCode::invalid_argument);
}

TEST_CASE("lambda and k are continuous across branch boundaries", "[plane_fit]") {
  // For a unit normal n, lambda(n) = lambda_unit(n) * max|n_i|^2, where
  // lambda_unit is lambda under the branch-free constraint 4 n^T adj(H) n = 1
  // (plane.hpp identity). lambda_unit is smooth in n; a wrong x- or y-branch
  // formula would make it jump where the branch changes.
  for (const Coverage cov : {Coverage::full, Coverage::vehicle}) {
    const auto c = make(cov, 0.01, 1500, 9);
    const auto cs = magcal::condition_samples<double>(c.X);
    REQUIRE(cs.ok());
    const auto solver = PlaneSolver<double>::create(cs.value());
    REQUIRE(solver.ok());
    struct Boundary {
      Eigen::Vector3d n0;
      int axis;  // perturbed component: crosses the tie
    };
    const Boundary cases[] = {
        {{1.0, 1.0, 0.3}, 0},   {{1.0, -1.0, 0.5}, 1}, {{0.2, 1.0, 1.0}, 1},
        {{0.4, 1.0, -1.0}, 2},  {{1.0, 0.6, 1.0}, 0},  {{-1.0, 0.2, 1.0}, 2},
        {{1.0, 1.0, 1.0}, 0},   {{1.0, -1.0, 1.0}, 1}, {{-1.0, 1.0, 1.0}, 2},
    };
    const double delta = 1e-7;
    for (const Boundary& bc : cases) {
      Eigen::Vector3d np = bc.n0, nm = bc.n0;
      np[bc.axis] *= 1 + delta;  // this component now dominates
      nm[bc.axis] *= 1 - delta;  // now another one does
      const Plane<double> pp(np), pm(nm), p0(bc.n0);
      INFO(name(cov) << " boundary " << bc.n0.transpose());
      REQUIRE(pp.branch() != pm.branch());
      auto unit_lambda = [&](const Eigen::Vector3d& n) {
        const Eigen::Vector3d u = n.normalized();
        return solver_lambda(*solver, n) / u.cwiseAbs2().maxCoeff();
      };
      const double lp = unit_lambda(np), lm = unit_lambda(nm), l0 = unit_lambda(bc.n0);
      CHECK(rel(lp, l0) < 1e-5);
      CHECK(rel(lm, l0) < 1e-5);
      // lambda itself (scale invariant) is continuous too.
      CHECK(rel(solver_lambda(*solver, np), solver_lambda(*solver, nm)) < 1e-5);
      const auto sp = solver_solve(*solver, pp), sm = solver_solve(*solver, pm);
      REQUIRE(sp.ok());
      REQUIRE(sm.ok());
      CHECK(rel_up_to_sign(sp->k.normalized(), sm->k.normalized()) < 1e-5);
      // Away from the boundary lambda_unit does change (the test can see it).
      Eigen::Vector3d nf = bc.n0;
      nf[bc.axis] *= 1.3;
      CHECK(rel(unit_lambda(nf), l0) > 1e-4);
    }
  }
}

TEST_CASE("permuting the axes of the data permutes the solution (x/y branches = z-branch)",
          "[plane_fit]") {
  const auto c = make(Coverage::full, 0.01, 1500, 10);
  // x' = P x with P cyclic: (x, y, z) -> (y, z, x).
  Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
  P(0, 1) = P(1, 2) = P(2, 0) = 1;
  const Eigen::MatrixXd Xp = c.X * P.transpose();
  const auto cs = magcal::condition_samples<double>(c.X);
  const auto csp = magcal::condition_samples<double>(Xp);
  REQUIRE(cs.ok());
  REQUIRE(csp.ok());
  const auto s = PlaneSolver<double>::create(cs.value());
  const auto sp = PlaneSolver<double>::create(csp.value());
  REQUIRE(s.ok());
  REQUIRE(sp.ok());
  std::mt19937_64 rng(11);
  for (int t = 0; t < 30; ++t) {
    const Eigen::Vector3d n = magcal_test::normal_on_branch(rng, t % 3);
    const Eigen::Vector3d np = P * n;  // the same plane in permuted coordinates
    REQUIRE(static_cast<int>(Plane<double>(np).branch()) != static_cast<int>(Plane<double>(n).branch()));
    CHECK(rel(solver_lambda(*sp, np), solver_lambda(*s, n)) < 1e-10);
    const auto f = magcal::fit_plane(cs.value(), Plane<double>(n));
    const auto fp = magcal::fit_plane(csp.value(), Plane<double>(np));
    REQUIRE(f.ok());
    REQUIRE(fp.ok());
    CHECK(rel(fp->calibration.b, Eigen::Vector3d(P * f->calibration.b)) < 1e-10);
    CHECK(rel(fp->calibration.H(), Eigen::Matrix3d(P * f->calibration.H() * P.transpose())) < 1e-10);
  }
}

TEST_CASE("exact recovery of b and H = G^T G on noise-free data", "[plane_fit]") {
  // G = chol(H) equals K^-1 only up to a rotation, so H and b are compared.
  std::mt19937_64 rng(12);
  for (const Coverage cov : {Coverage::full, Coverage::cap}) {
    for (const double field : {1.0, 48.5}) {
      const auto c = make(cov, 0.0, 500, 13, field);
      FitSettings opt;
      opt.field = field;
      FitSettings ref = opt;
      ref.path = PlanePath::reference;
      std::vector<Plane<double>> planes = {Plane<double>(0, 0, 1), Plane<double>(1, 0.2, -0.3),
                                           Plane<double>(0.1, -1, 0.5), Plane<double>(1, 1, 1)};
      for (int t = 0; t < 6; ++t) planes.emplace_back(magcal_test::normal_on_branch(rng, t % 3));
      for (const Plane<double>& p : planes) {
        for (const FitSettings& o : {opt, ref}) {
          const auto f = magcal::fit_plane<double>(c.X, p, o);
          INFO(name(cov) << " field " << field << " path " << static_cast<int>(o.path)
                         << " normal " << p.normal.transpose());
          REQUIRE(f.ok());
          CHECK((f->calibration.b - c.b).norm() < 1e-8 * field);
          CHECK((f->calibration.H() - c.H()).norm() < 1e-8);
          CHECK(f->norm.spread() < 1e-8);
          CHECK(std::abs(f->norm.mean - 1) < 1e-8);
          // Residuals vanish: lambda (units^4) is zero up to rounding (1 % noise
          // would give ~1e-4 N field^4).
          CHECK(std::abs(f->lambda) < 1e-12 * c.X.rows() * std::pow(field, 4));
          // Every sample calibrates to the field strength.
          Eigen::MatrixXd Y(c.X.rows(), 3);
          f->calibration.apply(c.X, Y);
          CHECK((Y.rowwise().norm().array() - field).abs().maxCoeff() < 1e-8 * field);
        }
      }
    }
  }
}

TEST_CASE("noisy recovery: errors in b and H scale with noise / sqrt(N)", "[plane_fit][ga]") {
  // Tolerances. With isotropic noise sigma (fraction of the field) on a
  // full sphere, the centre has Fisher information N / (3 sigma^2) per
  // axis, so each component of b errs by ~ sqrt(3) |K| sigma / sqrt(N) and
  // ||db|| by ~ 3.3 u with u = sigma / sqrt(N) (a 30-seed Monte Carlo of this
  // K gives rms 3.0 u, max 5.8 u): tolerance 12 u. H = G^T G (9 entries,
  // Frobenius) has a Monte-Carlo rms of 12-14 u, and algebraic fits carry an
  // O(sigma^2) bias (measured 15 sigma^2): tolerance 42 u + 30 sigma^2.
  int run = 0;
  for (const double noise : {0.005, 0.01, 0.02}) {
    for (const int n : {1000, 5000}) {
      const auto c = make(Coverage::full, noise, n, 100 + static_cast<std::uint64_t>(run++));
      const double u = noise / std::sqrt(static_cast<double>(n));
      const double tol_b = 12 * u, tol_H = 42 * u + 30 * noise * noise;
      const auto fp = magcal::fit_plane<double>(c.X, Plane<double>(0.2, -0.3, 1.0));
      const auto fx = magcal::fit_plane<double>(c.X, Plane<double>(1.0, 0.5, 0.2));
      const auto fg = magcal::fit_ga<double>(c.X, magcal_test::small_ga(static_cast<std::uint64_t>(run)));
      REQUIRE(fp.ok());
      REQUIRE(fx.ok());
      REQUIRE(fg.ok());
      for (const auto* f : {&fp.value(), &fx.value(), &fg.value()}) {
        INFO("noise " << noise << " N " << n << " plane " << f->plane.normal.transpose());
        CHECK((f->calibration.b - c.b).norm() < tol_b);
        CHECK((f->calibration.H() - c.H()).norm() < tol_H);
        // The calibrated norm spreads like the noise (radial part sigma).
        CHECK(f->norm.spread() < 1.5 * noise);
        CHECK(f->norm.spread() > 0.5 * noise);
      }
    }
  }
}
