// magcal: the per-plane kernel of the reduced fast path (plane_fit.hpp,
// PlaneSolver), written once for L planes at a time on lane packs
// (simd.hpp): L = 1 is straight-line scalar code for one plane, L > 1
// vector-extension lanes across planes (structure of arrays). Every lane
// follows exactly the same operations whatever its neighbours do (per-lane
// convergence masks; the only horizontal operations decide whether a loop
// or an optional branch runs, never what a lane computes), so a plane's
// result does not depend on the batch it is evaluated in.
#pragma once

#include <cmath>
#include <limits>

#include "magcal/common.hpp"
#include "magcal/detail/simd.hpp"

// Full unrolling of the kernel's small fixed loops: g++ -O3 otherwise keeps
// the (i, j) loops of reduce() as loops, with the index tables on the stack
// and branches on i and j (measured: 450 -> 320 instructions for one plane).
#if defined(__GNUC__) || defined(__clang__)
#define MAGCAL_UNROLL _Pragma("GCC unroll 16")
#else
#define MAGCAL_UNROLL
#endif

namespace magcal {
namespace detail {

/// k-index permutation that maps a branch onto the z-branch: the x-branch
/// eliminates x from (X, Y, Z) = (y, z, x), the y-branch (X, Y, Z) = (x, z, y).
/// k^P_i = k_{kBranchPermutation[branch][i]}, indices into
/// [a b c d e f] = [x2 y2 z2 xy yz xz]; branch 0 = x, 1 = y, 2 = z.
inline constexpr int kBranchPermutation[3][6] = {
    {1, 2, 0, 4, 5, 3}, {0, 2, 1, 5, 4, 3}, {0, 1, 2, 3, 4, 5}};

/// The data-only inputs: R (Schur complement, 6x6) permuted for each branch
/// (kBranchPermutation), and k2 = K2 k1 for the ellipsoid test.
template <class Scalar>
struct PlaneKernelData {
  Scalar R[3][6][6];
  Scalar K2[4][6];
};

template <class Scalar, int L>
struct PlaneKernel {
  using P = Pack<Scalar, L>;
  using V = typename P::V;
  using M = typename P::M;

  /// Eq. 20: the branch of a normal (ties: z over y over x, as Plane::branch)
  /// and the slopes (p, q) of the eliminated coordinate over the other two.
  /// Returns -1 for an invalid normal.
  static MAGCAL_ALWAYS_INLINE int classify(Scalar nx, Scalar ny, Scalar nz, Scalar& p, Scalar& q) {
    // Branch-free selects (random normals make a branch unpredictable):
    // z: (e, u, v) = (z, x, y), y: (y, x, z), x: (x, y, z).
    const Scalar ax = std::abs(nx), ay = std::abs(ny), az = std::abs(nz);
    const bool bz = (az >= ax) & (az >= ay);
    const bool by = !bz & (ay >= ax);
    const int br = bz ? 2 : (by ? 1 : 0);
    const Scalar ne = bz ? nz : (by ? ny : nx);
    const Scalar nu = (bz | by) ? nx : ny;
    const Scalar nv = bz ? ny : nz;
    if (!(ne != 0) || !std::isfinite(nx) || !std::isfinite(ny) || !std::isfinite(nz)) return -1;
    p = -nu / ne;
    q = -nv / ne;
    return br;
  }

  /// classify() for L normals at once, lane-wise with the same numbers:
  /// bz / by mark the z- and y-branches (neither: x), ok the valid normals
  /// (p and q of the other lanes are meaningless).
  static MAGCAL_ALWAYS_INLINE void classify_lanes(V nx, V ny, V nz, V& p, V& q, M& bz, M& by,
                                                  M& ok) {
    const V ax = P::abs(nx), ay = P::abs(ny), az = P::abs(nz);
    bz = P::land(az >= ax, az >= ay);
    by = P::land(P::lnot(bz), ay >= ax);
    const V ne = P::select(bz, nz, P::select(by, ny, nx));
    const V nu = P::select(P::lor(bz, by), nx, ny);
    const V nv = P::select(bz, ny, nz);
    ok = P::land(ne != P::bc(Scalar(0)), P::land(P::finite(nx), P::land(P::finite(ny), P::finite(nz))));
    p = -nu / ne;
    q = -nv / ne;
  }

  /// The plane's reduction: in the permuted (z-branch) index order k1 =
  /// (a, b, c, d, e, f), w = (a, b, d) and z = (c, e, f) are the coordinates
  /// split by the constraint, (a, b, d) = w + Nw z; zz = L D L^T is the
  /// (z, z) block of R after that change of basis, wz its (w, z) block, and
  /// R~ = Rww - wz zz^-1 wz^T the 3x3 Schur complement onto w.
  struct Reduction {
    V p, q, pp, qq, pq2;
    V wz[3][3];
    V l10, l20, l21, id0, id1, id2;
    V Rt[3][3];
  };

  static MAGCAL_ALWAYS_INLINE void reduce(const PlaneKernelData<Scalar>& d, int br, V p, V q,
                                          Reduction& r) {
    const Scalar(&R)[6][6] = d.R[br];
    r.p = p, r.q = q;
    const V pp = p * p, qq = q * q, pq2 = Scalar(2) * p * q;
    r.pp = pp, r.qq = qq, r.pq2 = pq2;
    // w = (a, b, d) = (0, 1, 3), z = (c, e, f) = (2, 4, 5).
    // Nw = [[-pp, 0, -p], [-qq, -q, 0], [-pq2, -p, -q]]; wz = Rww Nw + Rwz.
    constexpr int wi[3] = {0, 1, 3}, zi[3] = {2, 4, 5};
    MAGCAL_UNROLL
    for (int i = 0; i < 3; ++i) {
      const Scalar r0 = R[wi[i]][0], r1 = R[wi[i]][1], r3 = R[wi[i]][3];
      r.wz[i][0] = R[wi[i]][2] - pp * r0 - qq * r1 - pq2 * r3;
      r.wz[i][1] = R[wi[i]][4] - q * r1 - p * r3;
      r.wz[i][2] = R[wi[i]][5] - p * r0 - q * r3;
    }
    // zz = Nw^T wz + Rwz^T Nw + Rzz (symmetric); column i of Nw^T c is
    // sum_k Nw[k][i] c[k].
    V zz[3][3];
    MAGCAL_UNROLL
    for (int i = 0; i < 3; ++i)
      MAGCAL_UNROLL
      for (int j = i; j < 3; ++j) {
        V a, b;
        const V c0 = r.wz[0][j], c1 = r.wz[1][j], c2 = r.wz[2][j];
        if (i == 0) a = -(pp * c0 + qq * c1 + pq2 * c2);
        else if (i == 1) a = -(q * c1 + p * c2);
        else a = -(p * c0 + q * c2);
        const Scalar e0 = R[wi[0]][zi[i]], e1 = R[wi[1]][zi[i]], e2 = R[wi[2]][zi[i]];
        if (j == 0) b = -(pp * e0 + qq * e1 + pq2 * e2);
        else if (j == 1) b = -(q * e1 + p * e2);
        else b = -(p * e0 + q * e2);
        zz[i][j] = a + b + R[zi[i]][zi[j]];
      }
    // LDL^T of zz (positive definite for non-degenerate data). The second
    // pivot comes from the leading 2x2 minor, m2 = d0 d1, so that 1/d0 and
    // 1/m2 are two independent divisions instead of two chained ones (the
    // pivots are the same numbers up to rounding; no 3x3 cofactors, whose
    // cancellations cost accuracy).
    const V d0 = zz[0][0];
    const V m2 = d0 * zz[1][1] - zz[0][1] * zz[0][1];
    const V id0 = Scalar(1) / d0;
    const V im2 = Scalar(1) / m2;
    const V l10 = zz[0][1] * id0, l20 = zz[0][2] * id0;
    const V d1 = m2 * id0;
    const V id1 = d0 * im2;
    const V l21 = (d0 * zz[1][2] - zz[0][1] * zz[0][2]) * im2;
    const V d2 = zz[2][2] - l20 * zz[0][2] - l21 * l21 * d1;
    const V id2 = Scalar(1) / d2;
    r.l10 = l10, r.l20 = l20, r.l21 = l21, r.id0 = id0, r.id1 = id1, r.id2 = id2;
    // Y = L^-1 wz^T (one column per row of wz); R~ = Rww - Y^T D^-1 Y.
    V y[3][3];
    MAGCAL_UNROLL
    for (int i = 0; i < 3; ++i) {
      y[i][0] = r.wz[i][0];
      y[i][1] = r.wz[i][1] - l10 * y[i][0];
      y[i][2] = r.wz[i][2] - l20 * y[i][0] - l21 * y[i][1];
    }
    MAGCAL_UNROLL
    for (int i = 0; i < 3; ++i)
      MAGCAL_UNROLL
      for (int j = i; j < 3; ++j) {
        r.Rt[i][j] = R[wi[i]][wi[j]] - (y[i][0] * y[j][0] * id0 + y[i][1] * y[j][1] * id1 +
                                        y[i][2] * y[j][2] * id2);
        if (j != i) r.Rt[j][i] = r.Rt[i][j];
      }
  }

  /// lambda: the one non-negative root of det(R~ - lambda D) = 0,
  /// D = [[0 2 0] [2 0 0] [0 0 -1]] (docs/math.md, "Reduced 3x3 form").
  static MAGCAL_ALWAYS_INLINE V lambda(const Reduction& r, M ok) {
    const auto& Rt = r.Rt;
    const V adj01 = Rt[0][2] * Rt[1][2] - Rt[0][1] * Rt[2][2];
    const V adj22 = Rt[0][0] * Rt[1][1] - Rt[0][1] * Rt[0][1];
    const V det = Rt[0][0] * (Rt[1][1] * Rt[2][2] - Rt[1][2] * Rt[1][2]) -
                  Rt[0][1] * (Rt[0][1] * Rt[2][2] - Rt[1][2] * Rt[0][2]) +
                  Rt[0][2] * (Rt[0][1] * Rt[1][2] - Rt[1][1] * Rt[0][2]);
    const V a2 = Rt[2][2] - Rt[0][1];
    const V a1 = adj01 - Scalar(0.25) * adj22;
    const V a0 = Scalar(-0.25) * det;
    // det(R~ - lambda D) has one root >= 0 (lambda) and two negative ones.
    // When a2 >= 0 and a1 > 0 (always, unless lambda is as large as the
    // other roots) the cubic is convex and increasing on [0, inf) with
    // f(0) = a0 <= 0, so Newton's first step from 0, -a0 / a1, lands at or
    // above lambda, a relative error of order lambda / |other roots|. (The
    // root of the quadratic part, closer still, costs a square root, which
    // measured slower in the batched path than the Newton step it saves.)
    // Otherwise start at the Laguerre-Samuelson upper bound on all roots
    // (computed only when some lane needs it: it costs a square root).
    // Either way Newton's steps then decrease monotonically to lambda.
    const Scalar eps = Constants<Scalar>::eps();
    const V zero = P::bc(Scalar(0));
    const M good = P::land(P::land(a2 >= zero, a1 > zero), a0 <= zero);
    V x = -a0 / a1;
    // In double, Newton's first step from x0 = -a0 / a1 in closed form,
    // x1 = x0 (2 a0^2 - a0 a1 a2 + a1^3) / (3 a0^2 - 2 a0 a1 a2 + a1^3)
    // (f(x0) = x0^2 (x0 + a2), since a1 x0 + a0 = 0): its division runs in
    // parallel with x0's instead of after it, which saves one dependent
    // step of the iteration below. Both polynomials are sums of
    // non-negative terms when `good` holds (no cancellation); lanes where
    // the denominator is not a positive finite number keep x0. Not in
    // float, where one Newton step from x0 usually converges already.
    if (sizeof(Scalar) == 8) {
      const V a0s = a0 * a0, a012 = a0 * a1 * a2, a1c = a1 * a1 * a1;
      const V num = Scalar(2) * a0s - a012 + a1c;
      const V den = Scalar(3) * a0s - Scalar(2) * a012 + a1c;
      const M use = P::land(P::land(good, den > zero), P::finite(den));
      x = P::select(use, x * (num / den), x);
    }
    const M need = P::land(ok, P::lnot(good));
    if (P::any(need)) {
      const V disc = P::max(a2 * a2 - Scalar(3) * a1, zero);
      V bound = -a2 / Scalar(3) + Scalar(2) / Scalar(3) * P::sqrt(disc);
      bound += (P::abs(bound) + P::abs(a2)) * (Scalar(16) * eps);
      x = P::select(good, x, bound);
    }
    M done = P::lnot(ok);
    for (int it = 0; it < 100 && !P::all(done); ++it) {
      const V f = ((x + a2) * x + a1) * x + a0;
      const V df = (Scalar(3) * x + Scalar(2) * a2) * x + a1;
      const V d2f = Scalar(6) * x + Scalar(2) * a2;
      const V step = f / df;
      const M stop = P::lor(P::lnot(df > zero), P::lnot(step > zero));
      const M upd = P::land(P::lnot(done), P::lnot(stop));
      x = P::select(upd, x - step, x);
      // Converged when the step was below 4 eps |x|, or when the error it
      // leaves, |f''| step^2 / (2 f') by Newton's quadratic convergence (f''
      // at the old x bounds it on [lambda, x]), is: then no confirming step.
      const V tol = (Scalar(4) * eps) * P::abs(x);
      const M conv = P::lor(step <= tol, P::abs(d2f) * step * step <= Scalar(2) * tol * df);
      done = P::lor(P::lor(done, stop), P::land(upd, conv));
    }
    return P::select(ok, x, P::bc(std::numeric_limits<Scalar>::quiet_NaN()));
  }

  /// k1 (in the caller's, un-permuted order [a b c d e f]) of the solution
  /// for `lambda`, up to scale: w is the null vector of R~ - lambda D (the
  /// largest cross product of two rows), z = -zz^-1 wz^T w. Also returns w.
  static MAGCAL_ALWAYS_INLINE void solution(const Reduction& r, int br, V lambda, V (&k1)[6],
                                            V (&w)[3]) {
    V Q[3][3];
    MAGCAL_UNROLL
    for (int i = 0; i < 3; ++i)
      MAGCAL_UNROLL
      for (int j = 0; j < 3; ++j) Q[i][j] = r.Rt[i][j];
    Q[0][1] -= Scalar(2) * lambda;
    Q[1][0] -= Scalar(2) * lambda;
    Q[2][2] += lambda;
    V c0[3], c1[3], c2[3];
    auto cross = [&](int a, int b, V* out) {
      out[0] = Q[a][1] * Q[b][2] - Q[a][2] * Q[b][1];
      out[1] = Q[a][2] * Q[b][0] - Q[a][0] * Q[b][2];
      out[2] = Q[a][0] * Q[b][1] - Q[a][1] * Q[b][0];
    };
    cross(0, 1, c0);
    cross(0, 2, c1);
    cross(1, 2, c2);
    const V n0 = c0[0] * c0[0] + c0[1] * c0[1] + c0[2] * c0[2];
    const V n1 = c1[0] * c1[0] + c1[1] * c1[1] + c1[2] * c1[2];
    const V n2 = c2[0] * c2[0] + c2[1] * c2[1] + c2[2] * c2[2];
    const M u1 = n1 > n0, u2 = n2 > P::max(n0, n1);
    MAGCAL_UNROLL
    for (int k = 0; k < 3; ++k) w[k] = P::select(u2, c2[k], P::select(u1, c1[k], c0[k]));
    // z = -zz^-1 wz^T w (zz = L D L^T).
    V v[3];
    MAGCAL_UNROLL
    for (int j = 0; j < 3; ++j) v[j] = r.wz[0][j] * w[0] + r.wz[1][j] * w[1] + r.wz[2][j] * w[2];
    V t0 = v[0], t1 = v[1] - r.l10 * t0, t2 = v[2] - r.l20 * t0 - r.l21 * t1;
    t0 = t0 * r.id0, t1 = t1 * r.id1, t2 = t2 * r.id2;
    const V z2 = -t2;
    const V z1 = -t1 - r.l21 * z2;
    const V z0 = -t0 - r.l10 * z1 - r.l20 * z2;
    // (a, b, d) = w + Nw z in the permuted order, then un-permute.
    const V kp[6] = {w[0] - r.pp * z0 - r.p * z2, w[1] - r.qq * z0 - r.q * z1, z0,
                     w[2] - r.pq2 * z0 - r.p * z1 - r.q * z2, z1, z2};
    MAGCAL_UNROLL
    for (int i = 0; i < 6; ++i) k1[kBranchPermutation[br][i]] = kp[i];
  }

  /// Whether the solution k1 (any scale, k2 = K2 k1) is a real ellipsoid
  /// (H > 0 and r^2 > 0) and lambda is finite.
  static MAGCAL_ALWAYS_INLINE M ellipsoid_test(const PlaneKernelData<Scalar>& d, const V (&k1)[6],
                                               V lambda) {
    V g[4];
    MAGCAL_UNROLL
    for (int r = 0; r < 4; ++r)
      g[r] = d.K2[r][0] * k1[0] + d.K2[r][1] * k1[1] + d.K2[r][2] * k1[2] + d.K2[r][3] * k1[3] +
             d.K2[r][4] * k1[4] + d.K2[r][5] * k1[5];
    // H = [[a, d/2, f/2], [d/2, b, e/2], [f/2, e/2, c]], sign so trace > 0.
    const V sgn = P::select(k1[0] + k1[1] + k1[2] < P::bc(Scalar(0)), P::bc(Scalar(-1)),
                            P::bc(Scalar(1)));
    const V h00 = sgn * k1[0], h11 = sgn * k1[1], h22 = sgn * k1[2];
    const V hs = Scalar(0.5) * sgn;
    const V h01 = hs * k1[3], h12 = hs * k1[4], h02 = hs * k1[5];
    const V gx = sgn * g[0], gy = sgn * g[1], gz = sgn * g[2], l0 = sgn * g[3];
    const V m2 = h00 * h11 - h01 * h01;
    const V A00 = h11 * h22 - h12 * h12, A01 = h02 * h12 - h01 * h22,
            A02 = h01 * h12 - h11 * h02, A11 = h00 * h22 - h02 * h02,
            A12 = h01 * h02 - h00 * h12;
    const V det = h00 * A00 + h01 * A01 + h02 * A02;
    // r^2 det = g^T adj(H) g / 4 - l det.
    const V gAg = gx * (A00 * gx + A01 * gy + A02 * gz) + gy * (A01 * gx + A11 * gy + A12 * gz) +
                  gz * (A02 * gx + A12 * gy + m2 * gz);
    const V r2det = Scalar(0.25) * gAg - l0 * det;
    const V zero = P::bc(Scalar(0));
    return P::land(P::land(P::land(h00 > zero, m2 > zero), P::land(det > zero, r2det > zero)),
                   P::finite(lambda));
  }

  /// lambda of Eq. 21 for L planes of one branch `br` with slopes (p, q)
  /// (classify), in conditioned units. If `valid` is given, also tests
  /// whether each plane's solution is a real ellipsoid (H > 0, r^2 > 0).
  static MAGCAL_ALWAYS_INLINE V run(const PlaneKernelData<Scalar>& d, int br, V p, V q,
                                    M* valid = nullptr) {
    const M ok = P::land(P::finite(p), P::finite(q));
    Reduction r;
    reduce(d, br, p, q, r);
    const V lam = lambda(r, ok);
    if (valid) {
      V k1[6], w[3];
      solution(r, br, lam, k1, w);
      *valid = P::land(ok, ellipsoid_test(d, k1, lam));
    }
    return lam;
  }
};

}  // namespace detail
}  // namespace magcal
