// magcal: geometric refinement of a calibration by Levenberg-Marquardt on
// the Sampson distance, the exact orthogonal distance or the calibrated-frame
// distance. docs/methods.md, "refine".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "magcal/detail/jacobi.hpp"
#include "magcal/detail/method_common.hpp"
#include "magcal/fit.hpp"
#include "magcal/model.hpp"
#include "magcal/result.hpp"

namespace magcal {


/// The 9 parameters of a calibration as the refinement sees them:
/// theta = [b_x b_y b_z G00 G01 G02 G11 G12 G22] (G upper triangular).
/// A G that is not upper triangular is first replaced by chol(G^T G), which
/// calibrates identically up to a rotation.
template <class Scalar>
Vector9<Scalar> calibration_parameters(const Calibration<Scalar>& c) {
  Matrix3<Scalar> U = c.G;
  if (U(1, 0) != 0 || U(2, 0) != 0 || U(2, 1) != 0) {
    Eigen::LLT<Matrix3<Scalar>> llt(Matrix3<Scalar>(c.G.transpose() * c.G));
    U = llt.matrixU();
  }
  Vector9<Scalar> t;
  t << c.b, U(0, 0), U(0, 1), U(0, 2), U(1, 1), U(1, 2), U(2, 2);
  return t;
}

/// Inverse of calibration_parameters.
template <class Scalar>
Calibration<Scalar> parameters_to_calibration(const Vector9<Scalar>& t, Scalar field) {
  Calibration<Scalar> c;
  c.b = t.template head<3>();
  c.G << t[3], t[4], t[5],  //
      0, t[6], t[7],        //
      0, 0, t[8];
  c.field = field;
  return c;
}

namespace detail {

/// G v and G^T v for the upper-triangular G of theta (calibration_parameters
/// order: theta[3..8] = G00 G01 G02 G11 G12 G22), without forming G.
template <class Scalar>
Vector3<Scalar> upper_times(const Vector9<Scalar>& t, const Vector3<Scalar>& v) {
  return Vector3<Scalar>(t[3] * v[0] + t[4] * v[1] + t[5] * v[2], t[6] * v[1] + t[7] * v[2],
                         t[8] * v[2]);
}
template <class Scalar>
Vector3<Scalar> upper_transpose_times(const Vector9<Scalar>& t, const Vector3<Scalar>& v) {
  return Vector3<Scalar>(t[3] * v[0], t[4] * v[0] + t[6] * v[1],
                         t[5] * v[0] + t[7] * v[1] + t[8] * v[2]);
}
/// Row p and column q of G for theta[3 + m], m = 0..5.
inline constexpr int kUpperRow[6] = {0, 0, 0, 1, 1, 2};
inline constexpr int kUpperCol[6] = {0, 1, 2, 1, 2, 2};

}  // namespace detail

/// Sampson distance of a sample x to the ellipsoid ||G (x - b)|| = field, in
/// the units of x: the algebraic residual u = ||G (x - b)||^2 - field^2
/// divided by the norm of its gradient in x, 2 ||G^T G (x - b)||. This is the
/// first-order geometric distance (Sampson 1982; Taubin 1991), so its sum of
/// squares weighs every sample by the same raw sensor noise whatever the
/// shape of G; the simpler ||G (x - b)|| - field instead measures the error
/// in calibrated units, which on partial coverage rewards shrinking G along
/// the poorly covered axis and biases b. With `jac`, also the analytic
/// gradient with respect to theta (calibration_parameters order):
///   y = G d, d = x - b, g = G^T y, w = G g, r = u / (2 |g|),
///   dr/db    = -g / |g| + u G^T w / (2 |g|^3),
///   dr/dG_pq = y_p d_q / |g| - u (g_q y_p + w_p d_q) / (2 |g|^3).
template <class Scalar>
Scalar sampson_residual(const Vector3<Scalar>& x, const Vector9<Scalar>& theta, Scalar field,
                        Vector9<Scalar>* jac = nullptr) {
  const Vector3<Scalar> d = x - theta.template head<3>();
  const Vector3<Scalar> y = detail::upper_times(theta, d);
  const Vector3<Scalar> g = detail::upper_transpose_times(theta, y);
  const Scalar u = y.squaredNorm() - field * field;
  Scalar ng2 = g.squaredNorm();
  const Scalar floor = Constants<Scalar>::eps() * field * field * field * field;
  if (!(ng2 > floor)) ng2 = floor;  // x at the centre: no direction, clamp
  const Scalar ng = std::sqrt(ng2);
  const Scalar r = u / (2 * ng);
  if (jac) {
    const Vector3<Scalar> w = detail::upper_times(theta, g);
    const Scalar a = Scalar(1) / ng;
    const Scalar c = u / (2 * ng2 * ng);
    jac->template head<3>() = -a * g + c * detail::upper_transpose_times(theta, w);
    for (int m = 0; m < 6; ++m) {
      const int p = detail::kUpperRow[m], q = detail::kUpperCol[m];
      (*jac)[3 + m] = a * y[p] * d[q] - c * (g[q] * y[p] + w[p] * d[q]);
    }
  }
  return r;
}

namespace detail {

/// The principal frame of the ellipsoid ||G (x - b)|| = 1: G^T G = V diag(lam) V^T,
/// lam ascending. ok is false when G^T G is not positive definite.
template <class Scalar>
struct EllipsoidFrame {
  Matrix3<Scalar> V = Matrix3<Scalar>::Identity();
  Vector3<Scalar> lam = Vector3<Scalar>::Zero();
  bool ok = false;
};

template <class Scalar>
EllipsoidFrame<Scalar> ellipsoid_frame(const Vector9<Scalar>& theta) {
  Matrix3<Scalar> G;
  G << theta[3], theta[4], theta[5], 0, theta[6], theta[7], 0, 0, theta[8];
  EllipsoidFrame<Scalar> f;
  f.ok = jacobi_eigen<Scalar, 3>(Matrix3<Scalar>(G.transpose() * G), f.lam, &f.V) >= 0 &&
         f.lam[0] > 0 && std::isfinite(f.lam[2]);
  return f;
}

/// orthogonal_residual for the unit-field ellipsoid of theta with its frame.
template <class Scalar>
Scalar orthogonal_residual_in(const Vector3<Scalar>& x, const Vector9<Scalar>& theta,
                              const EllipsoidFrame<Scalar>& f, Vector9<Scalar>* jac) {
  const Vector3<Scalar> d = x - theta.template head<3>();
  const Vector3<Scalar> z = f.V.transpose() * d;
  const Vector3<Scalar> lz = f.lam.cwiseProduct(z);  // gradient / 2 at x, principal axes
  const Scalar F = z.dot(lz) - 1;
  const Scalar s2 = lz.squaredNorm();
  const Scalar eps = Constants<Scalar>::eps();
  // At the centre no direction is defined: the Sampson residual clamps there.
  if (!(s2 > eps)) return sampson_residual<Scalar>(x, theta, Scalar(1), jac);
  // Foot point p - b = V diag(1 / (1 + mu lam)) z with
  //   phi(mu) = sum lam_i z_i^2 / (1 + mu lam_i)^2 - 1 = 0,  mu > -1 / lam_max.
  // phi is convex and decreasing there, so Newton from the left converges
  // monotonically; a step past the pole is halved towards it instead.
  const Scalar lo = -Scalar(1) / f.lam[2];
  Scalar mu = F / (2 * s2);  // one Newton step from mu = 0 (the Sampson point)
  if (!(mu > lo)) mu = lo / 2;
  for (int it = 0; it < 60; ++it) {
    Scalar phi = -1, dphi = 0;
    for (int i = 0; i < 3; ++i) {
      const Scalar qi = Scalar(1) / (1 + mu * f.lam[i]);
      const Scalar t = lz[i] * z[i] * qi * qi;  // lam z^2 / q^2
      phi += t;
      dphi -= 2 * t * f.lam[i] * qi;
    }
    if (!(dphi < 0)) break;
    Scalar next = mu - phi / dphi;
    if (!(next > lo)) next = (mu + lo) / 2;
    const Scalar step = next - mu;
    mu = next;
    if (std::abs(step) <= 8 * eps * (std::abs(mu) - lo)) break;
  }
  Vector3<Scalar> pz = Vector3<Scalar>::Zero();  // foot point - b, principal axes
  Vector3<Scalar> e = Vector3<Scalar>::Zero();   // x - foot point, principal axes
  for (int i = 0; i < 3; ++i) {
    const Scalar qi = Scalar(1) / (1 + mu * f.lam[i]);
    pz[i] = z[i] * qi;
    e[i] = mu * lz[i] * qi;
  }
  const Scalar dist = e.norm();
  const Scalar r = mu < 0 ? -dist : dist;
  if (!std::isfinite(r)) return sampson_residual<Scalar>(x, theta, Scalar(1), jac);
  if (jac) {
    // dr/dtheta = (dF/dtheta at the foot point) / |grad F at the foot point|,
    // F = ||G (p - b)||^2 - 1 (the foot point's own motion is second order).
    const Vector3<Scalar> pb = f.V * pz;
    const Vector3<Scalar> y = upper_times(theta, pb);
    const Vector3<Scalar> g = upper_transpose_times(theta, y);
    Scalar ng = g.norm();
    if (!(ng > eps)) ng = eps;
    const Scalar a = Scalar(1) / ng;
    jac->template head<3>() = -a * g;
    for (int m = 0; m < 6; ++m) (*jac)[3 + m] = a * y[kUpperRow[m]] * pb[kUpperCol[m]];
  }
  return r;
}

}  // namespace detail

/// Orthogonal (Euclidean) distance of a sample x to the ellipsoid
/// ||G (x - b)|| = field, in the units of x, positive outside: the distance
/// to the nearest point of the surface (the foot point, found by a
/// safeguarded Newton iteration on its Lagrange multiplier in the principal
/// frame of G^T G). Minimising its sum of squares is maximum likelihood for
/// isotropic Gaussian sensor noise; the Sampson distance (sampson_residual)
/// is its first-order approximation, whose minimiser keeps an O(sigma^2)
/// bias in the shape (docs/methods.md, "refine"). With `jac`, the exact
/// gradient with respect to theta: with p the foot point, y = G (p - b) and
/// g = G^T y, dr/db = -g / |g| and dr/dG_pq = y_p (p - b)_q / |g|. Samples at
/// the centre, where no foot point is defined, get the Sampson residual.
/// Costs a 3 x 3 eigen-decomposition per call; refine() computes it once per
/// pass.
template <class Scalar>
Scalar orthogonal_residual(const Vector3<Scalar>& x, const Vector9<Scalar>& theta, Scalar field,
                           Vector9<Scalar>* jac = nullptr) {
  Vector9<Scalar> t = theta;
  t.template tail<6>() /= field;
  const auto f = detail::ellipsoid_frame<Scalar>(t);
  if (!f.ok) return std::numeric_limits<Scalar>::quiet_NaN();
  const Scalar r = detail::orthogonal_residual_in<Scalar>(x, t, f, jac);
  if (jac) jac->template tail<6>() /= field;
  return r;
}

/// Distance of a sample x to the ellipsoid ||G (x - b)|| = field measured in
/// the calibrated frame and scaled back to the units of x by the mean radius
/// field / cbrt(det G):
///   r = (||G (x - b)|| - field) / cbrt(det G).
/// ||G (x - b)|| - field is the exact distance of the calibrated sample to the
/// sphere of radius field. Minimising the sum of r^2 is maximum likelihood
/// (profiled over the true points and the noise variance) when the noise is
/// isotropic in the calibrated frame, x = K (m + w) + b (field
/// disturbances, nonlinearity: errors of the field, not of the sensor): the
/// density of x carries the Jacobian |det G| of x -> G (x - b), which leaves
/// sum (||G (x - b)|| - field)^2 / |det G|^(2/3) = sum r^2. That factor is
/// what keeps the fit from shrinking G along a poorly covered axis, which the
/// bare ||G (x - b)|| - field rewards (docs/methods.md, "Noise frame"). To
/// compare this model with the sensor-noise one use compare_noise_frames,
/// not this cost. With `jac`, the gradient with respect to theta
/// (calibration_parameters order): with y = G (x - b), n = |y|,
/// rho = 1 / cbrt(G00 G11 G22),
///   dr/db = -rho G^T y / n,  dr/dG_pq = rho y_p (x - b)_q / n - [p = q] r / (3 G_pp).
/// Samples at the centre (n = 0) get the gradient of the b-independent part.
/// NaN when G00 G11 G22 <= 0.
template <class Scalar>
Scalar calibrated_residual(const Vector3<Scalar>& x, const Vector9<Scalar>& theta, Scalar field,
                           Vector9<Scalar>* jac = nullptr) {
  const Scalar det = theta[3] * theta[6] * theta[8];
  if (!(det > 0)) return std::numeric_limits<Scalar>::quiet_NaN();
  const Scalar rho = Scalar(1) / std::cbrt(det);
  const Vector3<Scalar> d = x - theta.template head<3>();
  const Vector3<Scalar> y = detail::upper_times(theta, d);
  const Scalar n = y.norm();
  const Scalar r = (n - field) * rho;
  if (jac) {
    const Scalar a = n > 0 ? rho / n : Scalar(0);
    jac->template head<3>() = -a * detail::upper_transpose_times(theta, y);
    for (int m = 0; m < 6; ++m)
      (*jac)[3 + m] = a * y[detail::kUpperRow[m]] * d[detail::kUpperCol[m]];
    (*jac)[3] -= r / (3 * theta[3]);  // d log det / d G_pp = 1 / G_pp
    (*jac)[6] -= r / (3 * theta[6]);
    (*jac)[8] -= r / (3 * theta[8]);
  }
  return r;
}

/// What compare_noise_frames found: the likelihoods of the samples under
/// noise in the sensor and under noise in the field, each at its own fit.
template <class Scalar>
struct NoiseFrameComparison {
  /// Sum of squared orthogonal distances to the sensor-noise fit, input units^2.
  Scalar sensor_cost = 0;
  /// sum_i d_i^2 / g^2 for the field-noise fit: d_i = ||G (x_i - b)|| - field,
  /// g the geometric mean of |G^T y_i| / |y_i|, y_i = G (x_i - b); input units^2.
  Scalar field_cost = 0;
  /// log L_field - log L_sensor = N / 2 log(sensor_cost / field_cost).
  Scalar log_likelihood_ratio = 0;
  /// Vuong's statistic: the log likelihood ratio over sqrt(N) times the
  /// standard deviation of its per-sample terms; about N(0, 1) when the two
  /// models fit equally well, large positive when the field model is better.
  Scalar z = 0;
  bool ok = false;  ///< both calibrations finite, the statistics defined
};

/// Compares two noise models of the same samples, each with its own fit
/// (docs/methods.md, "Noise frame"): noise isotropic in the sensor (`sensor`,
/// e.g. the orthogonal fit) and noise isotropic in the calibrated frame
/// (`field`, e.g. the RefineDistance::calibrated fit). Only a sample's
/// distance along the surface normal is observed. In raw units it is e_i,
/// the orthogonal distance, under the sensor model with one variance for
/// every sample; under the field model, to first order, d_i / w_i with
/// w_i = |G^T y_i| / |y_i| and d_i of one variance. With both variances
/// profiled out the per-sample log likelihoods are
///   l_s,i = -log(s_s) / 2 - e_i^2 / (2 s_s),        s_s = mean e^2,
///   l_f,i = -log(s_f) / 2 + log w_i - d_i^2 / (2 s_f), s_f = mean d^2,
/// so sum (l_f,i - l_s,i) = N / 2 log(sensor_cost / field_cost), and Vuong's
/// test for non-nested models (Vuong 1989) divides it by sqrt(N) times the
/// standard deviation of l_f,i - l_s,i. Two passes over the samples, no heap.
/// (The profiled cost of calibrated_residual does not compare fairly:
/// profiling the true points over three dimensions favours the sensor model
/// even on field-noise data.)
template <class Scalar, class Derived>
NoiseFrameComparison<Scalar> compare_noise_frames(const Eigen::MatrixBase<Derived>& X,
                                                  const Calibration<Scalar>& sensor,
                                                  const Calibration<Scalar>& field) {
  NoiseFrameComparison<Scalar> out;
  const Eigen::Index n = X.rows();
  if (n < 2 || !(sensor.field > 0) || !(field.field > 0)) return out;
  Vector9<Scalar> ts = calibration_parameters(sensor);
  ts.template tail<6>() /= sensor.field;
  const auto frame = detail::ellipsoid_frame<Scalar>(ts);
  if (!frame.ok || !field.G.allFinite() || !field.b.allFinite()) return out;
  // e (orthogonal distance), d (calibrated distance), log w of sample r.
  auto terms = [&](Eigen::Index r, Scalar& e, Scalar& d, Scalar& lw) {
    const Vector3<Scalar> x = X.row(r).transpose().template cast<Scalar>();
    e = detail::orthogonal_residual_in<Scalar>(x, ts, frame, nullptr);
    const Vector3<Scalar> y = field.G * (x - field.b);
    const Scalar ny = y.norm(), nh = (field.G.transpose() * y).norm();
    d = ny - field.field;
    lw = ny > 0 && nh > 0 ? std::log(nh / ny) : Scalar(0);  // the centre: no normal
  };
  Scalar se = 0, sd = 0, slw = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    Scalar e, d, lw;
    terms(r, e, d, lw);
    se += e * e;
    sd += d * d;
    slw += lw;
  }
  const Scalar N = static_cast<Scalar>(n);
  if (!(se > 0) || !(sd > 0) || !std::isfinite(se + sd + slw)) return out;
  out.sensor_cost = se;
  out.field_cost = sd * std::exp(-2 * slw / N);
  out.log_likelihood_ratio = N / 2 * std::log(out.sensor_cost / out.field_cost);
  const Scalar ms = se / N, mf = sd / N;
  const Scalar c = std::log(ms / mf) / 2;
  Scalar sum = 0, sq = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    Scalar e, d, lw;
    terms(r, e, d, lw);
    const Scalar m = c + lw - d * d / (2 * mf) + e * e / (2 * ms);
    sum += m;
    sq += m * m;
  }
  const Scalar mean = sum / N;
  const Scalar var = std::max(Scalar(0), sq / N - mean * mean);
  out.z = var > 0 ? out.log_likelihood_ratio / std::sqrt(N * var)
                  : (out.log_likelihood_ratio > 0 ? std::numeric_limits<Scalar>::infinity()
                                                  : Scalar(0));
  out.ok = std::isfinite(out.log_likelihood_ratio);
  return out;
}

/// Which distance refine() minimises.
enum class RefineDistance : int {
  sampson = 0,     ///< first-order geometric distance (sampson_residual), the cheaper
  orthogonal = 1,  ///< exact distance to the surface (orthogonal_residual)
  /// distance in the calibrated frame, scaled by the mean radius
  /// (calibrated_residual): maximum likelihood for noise in the field
  calibrated = 2,
};

/// "sampson", "orthogonal", "calibrated".
inline const char* refine_distance_name(RefineDistance d) {
  switch (d) {
    case RefineDistance::sampson: return "sampson";
    case RefineDistance::orthogonal: return "orthogonal";
    case RefineDistance::calibrated: return "calibrated";
  }
  return "unknown";
}

/// Options of the Levenberg-Marquardt refinement (member defaults).
struct RefineSettings {
  int max_iterations = 100;    ///< passes over the samples
  double tolerance = 1e-10;    ///< relative decrease of the cost or relative step size
  double initial_damping = 1e-4;  ///< mu_0 relative to the largest diagonal of J^T J
  RefineDistance distance = RefineDistance::sampson;  ///< the residual minimised
};

/// What the refinement found.
template <class Scalar>
struct RefineResult {
  Calibration<Scalar> calibration;
  /// J^T J at the solution in input units, parameters in
  /// calibration_parameters order (the Gauss-Newton normal matrix).
  Matrix9<Scalar> normal = Matrix9<Scalar>::Zero();
  Scalar cost = 0;    ///< sum of squared residuals (RefineSettings::distance), (input units)^2
  Scalar sigma2 = 0;  ///< noise variance estimate cost / (N - 9)
  std::int64_t n = 0;
  int iterations = 0;  ///< passes over the samples
  bool converged = false;
  Scalar rms() const { return n > 0 ? std::sqrt(cost / static_cast<Scalar>(n)) : Scalar(0); }
};

namespace detail {

/// One pass: cost, J^T J and J^T r of the residuals (Sampson, orthogonal or
/// calibrated)
/// of conditioned samples x_c = s (x - c) for conditioned parameters (field
/// 1). Fixed-size accumulators, no heap. A theta whose G^T G is not positive
/// definite gives an infinite cost (the step is rejected).
template <class Scalar, class Derived>
void refine_normal_equations(const Eigen::MatrixBase<Derived>& X, const Vector3<Scalar>& c,
                             Scalar s, const Vector9<Scalar>& theta, RefineDistance distance,
                             Scalar& cost, Matrix9<Scalar>& A, Vector9<Scalar>& g) {
  cost = 0;
  A.setZero();
  g.setZero();
  EllipsoidFrame<Scalar> f;
  if (distance == RefineDistance::orthogonal) {
    f = ellipsoid_frame<Scalar>(theta);
    if (!f.ok) {
      cost = std::numeric_limits<Scalar>::infinity();
      return;
    }
  }
  Vector9<Scalar> j = Vector9<Scalar>::Zero();
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    const Vector3<Scalar> x = (X.row(r).transpose().template cast<Scalar>() - c) * s;
    const Scalar res = distance == RefineDistance::orthogonal
                           ? orthogonal_residual_in<Scalar>(x, theta, f, &j)
                       : distance == RefineDistance::calibrated
                           ? calibrated_residual<Scalar>(x, theta, Scalar(1), &j)
                           : sampson_residual<Scalar>(x, theta, Scalar(1), &j);
    if (!std::isfinite(res)) {
      cost = std::numeric_limits<Scalar>::infinity();
      return;
    }
    cost += res * res;
    A.template selfadjointView<Eigen::Upper>().rankUpdate(j);
    g += res * j;
  }
  A = A.template selfadjointView<Eigen::Upper>();
}

}  // namespace detail

/// Levenberg-Marquardt (Marquardt's diagonal scaling, Nielsen's damping
/// update) over theta = (b, upper-triangular G), 9 parameters, minimising the
/// sum of squared Sampson distances (sampson_residual; the default),
/// orthogonal distances (orthogonal_residual) or calibrated-frame distances
/// (calibrated_residual; RefineSettings::distance), all in raw sensor units,
/// started from any calibration (e.g. an algebraic fit). The samples are
/// conditioned internally (centred on the start's b, scaled by a power of two
/// to a unit radius) so that float works as well as double; every pass
/// accumulates fixed-size 9x9 normal equations, with no heap allocation per
/// iteration. The rows of G keep a positive diagonal.
template <class Scalar, class Derived>
Result<RefineResult<Scalar>> refine(const Eigen::MatrixBase<Derived>& X,
                                    const Calibration<Scalar>& start,
                                    const RefineSettings& set = {}) {
  if (const Error e = detail::check_samples(X)) return e;
  const Scalar F = start.field;
  if (!(F > 0) || !std::isfinite(F))
    return make_error(ErrorCode::invalid_argument, "field must be positive and finite");
  if (!start.G.allFinite() || !start.b.allFinite())
    return make_error(ErrorCode::invalid_argument, "the start calibration is not finite");
  if (set.max_iterations < 1 || !(set.tolerance > 0) || !(set.initial_damping > 0))
    return make_error(ErrorCode::invalid_argument,
                      "max_iterations, tolerance and initial_damping must be positive");
  if (set.distance != RefineDistance::sampson && set.distance != RefineDistance::orthogonal &&
      set.distance != RefineDistance::calibrated)
    return make_error(ErrorCode::invalid_argument,
                      "RefineSettings::distance must be sampson, orthogonal or calibrated");
  Vector9<Scalar> t0 = calibration_parameters(start);
  const Scalar det = t0[3] * t0[6] * t0[8];
  if (!(std::abs(det) > 0) || !std::isfinite(det))
    return make_error(ErrorCode::invalid_argument, "the start calibration's G is singular");
  // Conditioning: c = start b, s a power of two near 1 / mean radius.
  const Vector3<Scalar> c = start.b;
  const Scalar radius = F / std::cbrt(std::abs(det));
  int ex = 0;
  std::frexp(radius, &ex);
  const Scalar s = std::ldexp(Scalar(1), -ex);
  Vector9<Scalar> th = Vector9<Scalar>::Zero();
  th.template tail<6>() = t0.template tail<6>() / (F * s);
  // Rows with a negative diagonal are flipped (same ||G (x - b)||).
  if (th[3] < 0) th.template segment<3>(3) *= -1;
  if (th[6] < 0) th.template segment<2>(6) *= -1;
  if (th[8] < 0) th[8] *= -1;

  RefineResult<Scalar> res;
  res.n = static_cast<std::int64_t>(X.rows());
  Scalar cost = 0;
  Matrix9<Scalar> A = Matrix9<Scalar>::Zero();
  Vector9<Scalar> g = Vector9<Scalar>::Zero();
  detail::refine_normal_equations<Scalar>(X, c, s, th, set.distance, cost, A, g);
  int passes = 1;
  if (!std::isfinite(cost))
    return make_error(ErrorCode::numerical_range, "the refinement's cost is not finite at the start");
  const Scalar tol = static_cast<Scalar>(set.tolerance);
  Scalar mu = static_cast<Scalar>(set.initial_damping) * A.diagonal().maxCoeff();
  Scalar nu = 2;
  Matrix9<Scalar> An = Matrix9<Scalar>::Zero();
  Vector9<Scalar> gn = Vector9<Scalar>::Zero();
  Matrix9<Scalar> M = Matrix9<Scalar>::Zero();
  Vector9<Scalar> D = Vector9<Scalar>::Zero();
  bool converged = false;
  while (passes < set.max_iterations && !converged) {
    const Scalar dmax = A.diagonal().maxCoeff();
    D = A.diagonal().cwiseMax(Constants<Scalar>::eps() * dmax);
    M = A;
    M.diagonal() += mu * D;
    Eigen::LDLT<Matrix9<Scalar>> ldlt(M);
    const Vector9<Scalar> delta = ldlt.solve(Vector9<Scalar>(-g));
    if (!delta.allFinite()) break;
    if (delta.norm() <= tol * (th.norm() + tol)) {
      converged = true;
      break;
    }
    const Vector9<Scalar> tn = th + delta;
    Scalar cn = 0;
    detail::refine_normal_equations<Scalar>(X, c, s, tn, set.distance, cn, An, gn);
    ++passes;
    // Reduction the linear model predicts for cost = sum r^2.
    const Scalar pred = delta.dot(Vector9<Scalar>(mu * D.cwiseProduct(delta) - g));
    if (std::isfinite(cn) && cn < cost) {
      const Scalar rho = pred > 0 ? (cost - cn) / pred : Scalar(1);
      const Scalar rel = (cost - cn) / cost;
      th = tn;
      cost = cn;
      A = An;
      g = gn;
      const Scalar q = 2 * rho - 1;
      mu *= std::max(Scalar(1) / 3, Scalar(1) - q * q * q);
      nu = 2;
      if (rel <= tol) converged = true;
    } else {
      mu *= nu;
      nu *= 2;
      if (nu > Scalar(1e12)) converged = true;  // no descent left: at the minimum to rounding
    }
  }
  // Positive diagonal again (a step may cross zero).
  if (th[3] < 0) th.template segment<3>(3) *= -1;
  if (th[6] < 0) th.template segment<2>(6) *= -1;
  if (th[8] < 0) th[8] *= -1;

  // Back to input units: b = c + b_c / s, G = F s U; r = r_c / s.
  Vector9<Scalar> t = Vector9<Scalar>::Zero();
  t.template head<3>() = c + th.template head<3>() / s;
  t.template tail<6>() = th.template tail<6>() * (F * s);
  res.calibration = parameters_to_calibration<Scalar>(t, F);
  Vector9<Scalar> Dr = Vector9<Scalar>::Ones();
  Dr.template tail<6>().setConstant(Scalar(1) / (F * s * s));
  res.normal = Dr.asDiagonal() * A * Dr.asDiagonal();
  res.cost = cost / (s * s);
  res.sigma2 = res.n > 9 ? res.cost / static_cast<Scalar>(res.n - 9) : Scalar(0);
  res.iterations = passes;
  res.converged = converged;
  if (!res.calibration.G.allFinite() || !res.calibration.b.allFinite())
    return make_error(ErrorCode::numerical_range, "the refinement diverged");
  return res;
}

/// refine() as a FitReport (plane default, lambda NaN, k normalised as
/// ||G (x - b)||^2 / field^2 - 1, exact norm statistics).
template <class Scalar, class Derived>
Result<FitReport<Scalar>> fit_refined(const Eigen::MatrixBase<Derived>& X,
                                      const Calibration<Scalar>& start,
                                      const RefineSettings& set = {}) {
  const auto r = refine(X, start, set);
  if (!r) return r.error();
  FitReport<Scalar> rep = detail::method_report(r->calibration, r->n);
  detail::exact_norm_stats(rep, X);
  return rep;
}

}  // namespace magcal
