// magcal: the intersecting plane (Eq. 8, 18-20) and the ellipse constraint
// 4AB - C^2 = 1 as a quadratic form k^T M k (Eq. 9-14).
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "magcal/common.hpp"

namespace magcal {

/// Which coordinate Eq. 20 eliminates: the one whose plane coefficient is
/// largest in magnitude.
enum class Branch : int { x = 0, y = 1, z = 2 };

/// A plane a x + b y + g z + z0 = 1 (Eq. 18). Only the normal (a, b, g)
/// enters A, B, C (Eq. 10): the offset z0 shifts the section but not the
/// constraint, so the plane is its normal alone.
template <class Scalar>
struct Plane {
  Vector3<Scalar> normal = Vector3<Scalar>(0, 0, 1);  ///< (a, b, g) of Eq. 18

  Plane() = default;
  Plane(Scalar a, Scalar b, Scalar g) : normal(a, b, g) {}
  explicit Plane(const Vector3<Scalar>& n) : normal(n) {}

  /// Eq. 20: L_m = max{|a|, |b|, |g|}; ties go to the later axis (z over y over x),
  /// so the paper's own Eq. 19 (z eliminated) is taken whenever it is allowed.
  Branch branch() const {
    const Scalar ax = std::abs(normal[0]), ay = std::abs(normal[1]), az = std::abs(normal[2]);
    if (az >= ax && az >= ay) return Branch::z;
    if (ay >= ax) return Branch::y;
    return Branch::x;
  }

  /// (p, q) of the eliminated coordinate written as p u + q v + const over the
  /// two remaining ones (u, v in cyclic-free order: x-branch (y, z), y-branch
  /// (x, z), z-branch (x, y)), e.g. z = p x + q y - (z0 - 1)/g with p = -a/g.
  Eigen::Matrix<Scalar, 2, 1> slopes() const {
    const int e = static_cast<int>(branch());
    const int u = e == 0 ? 1 : 0, v = e == 2 ? 1 : 2;
    return Eigen::Matrix<Scalar, 2, 1>(-normal[u] / normal[e], -normal[v] / normal[e]);
  }

  bool valid() const { return normal.allFinite() && normal.cwiseAbs().maxCoeff() > Scalar(0); }
};

/// Rows alpha, beta, gamma of the 3x6 map T with (A, B, C)^T = T k_{1:6}:
/// the conic of Eq. 9 that the quadric's second-order part (a..f) induces on
/// the plane. z-branch from Eq. 10; x- and y-branch derived the same way
/// (docs/math.md, "The three branches").
template <class Scalar>
Eigen::Matrix<Scalar, 3, 6> section_map(const Plane<Scalar>& plane) {
  const auto pq = plane.slopes();
  const Scalar p = pq[0], q = pq[1];
  Eigen::Matrix<Scalar, 3, 6> T;
  // k order: a (x^2), b (y^2), c (z^2), d (xy), e (yz), f (xz)
  switch (plane.branch()) {
    case Branch::z:  // z = p x + q y
      T << 1, 0, p * p, 0, 0, p,  // A = a + p^2 c + p f
          0, 1, q * q, 0, q, 0,   // B = b + q^2 c + q e
          0, 0, 2 * p * q, 1, p, q;  // C = d + 2pq c + p e + q f
      break;
    case Branch::x:  // x = p y + q z
      T << p * p, 1, 0, p, 0, 0,  // A = b + p^2 a + p d
          q * q, 0, 1, 0, 0, q,   // B = c + q^2 a + q f
          2 * p * q, 0, 0, q, 1, p;  // C = e + 2pq a + q d + p f
      break;
    case Branch::y:  // y = p x + q z
      T << 1, p * p, 0, p, 0, 0,  // A = a + p^2 b + p d
          0, q * q, 1, 0, q, 0,   // B = c + q^2 b + q e
          0, 2 * p * q, 0, q, p, 1;  // C = f + 2pq b + q d + p e
      break;
  }
  return T;
}

/// The 3x3 form D with 4AB - C^2 = (A, B, C) D (A, B, C)^T.
template <class Scalar>
Matrix3<Scalar> section_form() {
  Matrix3<Scalar> D;
  D << 0, 2, 0, 2, 0, 0, 0, 0, -1;
  return D;
}

/// M_11 of Eq. 14 (for the z-branch; the matching matrix for the other
/// branches): k_{1:6}^T M_11 k_{1:6} = 4AB - C^2. M_11 = T^T D T has rank 3.
template <class Scalar>
Matrix6<Scalar> constraint_block(const Plane<Scalar>& plane) {
  const Eigen::Matrix<Scalar, 3, 6> T = section_map(plane);
  return T.transpose() * section_form<Scalar>() * T;
}

/// The full 10x10 M of Eq. 13.
template <class Scalar>
Matrix10<Scalar> constraint_matrix(const Plane<Scalar>& plane) {
  Matrix10<Scalar> M = Matrix10<Scalar>::Zero();
  M.template topLeftCorner<6, 6>() = constraint_block(plane);
  return M;
}

}  // namespace magcal
