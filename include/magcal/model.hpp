// magcal: the measurement model and its conversions (Eq. 1-7).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "magcal/common.hpp"
#include "magcal/detail/jacobi.hpp"
#include "magcal/result.hpp"

namespace magcal {

/// The symmetric positive-definite square root S of the symmetric positive
/// definite H (S S = S^T S = H; only H's upper triangle is read): V diag(sqrt
/// w) V^T from the Jacobi eigen-decomposition H = V diag(w) V^T. No heap, no
/// exceptions. For a G with G^T G = H it is the positive factor of the polar
/// decomposition G = Q S (Q orthogonal). An eigenvalue that is not positive
/// (H not positive definite) gives a non-finite or singular S, which callers
/// check.
template <class Scalar>
Matrix3<Scalar> symmetric_root(const Matrix3<Scalar>& H) {
  Vector3<Scalar> w = Vector3<Scalar>::Zero();
  Matrix3<Scalar> V = Matrix3<Scalar>::Identity();
  detail::jacobi_eigen<Scalar, 3>(H, w, &V);
  Vector3<Scalar> r;
  for (int i = 0; i < 3; ++i)
    r[i] = w[i] >= 0 ? std::sqrt(w[i]) : std::numeric_limits<Scalar>::quiet_NaN();
  Matrix3<Scalar> S = V * r.asDiagonal() * V.transpose();
  return (S + S.transpose()) / 2;  // exactly symmetric
}

/// The upper-triangular Cholesky factor U of the symmetric positive-definite
/// H (U^T U = H, positive diagonal); NaN if H is not positive definite.
template <class Scalar>
Matrix3<Scalar> triangular_root(const Matrix3<Scalar>& H) {
  Eigen::LLT<Matrix3<Scalar>> llt(H);
  if (llt.info() != Eigen::Success)
    return Matrix3<Scalar>::Constant(std::numeric_limits<Scalar>::quiet_NaN());
  return Matrix3<Scalar>(llt.matrixU());
}

/// A magnetometer calibration m_n = G (m_b - b)  (Eq. 2 inverted, G = K^-1).
///
/// `G` as every fit returns it is symmetric positive definite: the symmetric
/// square root of H = G^T G (the positive factor of the polar decomposition of
/// K^-1), scaled so that a calibrated sample has norm `field` (1 unless the
/// caller asks for another value, e.g. 48.5 uT). The data (Eq. 4) determine
/// only H, i.e. G up to a rotation; the symmetric root adds none, so for a
/// symmetric soft iron K (no rotation in the distortion, the usual physical
/// case) it is K^-1 itself and apply() returns vectors in the sensor's axes.
/// triangular() gives the upper-triangular Cholesky factor (magcal's G before
/// format version 2), which rotates the output (docs/heading.md).
template <class Scalar>
struct Calibration {
  Matrix3<Scalar> G = Matrix3<Scalar>::Identity();
  Vector3<Scalar> b = Vector3<Scalar>::Zero();
  Scalar field = Scalar(1);

  /// Calibrates one raw sample.
  Vector3<Scalar> apply(const Vector3<Scalar>& m) const { return G * (m - b); }
  /// Mean radius of the raw-sample ellipsoid, field / cbrt|det G| (input units).
  Scalar mean_radius() const { return field / std::cbrt(std::abs(G.determinant())); }

  /// Calibrates many raw samples, one per row of an N x 3 matrix (any
  /// storage order); `out` must be N x 3.
  template <class In, class Out>
  void apply(const Eigen::MatrixBase<In>& in, Eigen::MatrixBase<Out> const& out_) const {
    auto& out = const_cast<Eigen::MatrixBase<Out>&>(out_);
    MAGCAL_ENSURE(in.cols() == 3 && out.cols() == 3 && out.rows() == in.rows(),
                  "Calibration::apply: expected N x 3 input and output");
    for (Eigen::Index r = 0; r < in.rows(); ++r) {
      const Vector3<Scalar> m = in.row(r).transpose().template cast<Scalar>();
      out.row(r) = (G * (m - b)).transpose().template cast<typename Out::Scalar>();
    }
  }

  /// H = G^T G, the quadratic form of Eq. 4 (scaled by field^2).
  Matrix3<Scalar> H() const { return G.transpose() * G; }

  /// The same calibration (same H, b, field) with G the symmetric
  /// positive-definite root of H: the form every fit returns.
  Calibration symmetric() const {
    Calibration c = *this;
    c.G = symmetric_root<Scalar>(H());
    return c;
  }
  /// The same calibration with G the upper-triangular Cholesky factor of H
  /// (positive diagonal): calibrated vectors rotated by the rotation Q with
  /// triangular().G = Q symmetric().G, which depends only on H's shape.
  Calibration triangular() const {
    Calibration c = *this;
    c.G = triangular_root<Scalar>(H());
    return c;
  }

  /// Rescales the calibrated output to a new field strength.
  Calibration rescaled(Scalar new_field) const {
    Calibration c = *this;
    c.G *= new_field / field;
    c.field = new_field;
    return c;
  }

  template <class T>
  Calibration<T> cast() const {
    Calibration<T> c;
    c.G = G.template cast<T>();
    c.b = b.template cast<T>();
    c.field = static_cast<T>(field);
    return c;
  }
};

/// H of Eq. 5 from the ellipsoid coefficients k = [a b c d e f h i j l].
template <class Scalar>
Matrix3<Scalar> quadric_H(const Vector10<Scalar>& k) {
  Matrix3<Scalar> H;
  H << k[0], k[3] / 2, k[5] / 2,  //
      k[3] / 2, k[1], k[4] / 2,   //
      k[5] / 2, k[4] / 2, k[2];
  return H;
}

/// Inverse of quadric_H: k such that k . m(x) = x^T H x + g^T x + l (Eq. 7, 16).
template <class Scalar>
Vector10<Scalar> quadric_coefficients(const Matrix3<Scalar>& H, const Vector3<Scalar>& g,
                                      Scalar l) {
  Vector10<Scalar> k;
  k << H(0, 0), H(1, 1), H(2, 2), 2 * H(0, 1), 2 * H(1, 2), 2 * H(0, 2), g[0], g[1], g[2], l;
  return k;
}

/// Ellipsoid coefficients of a calibration: k . m(x) = ||G (x - b)||^2 / field^2 - 1.
template <class Scalar>
Vector10<Scalar> calibration_to_coefficients(const Calibration<Scalar>& c) {
  const Matrix3<Scalar> H = c.H() / (c.field * c.field);
  return quadric_coefficients<Scalar>(H, Vector3<Scalar>(-2 * H * c.b), c.b.dot(H * c.b) - 1);
}

/// Converts ellipsoid coefficients k (Eq. 7/12) to a calibration
/// (Eq. 4-6): H from Eq. 5, b_m = -1/2 H^-1 [h i j]^T (Eq. 6),
/// r^2 = b^T H b - l, G = field * sqrt(H / r^2), the symmetric
/// positive-definite root (symmetric_root; Calibration::triangular() gives
/// the Cholesky factor instead).
///
/// k and -k describe the same surface; k is flipped when trace(H) < 0.
/// Refuses (ErrorCode::not_ellipsoid) a k whose H is not positive definite
/// or whose r^2 is not positive: the plane constraint of Eq. 11 alone does
/// not guarantee an ellipsoid (a hyperboloid has elliptic sections too).
template <class Scalar>
Result<Calibration<Scalar>> ellipsoid_to_calibration(const Vector10<Scalar>& k_in,
                                                      Scalar field = Scalar(1)) {
  if (!k_in.allFinite()) return make_error(ErrorCode::not_ellipsoid, "non-finite coefficients");
  Vector10<Scalar> k = k_in;
  Matrix3<Scalar> H = quadric_H<Scalar>(k);
  if (H.trace() < 0) {
    k = -k;
    H = -H;
  }
  Eigen::LLT<Matrix3<Scalar>> llt(H);
  const Scalar scale = H.cwiseAbs().maxCoeff();
  if (llt.info() != Eigen::Success || !(scale > 0))
    return make_error(ErrorCode::not_ellipsoid, "H is not positive definite");
  // Positive definite with margin: the smallest pivot must not vanish.
  const Matrix3<Scalar> L = llt.matrixL();
  const Scalar min_pivot = L.diagonal().minCoeff();
  if (!(min_pivot * min_pivot > Constants<Scalar>::degenerate_tol() * scale))
    return make_error(ErrorCode::not_ellipsoid, "H is not positive definite");
  const Vector3<Scalar> g = k.template segment<3>(6);
  const Vector3<Scalar> b = llt.solve(g) * Scalar(-0.5);
  const Scalar r2 = b.dot(H * b) - k[9];
  if (!(r2 > 0) || !std::isfinite(r2))
    return make_error(ErrorCode::not_ellipsoid, "r^2 = b^T H b - l is not positive");
  Calibration<Scalar> c;
  c.G = symmetric_root<Scalar>(H) * (field / std::sqrt(r2));
  c.b = b;
  c.field = field;
  // field / radius can overflow (a radius near the type's underflow, a huge
  // field; found by the fuzzer in float): say so instead of returning inf.
  if (!c.G.allFinite() || !c.b.allFinite())
    return make_error(ErrorCode::numerical_range,
                      "G = field / radius overflows this floating-point type; use double, or "
                      "rescale the samples or the field");
  return c;
}

}  // namespace magcal
