// Geometric refinement (Sampson and orthogonal distance, Levenberg-Marquardt),
// auto's orthogonal polish, and the uncertainty the refinement predicts.
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include <magcal/methods/als.hpp>
#include <magcal/methods/auto.hpp>
#include <magcal/methods/li_griffiths.hpp>
#include <magcal/methods/refine.hpp>
#include <magcal/quality/uncertainty.hpp>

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

Calibration<double> upper_truth(const magcal_test::Case& c) {
  return parameters_to_calibration<double>(calibration_parameters(methods_test::truth(c)),
                                           c.field);
}

}  // namespace

namespace {

/// The analytic Jacobian of a residual (sampson_residual, orthogonal_residual)
/// against central differences.
template <class Residual>
void check_jacobian(Residual residual, const Eigen::Vector3d& x, const Vector9<double>& theta,
                    double field, double rel, double abs) {
  Vector9<double> J = Vector9<double>::Zero();
  residual(x, theta, field, &J);
  for (int i = 0; i < 9; ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(theta[i]));
    Vector9<double> p = theta, m = theta;
    p[i] += h;
    m[i] -= h;
    const double fd = (residual(x, p, field, nullptr) - residual(x, m, field, nullptr)) / (2 * h);
    CHECK(J[i] == Approx(fd).epsilon(rel).margin(abs));
  }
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
    check_jacobian(sampson_residual<double>, x, th_f, field, 1e-6, 1e-9);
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
  // +-20 deg of tilt leaves b_z poorly determined (standard error 0.064
  // here): the float cost cannot resolve the valley floor along it, and where
  // float stops depends on the start's last bits (a start perturbed by 1e-6
  // moves it by up to 1e-3; the symmetric start's float Cholesky does the
  // same). Float agrees with double to within 3 % of the standard error.
  const auto ud = calibration_uncertainty(rd.value());
  REQUIRE(ud.determined);
  const Eigen::Vector3d db = rf->calibration.b.cast<double>() - rd->calibration.b;
  CHECK(db.cwiseQuotient(ud.b_std).cwiseAbs().maxCoeff() < 0.03);
  CHECK(db.head<2>().norm() < 2e-4);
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

TEST_CASE("orthogonal residual is the exact distance with an exact Jacobian", "[methods]") {
  // A sphere: the distance is |x - c| - R inside and outside.
  Calibration<double> s;
  s.G = Eigen::Matrix3d::Identity() / 2.0;
  s.b = Eigen::Vector3d(1, 2, 3);
  const Vector9<double> ts = calibration_parameters(s);
  for (const double d : {-1.5, -0.3, 0.01, 0.7, 4.0})
    CHECK(orthogonal_residual<double>(s.b + Eigen::Vector3d(0.6, 0, 0.8) * (2 + d), ts, 1.0) ==
          Approx(d).margin(1e-12));
  // An ellipsoid with semi-axes 1/G_ii: on a principal axis the foot point is
  // the vertex; elsewhere x - r n(p) lands on the surface (p the foot point).
  Calibration<double> e;
  e.G = Eigen::Vector3d(1 / 3.0, 1 / 2.0, 1.0).asDiagonal();
  e.b.setZero();
  const Vector9<double> te = calibration_parameters(e);
  CHECK(orthogonal_residual<double>(Eigen::Vector3d(0, 2.5, 0), te, 1.0) ==
        Approx(0.5).margin(1e-12));
  CHECK(orthogonal_residual<double>(Eigen::Vector3d(0, 0, 0.25), te, 1.0) ==
        Approx(-0.75).margin(1e-12));
  // Against brute force: no surface point is nearer than |r|, and one is as near.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd;
  const auto c = make(Coverage::full, 40, 0.05, 7);
  const Calibration<double> t = upper_truth(c);
  const Vector9<double> th = calibration_parameters(t);
  const Eigen::Matrix3d Gi = t.G.inverse();
  double worst = 0;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3d x = c.X.row(i).transpose();
    const double r = orthogonal_residual<double>(x, th, c.field);
    double nearest = 1e300;
    for (int k = 0; k < 20000; ++k) {
      const Eigen::Vector3d u = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized();
      nearest = std::min(nearest, (t.b + Gi * u * c.field - x).norm());
    }
    CHECK(std::abs(r) <= nearest + 1e-12);
    worst = std::max(worst, nearest - std::abs(r));
    // Sign: positive outside.
    CHECK((r > 0) == ((t.G * (x - t.b)).norm() > c.field));
  }
  CHECK(worst < 0.02 * c.field);  // the random surface points are ~0.03 apart
  // Jacobian against central differences, with a field scale.
  for (int trial = 0; trial < 8; ++trial) {
    Vector9<double> tp = th;
    for (int i = 0; i < 9; ++i) tp[i] += 0.03 * nd(rng);
    const double field = trial % 2 ? 48.5 : 1.0;
    tp.tail<6>() *= field / c.field;
    const Eigen::Vector3d x = c.X.row(trial).transpose();
    check_jacobian(orthogonal_residual<double>, x, tp, field, 1e-5, 1e-8);
  }
}

TEST_CASE("orthogonal refinement removes the Sampson fit's shape bias", "[methods]") {
  // The Sampson minimiser keeps an O(sigma^2) bias in the shape of G^T G; at
  // 5 % noise it is several standard errors over 100 seeds. The orthogonal
  // fit (maximum likelihood for isotropic noise) is unbiased to that order.
  const int seeds = 100;
  Eigen::Matrix<double, 6, 1> mean_s = Eigen::Matrix<double, 6, 1>::Zero(), mean_o = mean_s,
                              sq_s = mean_s;
  RefineSettings ortho;
  ortho.distance = RefineDistance::orthogonal;
  auto shape = [](const Eigen::Matrix3d& H) {
    const Eigen::Matrix3d S = H / H.trace();
    Eigen::Matrix<double, 6, 1> v;
    v << S(0, 0), S(0, 1), S(0, 2), S(1, 1), S(1, 2), S(2, 2);
    return v;
  };
  for (int s = 0; s < seeds; ++s) {
    const auto c = make(Coverage::full, 2000, 0.05, 500 + static_cast<std::uint64_t>(s));
    const auto start = fit_als<double>(c.X);
    REQUIRE(start.ok());
    const auto rs = refine(c.X, start->calibration);
    REQUIRE(rs.ok());
    const auto ro = refine(c.X, rs->calibration, ortho);
    REQUIRE(ro.ok());
    CHECK(ro->converged);
    const Eigen::Matrix<double, 6, 1> t = shape(c.H());
    const Eigen::Matrix<double, 6, 1> es = shape(rs->calibration.H()) - t;
    mean_s += es / seeds;
    sq_s += es.cwiseProduct(es) / seeds;
    mean_o += (shape(ro->calibration.H()) - t) / seeds;
  }
  const Eigen::Matrix<double, 6, 1> se =
      ((sq_s - mean_s.cwiseProduct(mean_s)) / (seeds - 1)).cwiseSqrt();
  INFO("Sampson bias / se: " << mean_s.cwiseQuotient(se).transpose());
  INFO("orthogonal bias / se: " << mean_o.cwiseQuotient(se).transpose());
  CHECK(mean_s.cwiseQuotient(se).cwiseAbs().maxCoeff() > 4);  // the data show the bias
  CHECK(mean_o.cwiseQuotient(se).cwiseAbs().maxCoeff() < 3);
  CHECK(mean_o.norm() < 0.5 * mean_s.norm());
}

TEST_CASE("calibrated residual: the calibrated-frame distance in raw units", "[methods]") {
  // A sphere of radius R: G = I / R, det^(1/3) = 1 / R, r = |x - c| - R.
  Calibration<double> s;
  s.G = Eigen::Matrix3d::Identity() / 2.0;
  s.b = Eigen::Vector3d(1, 2, 3);
  const Vector9<double> ts = calibration_parameters(s);
  for (const double d : {-1.5, 0.01, 4.0})
    CHECK(calibrated_residual<double>(s.b + Eigen::Vector3d(0.6, 0, 0.8) * (2 + d), ts, 1.0) ==
          Approx(d).margin(1e-12));
  // Invariant to the field scale: G and field scaled together.
  const auto c = make(Coverage::full, 20, 0.02, 3);
  const Vector9<double> t0 = calibration_parameters(methods_test::truth(c));
  Vector9<double> t48 = t0;
  t48.tail<6>() *= 48.5;
  const Eigen::Vector3d x0 = c.X.row(0).transpose();
  CHECK(calibrated_residual<double>(x0, t48, 48.5) ==
        Approx(calibrated_residual<double>(x0, t0, 1.0)).epsilon(1e-12));
  // A G with a non-positive diagonal product has no radius: NaN.
  Vector9<double> bad = t0;
  bad[6] = 0;
  CHECK(std::isnan(calibrated_residual<double>(x0, bad, 1.0)));
  std::mt19937_64 rng(23);
  std::normal_distribution<double> nd;
  for (int trial = 0; trial < 8; ++trial) {
    Vector9<double> th = t0;
    for (int i = 0; i < 9; ++i) th[i] += 0.05 * nd(rng);
    const double field = trial % 2 ? 48.5 : 1.0;
    th.tail<6>() *= field;
    const Eigen::Vector3d x = c.X.row(trial).transpose();
    check_jacobian(calibrated_residual<double>, x, th, field, 1e-6, 1e-9);
  }
}

TEST_CASE("for a sphere both noise models give the orthogonal cost", "[methods]") {
  // G = (F / R) I: every normal is radial, |G^T y| / |y| = F / R, and
  // sum (|G (x - c)| - F)^2 (R / F)^2 = sum (|x - c| - R)^2: equally likely.
  const auto c = make(Coverage::full, 50, 0.05, 4);
  Calibration<double> s;
  s.field = 48.5;
  s.G = Eigen::Matrix3d::Identity() * (s.field / 1.3);
  s.b = Eigen::Vector3d(0.4, -0.25, 0.6);
  double ortho = 0;
  for (int i = 0; i < c.X.rows(); ++i) {
    const double d = (c.X.row(i).transpose() - s.b).norm() - 1.3;
    ortho += d * d;
  }
  const auto cmp = compare_noise_frames(c.X, s, s);
  REQUIRE(cmp.ok);
  CHECK(cmp.sensor_cost == Approx(ortho).epsilon(1e-12));
  CHECK(cmp.field_cost == Approx(ortho).epsilon(1e-12));
  CHECK(cmp.log_likelihood_ratio == Approx(0).margin(1e-9));
  // Not finite or not positive: no comparison.
  Calibration<double> bad = s;
  bad.G(1, 1) = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(compare_noise_frames(c.X, s, bad).ok);
  CHECK_FALSE(compare_noise_frames(c.X, bad, s).ok);
}

namespace {

/// A strong distortion (axes 0.6 - 1.5), where the two noise models differ.
Eigen::Matrix3d strong_K() {
  Eigen::Matrix3d K;
  K << 1.5, 0.15, -0.1,  //
      0.0, 0.6, 0.1,     //
      0.05, -0.05, 1.0;
  return K;
}

magcal_test::Case noise_case(bool field_noise, Coverage cov, std::uint64_t seed) {
  magcal_test::Spec sp;
  sp.coverage = cov;
  sp.n = 1000;
  sp.noise = 0.03;
  sp.cap_deg = 90;
  sp.seed = seed;
  sp.field_noise = field_noise;
  return magcal_test::make_case(sp, strong_K());
}

}  // namespace

TEST_CASE("each noise frame's fit wins on its own noise, and auto tells them apart",
          "[methods]") {
  // Sensor noise (m_b = K m + b + w) or field noise (m_b = K (m + w) + b),
  // 3 %, axes 0.6 - 1.5, full sphere and hemisphere, 40 seeds each. The
  // orthogonal fit is maximum likelihood for the first, the calibrated-frame
  // fit for the second: each must have the smaller mean shape and bias error
  // on its own data, and auto's test (compare_noise_frames, Vuong's z above
  // 1.96) must pick the right frame.
  RefineSettings ortho, calib;
  ortho.distance = RefineDistance::orthogonal;
  calib.distance = RefineDistance::calibrated;
  for (const Coverage cov : {Coverage::full, Coverage::cap}) {
    for (const bool field_noise : {false, true}) {
      const int seeds = 40;
      double shape_o = 0, shape_c = 0, bias_o = 0, bias_c = 0;
      int right = 0, compared = 0, profiled_favours_sensor = 0;
      for (int k = 0; k < seeds; ++k) {
        const auto c = noise_case(field_noise, cov, 700 + static_cast<std::uint64_t>(k));
        const auto start = fit_als<double>(c.X);
        REQUIRE(start.ok());
        const auto ro = refine(c.X, start->calibration, ortho);
        const auto rc = refine(c.X, start->calibration, calib);
        REQUIRE(ro.ok());
        REQUIRE(rc.ok());
        CHECK(rc->converged);
        shape_o += shape_error(ro->calibration, c) / seeds;
        shape_c += shape_error(rc->calibration, c) / seeds;
        bias_o += bias_error(ro->calibration, c) / seeds;
        bias_c += bias_error(rc->calibration, c) / seeds;
        // The profiled cost is not a fair comparison (docs/methods.md).
        profiled_favours_sensor += rc->cost > ro->cost;
        const auto a = run_auto<double>(c.X);
        REQUIRE(a.ok());
        if (!a->noise_frames.ok) continue;
        ++compared;
        CHECK((a->noise_frame == NoiseFrame::field) == (a->noise_frames.z > 1.96));
        right += (a->noise_frame == NoiseFrame::field) == field_noise;
      }
      INFO("coverage " << (cov == Coverage::full ? "full" : "hemisphere") << ", "
                       << (field_noise ? "field" : "sensor") << " noise: shape orthogonal "
                       << shape_o << " calibrated " << shape_c << ", bias orthogonal " << bias_o
                       << " calibrated " << bias_c << ", frame right " << right << "/"
                       << compared << ", profiled cost favours sensor " << profiled_favours_sensor);
      CHECK(compared >= seeds - 1);
      CHECK(right >= compared - 1);
      if (field_noise && cov == Coverage::full) CHECK(profiled_favours_sensor >= seeds - 2);
      if (field_noise) {
        CHECK(shape_c < shape_o);
        CHECK(bias_c < bias_o);
      } else {
        CHECK(shape_o < shape_c);
        CHECK(bias_o < bias_c);
      }
    }
  }
}

TEST_CASE("auto's noise-frame choice can be turned off", "[methods]") {
  const auto c = noise_case(true, Coverage::full, 41);
  const auto a = run_auto<double>(c.X);
  REQUIRE(a.ok());
  REQUIRE(a->polished);
  CHECK(a->noise_frame == NoiseFrame::field);
  CHECK(std::string(a->model_reason).find("field") != std::string::npos);
  AutoSettings off;
  off.select_noise_frame = false;
  const auto s = run_auto<double>(c.X, off);
  REQUIRE(s.ok());
  CHECK(s->noise_frame == NoiseFrame::sensor);
  CHECK_FALSE(s->noise_frames.ok);
  // The field-frame report is the calibrated-frame refinement of the
  // orthogonal fit.
  RefineSettings calib;
  calib.distance = RefineDistance::calibrated;
  const auto rc = refine(c.X, s->report.calibration, calib);
  REQUIRE(rc.ok());
  CHECK((rc->calibration.b - a->report.calibration.b).norm() < 1e-8);
  const auto cmp = compare_noise_frames(c.X, s->report.calibration, rc->calibration);
  CHECK(a->noise_frames.z == Approx(cmp.z).epsilon(1e-6));
  CHECK(a->noise_frames.field_cost == Approx(cmp.field_cost).epsilon(1e-9));
  // The orthogonal cost recomputed from the raw samples is refine()'s.
  REQUIRE(s->refined);
  CHECK(cmp.sensor_cost == Approx(s->refined->cost).epsilon(1e-9));
  // float: the same choice and, to float precision, the same calibration.
  // float's refinements agree only to its rounding times the problem's
  // condition, above the default polish gate here (docs/methods.md, "auto"),
  // so the gate is widened as a float user would.
  // (Computed in float from the double samples: the instantiation the test
  // runner shares: magcal::instances.)
  AutoSettings wide;
  wide.polish_agreement = 1e-3;
  const auto af = run_auto<float>(c.X, wide);
  REQUIRE(af.ok());
  REQUIRE(af->polished);
  CHECK(af->noise_frame == NoiseFrame::field);
  CHECK((af->report.calibration.b.cast<double>() - a->report.calibration.b).norm() < 1e-4);
  // A distance refine() does not know is refused with a reason.
  RefineSettings unknown;
  unknown.distance = static_cast<RefineDistance>(9);
  const auto ru = refine(c.X, s->report.calibration, unknown);
  REQUIRE_FALSE(ru.ok());
  CHECK(ru.error().code == ErrorCode::invalid_argument);
}

TEST_CASE("auto polishes on the orthogonal distance only where the starts agree", "[methods]") {
  // Full coverage: one minimum, polished; the result is the orthogonal fit.
  const auto c = make(Coverage::full, 1000, 0.02, 9);
  const auto a = run_auto<double>(c.X);
  REQUIRE(a.ok());
  CHECK(a->polished);
  RefineSettings ortho;
  ortho.distance = RefineDistance::orthogonal;
  const auto ro = refine(c.X, a->report.calibration, ortho);
  REQUIRE(ro.ok());
  CHECK((ro->calibration.b - a->report.calibration.b).norm() < 1e-8);
  AutoSettings off;
  off.orthogonal_polish = false;
  const auto s = run_auto<double>(c.X, off);
  REQUIRE(s.ok());
  CHECK_FALSE(s->polished);
  CHECK((s->report.calibration.b - a->report.calibration.b).norm() > 1e-8);
  // A vehicle that tilts +-5 deg: the starts part along the undetermined
  // directions and the polish is skipped; the report is the Sampson choice.
  int skipped = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const auto v = make(Coverage::vehicle, 200, 0.005, seed, 90, 5);
    const auto p = run_auto<double>(v.X);
    const auto q = run_auto<double>(v.X, off);
    REQUIRE(p.ok());
    REQUIRE(q.ok());
    if (p->polished) continue;
    ++skipped;
    CHECK(p->report.calibration.b == q->report.calibration.b);
    CHECK(p->report.calibration.G == q->report.calibration.G);
  }
  CHECK(skipped >= 3);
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
    double measured = 0, predicted = 0, aligned = 0;
    const int seeds = 12;
    for (int s = 0; s < seeds; ++s) {
      const auto c = make(cov, 1000, 0.01, 300 + static_cast<std::uint64_t>(s), 90);
      const auto start = fit_als<double>(c.X);
      REQUIRE(start.ok());
      const auto r = refine(c.X, start->calibration);
      REQUIRE(r.ok());
      const auto u = calibration_uncertainty(r.value());
      REQUIRE(u.determined);
      // The prediction scores draws of the symmetric G unaligned; so is the
      // measurement, against the symmetric root of the true H (default_K is
      // not symmetric: its own rotation is not observable, Eq. 4).
      const double m = heading_rms_error(r->calibration, methods_test::truth(c).symmetric(),
                                         HeadingTestSettings{}, HeadingAlignment::none);
      aligned += std::pow(heading_rms_error(r->calibration, methods_test::truth(c)), 2);
      measured += m * m;
      predicted += u.heading_rms_deg * u.heading_rms_deg;
      CHECK(u.sigma == Approx(0.01).epsilon(0.1));
    }
    const double ratio = std::sqrt(measured / predicted);
    INFO("coverage " << static_cast<int>(cov) << ": measured / predicted = " << ratio
                     << ", aligned measured / predicted = " << std::sqrt(aligned / predicted));
    CHECK(ratio < 1.5);
    CHECK(ratio > 1 / 1.5);
  }
}
