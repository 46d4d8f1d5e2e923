// magcal: the residuals of a calibration's geometric fit, with their
// analytic Jacobians: the Sampson distance, the exact orthogonal distance and
// the calibrated-frame distance, over the 9 parameters theta = (b, G).
// docs/methods.md, "refine".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "magcal/detail/jacobi.hpp"
#include "magcal/model.hpp"

namespace magcal {

/// The 9 parameters of a calibration as the refinement sees them:
/// theta = [b_x b_y b_z U00 U01 U02 U11 U12 U22], U the upper-triangular
/// factor of H = G^T G (the refinement's internal parameterisation). A G that
/// is not upper triangular (e.g. the symmetric G every fit returns) is first
/// replaced by U = chol(G^T G) (Calibration::triangular()), which calibrates
/// identically up to a rotation.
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

/// Inverse of calibration_parameters: a calibration with the upper-triangular
/// G = U of theta. Call .symmetric() on it for the form the fits return
/// (refine() and calibration_uncertainty do).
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

}  // namespace magcal
