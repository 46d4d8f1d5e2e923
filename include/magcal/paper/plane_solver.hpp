// magcal: the plane-constrained ellipsoid fit J^T J k = lambda M k, k^T M k = 1
// (Eq. 21), solved two ways: a 10x10 reference and a reduced 3x3 fast path.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstring>
#include <limits>

#include "magcal/common.hpp"
#include "magcal/detail/linalg.hpp"
#include "magcal/detail/plane_kernel.hpp"
#include "magcal/model.hpp"
#include "magcal/paper/plane.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// The solution of Eq. 21 for one plane, in conditioned units (see
/// ConditionedScatter): k with k^T M k = 1 and lambda = k^T J^T J k.
template <class Scalar>
struct PlaneSolution {
  Vector10<Scalar> k = Vector10<Scalar>::Zero();
  Scalar lambda = std::numeric_limits<Scalar>::quiet_NaN();
  Plane<Scalar> plane;
};


/// Reference path: the 10x10 generalized eigenproblem of Eq. 21, with M
/// built from the explicit branch formulas (plane.hpp). Written as
/// M k = mu J^T J k (J^T J is positive definite for noisy non-degenerate
/// data), whose one positive eigenvalue is mu = 1/lambda.
template <class Scalar>
Result<PlaneSolution<Scalar>> solve_plane_reference(const ConditionedScatter<Scalar>& cs,
                                                    const Plane<Scalar>& plane) {
  if (!plane.valid())
    return make_error(ErrorCode::invalid_argument, "the plane normal must be finite and non-zero");
  const Matrix10<Scalar> M = constraint_matrix(plane);
  const auto llt = detail::robust_llt<Matrix10<Scalar>>(cs.S);
  if (llt.info() != Eigen::Success)
    return make_error(ErrorCode::degenerate,
                      "J^T J is not positive semi-definite: the samples do not determine a "
                      "quadric; rotate the sensor through more orientations");
  const Matrix10<Scalar> L = llt.matrixL();
  // C = L^-1 M L^-T, symmetric; M k = mu L L^T k  <=>  C y = mu y, k = L^-T y.
  Matrix10<Scalar> C = L.template triangularView<Eigen::Lower>().solve(M);
  C = L.template triangularView<Eigen::Lower>().solve(Matrix10<Scalar>(C.transpose()));
  C = (C + C.transpose()).eval() / 2;
  Eigen::SelfAdjointEigenSolver<Matrix10<Scalar>> es(C);
  if (es.info() != Eigen::Success)
    return make_error(ErrorCode::no_positive_eigenvalue, "the eigen solver did not converge");
  const Scalar mu = es.eigenvalues()[9];
  const Scalar mu_scale = es.eigenvalues().cwiseAbs().maxCoeff();
  if (!(mu > Constants<Scalar>::degenerate_tol() * mu_scale) || !std::isfinite(mu))
    return make_error(ErrorCode::no_positive_eigenvalue, "the pencil has no positive eigenvalue");
  Vector10<Scalar> k =
      L.transpose().template triangularView<Eigen::Upper>().solve(es.eigenvectors().col(9));
  const Scalar kmk = k.dot(M * k);
  if (!(kmk > 0))
    return make_error(ErrorCode::no_positive_eigenvalue, "k^T M k is not positive");
  k /= std::sqrt(kmk);
  PlaneSolution<Scalar> sol;
  sol.k = k;
  sol.lambda = k.dot(cs.S * k);
  sol.plane = plane;
  return sol;
}

/// Fast path for Eq. 21. The constraint touches only the second-order part
/// k1 = (a..f) of k, so the linear part k2 = (h, i, j, l) is eliminated once
/// per data set: k2 = -S22^-1 S21 k1 and R = S11 - S12 S22^-1 S21 (Schur
/// complement). For a plane, (A, B, C) = w = T k1 (Eq. 10) and every k1 is
/// k1 = E w + N z with N a basis of null(T) (the coefficients c, e, f, given
/// w, fix a, b, d). Minimising k1^T R k1 over z for fixed w leaves a 3x3
/// matrix R~ (another Schur complement), and Eq. 21 becomes the 3x3 pencil
/// R~ w = lambda D w with 4AB - C^2 = w^T D w. Its characteristic cubic has
/// one non-negative root (the others are negative): lambda, found by Newton's
/// method. No matrix is inverted but the well-conditioned N^T R N, so noise-
/// free data (R singular, lambda = 0) are solved as accurately as noisy data.
/// Per plane this is a few hundred flops, independent of N, with no heap
/// allocation. The x- and y-branches are the z-branch on permuted axes.
template <class Scalar>
class PlaneSolver {
 public:
  PlaneSolver() = default;

  /// Precomputes the data-only parts. Fails on degenerate data.
  static Result<PlaneSolver> create(const ConditionedScatter<Scalar>& cs) {
    PlaneSolver ps;
    ps.S_ = cs.S;
    ps.n_ = cs.n;
    const Matrix6<Scalar> S11 = cs.S.template topLeftCorner<6, 6>();
    const Eigen::Matrix<Scalar, 4, 6> S21 = cs.S.template bottomLeftCorner<4, 6>();
    const Eigen::Matrix<Scalar, 4, 4> S22 = cs.S.template bottomRightCorner<4, 4>();
    Eigen::LLT<Eigen::Matrix<Scalar, 4, 4>> l22(S22);
    if (l22.info() != Eigen::Success || !S11.allFinite())
      return make_error(ErrorCode::degenerate,
                        "the samples span only a plane: a 3-D calibration is not determined");
    ps.K2_ = -l22.solve(S21);
    ps.R_ = S11 + S21.transpose() * ps.K2_;
    ps.R_ = (ps.R_ + ps.R_.transpose()).eval() / 2;
    if (!ps.R_.allFinite())
      return make_error(ErrorCode::numerical_range,
                        "the reduced scatter matrix overflows this floating-point type; use double");
    // One table (detail::kBranchPermutation), indexed directly: a loop
    // through per-branch pointers to static arrays came out wrong for the
    // y-branch in a g++ 12 -O2 -march=native (AVX-512) build (not reduced).
    for (int b = 0; b < 3; ++b)
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j)
          ps.kd_.R[b][i][j] =
              ps.R_(detail::kBranchPermutation[b][i], detail::kBranchPermutation[b][j]);
    for (int r = 0; r < 4; ++r)
      for (int i = 0; i < 6; ++i) ps.kd_.K2[r][i] = ps.K2_(r, i);
    return ps;
  }

  /// Planes evaluated together by lambda_batch: one vector register of
  /// lanes on this target (detail/simd.hpp), 1 without vector extensions.
  static constexpr int kBatch = detail::simd_lanes<Scalar>();

  /// lambda of Eq. 21 for the plane with normal (a, b, g) (Eq. 18, branch of
  /// Eq. 20), in conditioned units. NaN for an invalid normal.
  Scalar lambda(const Vector3<Scalar>& normal) const {
    using K = detail::PlaneKernel<Scalar, 1>;
    Scalar p = 0, q = 0;
    const int br = K::classify(normal[0], normal[1], normal[2], p, q);
    if (br < 0) return std::numeric_limits<Scalar>::quiet_NaN();
    return K::run(kd_, br, p, q);
  }

  /// Whether the plane's constrained solution is a real ellipsoid.
  bool admissible(const Vector3<Scalar>& normal) const {
    using K = detail::PlaneKernel<Scalar, 1>;
    Scalar p = 0, q = 0;
    const int br = K::classify(normal[0], normal[1], normal[2], p, q);
    if (br < 0) return false;
    bool ok = false;
    K::run(kd_, br, p, q, &ok);
    return ok;
  }

  /// lambda (and optionally whether the solution is a real ellipsoid) for
  /// `count` normals. Planes are grouped by Eq. 20 branch and evaluated
  /// kBatch at a time across SIMD lanes; every plane's result is the same
  /// whatever its neighbours or its position (lane-wise operations only).
  /// No heap. It equals lambda() bit for bit unless the compiler contracts
  /// a * b + c into FMAs (e.g. g++ with -march=native on an FMA machine),
  /// which it may do differently in the scalar and the vector code: then
  /// the two agree to rounding (about 1e-13 relative in double).
  template <class NormalScalar>
  void lambda_batch(const Eigen::Matrix<NormalScalar, 3, 1>* normals, Scalar* out, int count,
                    bool* valid = nullptr) const {
    using K = detail::PlaneKernel<Scalar, kBatch>;
    using V = typename K::V;
    using Mk = typename K::M;
    constexpr int L = kBatch;
    constexpr int kChunk = 256;
    // Per chunk: classify L normals at a time across lanes, sort the valid
    // ones by branch into packed slope arrays (padded with the valid plane
    // p = q = 0 to a multiple of L), run the kernel on contiguous lanes.
    int idx[3][kChunk];
    Scalar ps[3][kChunk + L], qs[3][kChunk + L];
    for (int c0 = 0; c0 < count; c0 += kChunk) {
      const int m = count - c0 < kChunk ? count - c0 : kChunk;
      int cnt[3] = {0, 0, 0};
      for (int s = 0; s < m; s += L) {
        const int g = m - s < L ? m - s : L;
        // Unused tail lanes get the valid normal (0, 0, 1).
        V nx = K::P::bc(Scalar(0)), ny = K::P::bc(Scalar(0)), nz = K::P::bc(Scalar(1)), p, q;
        for (int l = 0; l < g; ++l) {
          const auto& n = normals[c0 + s + l];
          K::P::set(nx, l, static_cast<Scalar>(n[0]));
          K::P::set(ny, l, static_cast<Scalar>(n[1]));
          K::P::set(nz, l, static_cast<Scalar>(n[2]));
        }
        Mk bz, by, ok;
        K::classify_lanes(nx, ny, nz, p, q, bz, by, ok);
        // The branch of each lane (-1: invalid normal) as a small number
        // in a vector of Scalar: one store, then plain loads per lane
        // (reading mask lanes one by one is slow).
        using PK = typename K::P;
        const V code = PK::select(ok, PK::select(bz, PK::bc(Scalar(2)),
                                                 PK::select(by, PK::bc(Scalar(1)), PK::bc(Scalar(0)))),
                                  PK::bc(Scalar(-1)));
        Scalar pa[L], qa[L], ca[L];
        std::memcpy(pa, &p, sizeof pa);
        std::memcpy(qa, &q, sizeof qa);
        std::memcpy(ca, &code, sizeof ca);
        for (int l = 0; l < g; ++l) {
          const int br = static_cast<int>(ca[l]);
          if (br < 0) {
            out[c0 + s + l] = std::numeric_limits<Scalar>::quiet_NaN();
            if (valid) valid[c0 + s + l] = false;
            continue;
          }
          idx[br][cnt[br]] = c0 + s + l;
          ps[br][cnt[br]] = pa[l];
          qs[br][cnt[br]] = qa[l];
          ++cnt[br];
        }
      }
      for (int br = 0; br < 3; ++br) {
        for (int l = 0; l < L; ++l) ps[br][cnt[br] + l] = qs[br][cnt[br] + l] = Scalar(0);
        for (int s = 0; s < cnt[br]; s += L) {
          const int g = cnt[br] - s < L ? cnt[br] - s : L;
          V p, q;
          std::memcpy(&p, &ps[br][s], sizeof p);
          std::memcpy(&q, &qs[br][s], sizeof q);
          Mk okv{};
          const V lam = K::run(kd_, br, p, q, valid ? &okv : nullptr);
          Scalar la[L];
          std::memcpy(la, &lam, sizeof la);
          for (int l = 0; l < g; ++l) out[idx[br][s + l]] = la[l];
          if (valid) {
            const V okf = K::P::select(okv, K::P::bc(Scalar(1)), K::P::bc(Scalar(0)));
            Scalar va[L];
            std::memcpy(va, &okf, sizeof va);
            for (int l = 0; l < g; ++l) valid[idx[br][s + l]] = va[l] != Scalar(0);
          }
        }
      }
    }
  }

  /// Full solution (k, lambda) for a plane, in conditioned units: the
  /// kernel's reduction and lambda (the same numbers lambda() gives), its
  /// null vector w of R~ - lambda D scaled to w^T D w = 4AB - C^2 = 1, and
  /// k2 = K2 k1.
  Result<PlaneSolution<Scalar>> solve(const Plane<Scalar>& plane) const {
    using K = detail::PlaneKernel<Scalar, 1>;
    Scalar p = 0, q = 0;
    const int br = K::classify(plane.normal[0], plane.normal[1], plane.normal[2], p, q);
    if (br < 0)
      return make_error(ErrorCode::invalid_argument, "the plane normal must be finite and non-zero");
    typename K::Reduction r;
    K::reduce(kd_, br, p, q, r);
    const Scalar lam = K::lambda(r, std::isfinite(p) && std::isfinite(q));
    if (!std::isfinite(lam))
      return make_error(ErrorCode::no_positive_eigenvalue, "the reduced cubic has no real root");
    Scalar k1[6], w[3];
    K::solution(r, br, lam, k1, w);
    const Scalar wdw = 4 * w[0] * w[1] - w[2] * w[2];
    if (!(wdw > 0) || !std::isfinite(wdw))
      return make_error(ErrorCode::no_positive_eigenvalue, "k^T M k is not positive");
    const Scalar s = Scalar(1) / std::sqrt(wdw);
    PlaneSolution<Scalar> sol;
    for (int i = 0; i < 6; ++i) sol.k[i] = k1[i] * s;
    sol.k.template tail<4>() = K2_ * sol.k.template head<6>();
    if (!sol.k.allFinite())
      return make_error(ErrorCode::no_positive_eigenvalue, "the reduced system is singular");
    sol.lambda = lam;
    sol.plane = plane;
    return sol;
  }

  /// The Schur complement R = S11 - S12 S22^-1 S21 (6x6).
  const Matrix6<Scalar>& schur() const { return R_; }
  /// k2 = linear_map() * k1.
  const Eigen::Matrix<Scalar, 4, 6>& linear_map() const { return K2_; }
  const Matrix10<Scalar>& scatter() const { return S_; }
  std::int64_t count() const { return n_; }

 private:
  Matrix10<Scalar> S_ = Matrix10<Scalar>::Zero();
  Matrix6<Scalar> R_ = Matrix6<Scalar>::Zero();
  Eigen::Matrix<Scalar, 4, 6> K2_ = Eigen::Matrix<Scalar, 4, 6>::Zero();
  detail::PlaneKernelData<Scalar> kd_{};
  std::int64_t n_ = 0;
};

}  // namespace magcal
