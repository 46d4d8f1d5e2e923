// magcal: how well the samples cover the orientations: flatness of the
// cloud, the direction cells hit, and the test that refuses samples spanning
// a single plane. docs/methods.md, "Diagnostics".
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

#include "magcal/detail/jacobi.hpp"
#include "magcal/methods/als.hpp"
#include "magcal/model.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// Shape of the sample cloud, from J^T J alone.
template <class Scalar>
struct CloudShape {
  Scalar flatness = 0;  ///< sqrt(lambda_min / lambda_max) of the sample covariance
  Vector3<Scalar> thin_axis = Vector3<Scalar>(0, 0, 1);  ///< eigenvector of lambda_min
  Scalar thickness = 0;  ///< sqrt(lambda_min): RMS spread along thin_axis, input units
  Scalar extent = 0;     ///< sqrt(lambda_max), input units
};

/// The sample covariance is in the conditioned scatter (its degree-2 moments
/// in column 10, Eq. 16-17); its eigen-decomposition gives the flatness:
/// 1 for full coverage, 0.5 for a hemisphere, about 0.2 for a vehicle that
/// tilts +-20 deg, the noise over the radius for a single rotation plane.
template <class Scalar>
CloudShape<Scalar> cloud_shape(const ConditionedScatter<Scalar>& cs) {
  CloudShape<Scalar> out;
  if (cs.n <= 0) return out;
  const Scalar N = static_cast<Scalar>(cs.n);
  Matrix3<Scalar> C;
  C << cs.S(0, 9), cs.S(3, 9), cs.S(5, 9),  //
      cs.S(3, 9), cs.S(1, 9), cs.S(4, 9),   //
      cs.S(5, 9), cs.S(4, 9), cs.S(2, 9);
  const Vector3<Scalar> m = cs.S.template block<3, 1>(6, 9) / N;
  C = C / N - m * m.transpose();
  Vector3<Scalar> ev = Vector3<Scalar>::Zero();
  Matrix3<Scalar> V = Matrix3<Scalar>::Identity();
  detail::jacobi_eigen<Scalar, 3>(C, ev, &V);
  const Scalar lo = ev[0] > 0 ? ev[0] : Scalar(0);
  out.flatness = ev[2] > 0 ? std::sqrt(lo / ev[2]) : Scalar(0);
  out.thin_axis = V.col(0);
  out.thickness = std::sqrt(lo) / cs.scale;
  out.extent = std::sqrt(ev[2] > 0 ? ev[2] : Scalar(0)) / cs.scale;
  return out;
}

/// Refuses samples that span a single plane. condition_samples already
/// refuses exactly planar samples; noisy ones pass it, although their
/// spread off the plane is only noise and any ellipsoid through their
/// ellipse fits them as well. They are recognised by comparing the cloud's
/// thickness with the noise level (`noise_sigma`, e.g. the ALS estimate):
/// a thickness below `min_ratio` times the noise is ErrorCode::degenerate.
template <class Scalar>
Error check_not_planar(const ConditionedScatter<Scalar>& cs, Scalar noise_sigma,
                       Scalar min_ratio = Scalar(3)) {
  const CloudShape<Scalar> sh = cloud_shape(cs);
  if (noise_sigma > 0 && sh.thickness < min_ratio * noise_sigma)
    return make_error(ErrorCode::degenerate,
                      "the samples span only a plane (a rotation about a single axis; their "
                      "thickness off the plane is within 3 times the noise): a 3-D calibration "
                      "is not determined; also tilt the sensor about its other axes, or fit the "
                      "reduced 2-D model (hard iron and 2-D soft iron in the rotation plane, "
                      "fit_reduced_2d)");
  return Error{};
}

/// check_not_planar with the noise estimated by ALS (als.hpp) from J^T J:
/// about 50 eigenvalue evaluations of a 10x10 matrix, no samples.
template <class Scalar>
Error check_not_planar(const ConditionedScatter<Scalar>& cs) {
  const auto a = solve_als(cs);
  if (!a) return Error{};  // no estimate: let the fit decide
  return check_not_planar<Scalar>(cs, a->noise_sigma);
}

/// Unit direction of coverage cell i in [0, 26): the 6 faces, 12 edges and 8
/// corners of the cube around the fitted centre, i.e. (a, b, c) in
/// {-1, 0, 1}^3 without 0, normalised.
template <class Scalar>
Vector3<Scalar> coverage_cell_direction(int i) {
  const int code = i < 13 ? i : i + 1;  // skip the centre (code 13)
  const Vector3<Scalar> v(static_cast<Scalar>(code % 3 - 1), static_cast<Scalar>(code / 3 % 3 - 1),
                          static_cast<Scalar>(code / 9 - 1));
  return v.normalized();
}

/// Which coverage cells the calibrated directions G (x - b) / |G (x - b)|
/// hit. Each sample falls in the cell of the nearest of the 26 directions;
/// a cell counts when it holds at least max(2, N / 1000) samples (so a few
/// outliers do not count).
template <class Scalar>
struct CellCoverage {
  std::uint32_t mask = 0;  ///< bit i: cell i (coverage_cell_direction) hit
  int hit = 0;             ///< number of cells hit, of 26
  Vector3<Scalar> mean_direction = Vector3<Scalar>::Zero();  ///< mean calibrated unit vector
};

template <class Scalar, class Derived>
CellCoverage<Scalar> coverage_cells(const Eigen::MatrixBase<Derived>& X,
                                    const Calibration<Scalar>& cal) {
  Vector3<Scalar> dirs[26];
  for (int i = 0; i < 26; ++i) dirs[i] = coverage_cell_direction<Scalar>(i);
  std::int64_t count[26] = {};
  Vector3<Scalar> sum = Vector3<Scalar>::Zero();
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    Vector3<Scalar> d = cal.apply(X.row(r).transpose().template cast<Scalar>());
    const Scalar nd = d.norm();
    if (!(nd > 0) || !std::isfinite(nd)) continue;
    d /= nd;
    sum += d;
    int best = 0;
    Scalar bd = d.dot(dirs[0]);
    for (int i = 1; i < 26; ++i) {
      const Scalar v = d.dot(dirs[i]);
      if (v > bd) bd = v, best = i;
    }
    ++count[best];
  }
  const std::int64_t need = X.rows() / 1000 > 2 ? X.rows() / 1000 : 2;
  CellCoverage<Scalar> out;
  for (int i = 0; i < 26; ++i)
    if (count[i] >= need) {
      out.mask |= 1u << i;
      ++out.hit;
    }
  if (X.rows() > 0) out.mean_direction = sum / static_cast<Scalar>(X.rows());
  return out;
}

}  // namespace magcal
