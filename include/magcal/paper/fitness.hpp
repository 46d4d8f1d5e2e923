// magcal: fitness functions for the plane search (Eq. 22-23).
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "magcal/model.hpp"
#include "magcal/paper/plane_solver.hpp"

namespace magcal {

/// True when conditioned coefficients k describe a real ellipsoid
/// (H positive definite, r^2 = b^T H b - l > 0), without building G.
template <class Scalar>
bool is_real_ellipsoid(const Vector10<Scalar>& k_in) {
  Vector10<Scalar> k = k_in;
  if (k[0] + k[1] + k[2] < 0) k = -k;
  const Matrix3<Scalar> H = quadric_H<Scalar>(k);
  // Leading principal minors (Sylvester's criterion).
  const Scalar m1 = H(0, 0);
  const Scalar m2 = H(0, 0) * H(1, 1) - H(0, 1) * H(0, 1);
  const Scalar det = H.determinant();
  if (!(m1 > 0 && m2 > 0 && det > 0)) return false;
  const Vector3<Scalar> g = k.template segment<3>(6);
  // r^2 = b^T H b - l with b = -H^-1 g / 2  =>  r^2 = g^T H^-1 g / 4 - l.
  const Matrix3<Scalar> adj = H.inverse() * det;
  const Scalar r2 = g.dot(adj * g) / (4 * det) - k[9];
  return r2 > 0 && std::isfinite(r2);
}

/// The paper's fitness, Eq. 22-23, as magcal reads them (docs/math.md,
/// "Fitness and penalty"): S = 1 / lambda_hat for a plane whose constrained
/// solution is a real ellipsoid, where lambda_hat = lambda / (N rho^4) is
/// lambda per sample relative to the fourth power of the RMS radius rho of
/// the samples about their mean (lambda scales as units^4), so S does not
/// depend on the units or on N; S = -penalty (500, Eq. 23 with p = -1) for a
/// plane with no admissible solution. A larger S is better. On noise-free
/// data lambda is 0 up to rounding (it can come out at -1e-14): values
/// within rounding of 0 count as that floor, not as inadmissible.
template <class Scalar>
class PaperFitness {
 public:
  static constexpr double kPenalty = 500.0;

  explicit PaperFitness(const PlaneSolver<Scalar>& solver, bool require_ellipsoid = true)
      : solver_(&solver), require_ellipsoid_(require_ellipsoid) {
    const Matrix10<Scalar>& S = solver.scatter();
    const Scalar n = static_cast<Scalar>(solver.count() > 0 ? solver.count() : 1);
    const Scalar rho2 = (S(0, 9) + S(1, 9) + S(2, 9)) / n;  // samples are centred
    inv_n_ = Scalar(1) / (n * rho2 * rho2);
    floor_ = Scalar(64) * Constants<Scalar>::eps() * solver.schur().trace();
  }

  double operator()(const Eigen::Vector3d& genes) const {
    double out;
    evaluate(&genes, &out, 1);
    return out;
  }

  /// Batch form used by the GA: S for n individuals through the vectorised
  /// kernel (PlaneSolver::lambda_batch), in chunks on the stack. No heap.
  void evaluate(const Eigen::Vector3d* genes, double* out, int n) const {
    constexpr int kB = 256;
    Scalar lam[kB];
    bool ok[kB];
    for (int s = 0; s < n; s += kB) {
      const int m = n - s < kB ? n - s : kB;
      solver_->lambda_batch(genes + s, lam, m, require_ellipsoid_ ? ok : nullptr);
      for (int l = 0; l < m; ++l) {
        const bool good =
            lam[l] > -floor_ && std::isfinite(lam[l]) && (!require_ellipsoid_ || ok[l]);
        const Scalar lv = lam[l] > floor_ ? lam[l] : floor_;
        out[s + l] = good ? 1.0 / static_cast<double>(lv * inv_n_) : -kPenalty;
      }
    }
  }

 private:
  const PlaneSolver<Scalar>* solver_;
  bool require_ellipsoid_;
  Scalar inv_n_ = 1;   // 1 / (N rho^4)
  Scalar floor_ = 0;   // rounding level of lambda
};

}  // namespace magcal
