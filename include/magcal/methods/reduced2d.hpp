// magcal: the reduced model for samples that span a single plane (a level
// turntable, a vehicle that never tilts): hard iron plus 2-D soft iron in
// the rotation plane. docs/methods.md, "reduced-2d".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>

#include "magcal/detail/jacobi.hpp"
#include "magcal/detail/linalg.hpp"
#include "magcal/heading.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"

namespace magcal {


/// A calibration in the rotation plane: m = G (P^T (x - origin) - b), a 2-D
/// vector of norm `field` (the horizontal field when the plane is level).
///
/// When samples span one plane only the ellipse they trace is determined:
/// its centre in the plane and its 2-D shape. The off-plane part of the hard
/// iron and the soft iron along the rotation axis are not (any ellipsoid
/// through the ellipse fits), so no 3-D calibration is offered.
template <class Scalar>
struct Calibration2D {
  Vector3<Scalar> origin = Vector3<Scalar>::Zero();  ///< a point of the plane (sample mean)
  /// Orthonormal in-plane axes (u, v) in sensor coordinates: u is the
  /// sensor axis after `axis` (cyclically) projected on the plane, v = n x u,
  /// so for a rotation about the sensor z axis u ~ x and v ~ y.
  Eigen::Matrix<Scalar, 3, 2> basis = Eigen::Matrix<Scalar, 3, 2>::Identity();
  Vector3<Scalar> normal = Vector3<Scalar>(0, 0, 1);  ///< u x v: the rotation axis
  int axis = 2;  ///< the sensor axis closest to the rotation axis (0 x, 1 y, 2 z)
  /// Symmetric positive definite: the symmetric root of the ellipse's H2
  /// (as Calibration::G; before Python format version 2 upper triangular).
  Matrix2<Scalar> G = Matrix2<Scalar>::Identity();
  Vector2<Scalar> b = Vector2<Scalar>::Zero();      ///< centre in (u, v) coordinates
  Scalar field = 1;
  Scalar thickness = 0;  ///< RMS distance of the samples from the plane (input units)

  /// Calibrated in-plane vector of a raw sample.
  Vector2<Scalar> apply(const Vector3<Scalar>& x) const {
    return G * (Vector2<Scalar>(basis.transpose() * (x - origin)) - b);
  }
  /// The centre of the ellipse in sensor coordinates: the in-plane hard iron.
  Vector3<Scalar> hard_iron() const { return origin + basis * b; }
  /// Heading of a level sensor turning about its z axis (u ~ x, v ~ y),
  /// heading_level convention (heading.hpp). Up to the constant offset
  /// between (u, v) and the vehicle's axes.
  Scalar heading(const Vector3<Scalar>& x, Scalar declination = Scalar(0)) const {
    const Vector2<Scalar> m = apply(x);
    return heading_level<Scalar>(Vector3<Scalar>(m[0], m[1], 0), declination);
  }
};

/// Fits the reduced model to samples (rows of an N x 3 matrix):
///  1. the plane: the sample mean and the eigenvector of the smallest
///     eigenvalue of the sample covariance (total least squares);
///  2. the ellipse in the plane's (u, v) coordinates by the ellipse-specific
///     direct fit of Fitzgibbon, Pilu & Fisher (1999; the paper's reference
///     [8]): minimise the algebraic residual of A u^2 + B uv + C v^2 + D u +
///     E v + F subject to 4AC - B^2 = 1, solved like li_griffiths.hpp (Schur
///     complement onto (A, B, C), then the 3x3 pencil) on conditioned
///     coordinates;
///  3. G = field sqrt(H2 / r^2), the symmetric positive-definite root
///     (sqrt(A) = (A + sqrt(det A) I) / sqrt(tr A + 2 sqrt(det A)) for 2 x 2),
///     with H2 = [[A, B/2], [B/2, C]], the centre
///     b = -H2^-1 (D, E) / 2 and r^2 = b^T H2 b - F.
/// Fails (degenerate) if the samples lie on a line or repeat one point.
template <class Scalar, class Derived>
Result<Calibration2D<Scalar>> fit_reduced_2d(const Eigen::MatrixBase<Derived>& X,
                                             Scalar field = Scalar(1)) {
  if (!(field > 0) || !std::isfinite(field))
    return make_error(ErrorCode::invalid_argument, "field must be positive and finite");
  if (const Error e = detail::check_samples(X)) return e;
  const Eigen::Index N = X.rows();
  const Scalar Ns = static_cast<Scalar>(N);
  Vector3<Scalar> c = Vector3<Scalar>::Zero();
  for (Eigen::Index r = 0; r < N; ++r) c += X.row(r).transpose().template cast<Scalar>();
  c /= Ns;
  Matrix3<Scalar> C = Matrix3<Scalar>::Zero();
  for (Eigen::Index r = 0; r < N; ++r) {
    const Vector3<Scalar> d = X.row(r).transpose().template cast<Scalar>() - c;
    C += d * d.transpose();
  }
  C /= Ns;
  Vector3<Scalar> ev = Vector3<Scalar>::Zero();
  Matrix3<Scalar> V = Matrix3<Scalar>::Identity();
  detail::jacobi_eigen<Scalar, 3>(C, ev, &V);
  if (!(ev[1] > Scalar(100) * Constants<Scalar>::degenerate_tol() * ev[2]))
    return make_error(ErrorCode::degenerate,
                      "the samples lie on a line or repeat one point: turn the sensor through a "
                      "full circle");
  Calibration2D<Scalar> cal;
  cal.origin = c;
  Vector3<Scalar> n = V.col(0);
  int k = 0;
  n.cwiseAbs().maxCoeff(&k);
  if (n[k] < 0) n = -n;
  Vector3<Scalar> u = Vector3<Scalar>::Unit((k + 1) % 3);
  u -= u.dot(n) * n;
  u.normalize();
  cal.normal = n;
  cal.axis = k;
  cal.basis.col(0) = u;
  cal.basis.col(1) = n.cross(u);
  cal.thickness = std::sqrt(ev[0] > 0 ? ev[0] : Scalar(0));
  cal.field = field;
  // Conditioned 2-D coordinates q = s P^T (x - c), s a power of two ~ 1 / rms.
  int ex = 0;
  std::frexp(std::sqrt(ev[1] + ev[2]), &ex);
  const Scalar s = std::ldexp(Scalar(1), -ex);
  Matrix6<Scalar> S = Matrix6<Scalar>::Zero();
  for (Eigen::Index r = 0; r < N; ++r) {
    const Vector2<Scalar> q =
        cal.basis.transpose() * (X.row(r).transpose().template cast<Scalar>() - c) * s;
    Vector6<Scalar> m;
    m << q[0] * q[0], q[0] * q[1], q[1] * q[1], q[0], q[1], Scalar(1);
    S.template selfadjointView<Eigen::Upper>().rankUpdate(m);
  }
  S = S.template selfadjointView<Eigen::Upper>();
  const Matrix3<Scalar> S11 = S.template topLeftCorner<3, 3>();
  const Matrix3<Scalar> S21 = S.template bottomLeftCorner<3, 3>();
  const Matrix3<Scalar> S22 = S.template bottomRightCorner<3, 3>();
  Eigen::LDLT<Matrix3<Scalar>> l22(S22);
  if (l22.info() != Eigen::Success || !(l22.vectorD().minCoeff() > 0))
    return make_error(ErrorCode::degenerate, "the samples lie on a line: turn the sensor through a full circle");
  const Matrix3<Scalar> K2 = -l22.solve(S21);
  Matrix3<Scalar> R = S11 + S21.transpose() * K2;
  R = (R + R.transpose()).eval() / 2;
  Matrix3<Scalar> Cc;
  Cc << 0, 0, 2, 0, -1, 0, 2, 0, 0;
  Vector3<Scalar> w = Vector3<Scalar>::Zero();
  if (!detail::largest_pencil_vector<Scalar, 3>(Cc, R, w))
    return make_error(ErrorCode::not_ellipsoid, "no ellipse fits the samples in their plane");
  const Vector3<Scalar> lin = K2 * w;
  Matrix2<Scalar> H2;
  H2 << w[0], w[1] / 2, w[1] / 2, w[2];
  Vector2<Scalar> g(lin[0], lin[1]);
  Scalar f0 = lin[2];
  if (H2.trace() < 0) {
    H2 = -H2;
    g = -g;
    f0 = -f0;
  }
  Eigen::LLT<Matrix2<Scalar>> llt(H2);
  if (llt.info() != Eigen::Success)
    return make_error(ErrorCode::not_ellipsoid, "the fitted conic is not an ellipse");
  const Vector2<Scalar> bc = llt.solve(g) * Scalar(-0.5);
  const Scalar r2 = bc.dot(H2 * bc) - f0;
  if (!(r2 > 0) || !std::isfinite(r2))
    return make_error(ErrorCode::not_ellipsoid, "the fitted conic is not a real ellipse");
  // Symmetric root of the positive-definite 2 x 2 H2 (closed form: by
  // Cayley-Hamilton, S^2 = tr(S) S - det(S) I with det S = sqrt(det H2) and
  // tr S = sqrt(tr H2 + 2 det S)); sqrt(det H2) from the Cholesky pivots.
  const Matrix2<Scalar> U = llt.matrixU();
  const Scalar sd = U(0, 0) * U(1, 1);
  Matrix2<Scalar> root = H2;
  root.diagonal().array() += sd;
  root /= std::sqrt(H2.trace() + 2 * sd);
  root(1, 0) = root(0, 1);
  cal.G = root * (field * s / std::sqrt(r2));
  cal.b = bc / s;
  return cal;
}

}  // namespace magcal
