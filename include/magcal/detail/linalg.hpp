// magcal: small dense linear algebra shared by the solvers: a Cholesky that
// tolerates noise-free (singular) scatter matrices, and the largest
// eigenvector of a symmetric-definite pencil (methods/li_griffiths.hpp, methods/als.hpp).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cmath>

#include "magcal/common.hpp"
#include "magcal/detail/jacobi.hpp"

namespace magcal {
namespace detail {

/// Cholesky of a symmetric positive semi-definite matrix; when it is
/// numerically singular (noise-free data lie exactly on the ellipsoid, so
/// J^T J has a null vector) a ridge of a few ulps of its diagonal is added.
/// Noisy data are never touched.
template <class Mat>
Eigen::LLT<Mat> robust_llt(const Mat& A) {
  using Scalar = typename Mat::Scalar;
  Eigen::LLT<Mat> llt(A);
  const Scalar dmax = A.diagonal().cwiseAbs().maxCoeff();
  const Scalar tiny = Scalar(64) * Constants<Scalar>::eps() * dmax;
  bool good = llt.info() == Eigen::Success;
  if (good) {
    const Mat L = llt.matrixL();
    good = (L.diagonal().array().square() > tiny).all();
  }
  if (!good) {
    Mat Ar = A;
    Ar.diagonal().array() += tiny;
    llt.compute(Ar);
  }
  return llt;
}

/// Symmetric-definite pencil C x = mu R x with R positive semi-definite and C
/// symmetric: the eigenvector of the largest mu, normalised to x^T C x = 1.
/// R is factored with robust_llt (a ridge of a few ulps only when R is
/// numerically singular, as for noise-free data), then C~ = L^-1 C L^-T is
/// diagonalised (jacobi_eigen) and x = L^-T y. Returns false when no mu is positive.
template <class Scalar, int D>
bool largest_pencil_vector(const Eigen::Matrix<Scalar, D, D>& C,
                           const Eigen::Matrix<Scalar, D, D>& R,
                           Eigen::Matrix<Scalar, D, 1>& x) {
  using Mat = Eigen::Matrix<Scalar, D, D>;
  const auto llt = robust_llt<Mat>(R);
  if (llt.info() != Eigen::Success) return false;
  const Mat L = llt.matrixL();
  Mat Ct = L.template triangularView<Eigen::Lower>().solve(C);
  Ct = L.template triangularView<Eigen::Lower>().solve(Mat(Ct.transpose()));
  Ct = (Ct + Ct.transpose()).eval() / 2;
  Eigen::Matrix<Scalar, D, 1> ev = Eigen::Matrix<Scalar, D, 1>::Zero();
  Mat V = Mat::Identity();
  if (jacobi_eigen<Scalar, D>(Ct, ev, &V) < 0) return false;
  const Scalar mu = ev[D - 1];
  const Scalar mu_scale = ev.cwiseAbs().maxCoeff();
  if (!(mu > Constants<Scalar>::degenerate_tol() * mu_scale) || !std::isfinite(mu)) return false;
  x = L.transpose().template triangularView<Eigen::Upper>().solve(
      Eigen::Matrix<Scalar, D, 1>(V.col(D - 1)));
  const Scalar xcx = x.dot(C * x);
  if (!(xcx > 0) || !std::isfinite(xcx)) return false;
  x /= std::sqrt(xcx);
  return true;
}

/// argmin_y y^T S y subject to e^T y = 1 (one LDLT solve: y = S^-1 e /
/// e^T S^-1 e), the algebraic fit under a linear normalisation; false when
/// S is singular for it.
template <class Scalar, int D>
bool linear_constrained_minimum(const Eigen::Matrix<Scalar, D, D>& S,
                                const Eigen::Matrix<Scalar, D, 1>& e,
                                Eigen::Matrix<Scalar, D, 1>& y) {
  const Eigen::LDLT<Eigen::Matrix<Scalar, D, D>> ldlt(S);
  if (ldlt.info() != Eigen::Success) return false;
  y = ldlt.solve(e);
  const Scalar d = e.dot(y);
  if (!(std::abs(d) > 0) || !y.allFinite()) return false;
  y /= d;
  return true;
}

}  // namespace detail
}  // namespace magcal
