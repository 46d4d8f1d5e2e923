// magcal: a minimal lane-pack abstraction for the plane kernel
// (plane_kernel.hpp). Pack<Scalar, 1> is plain scalar code; Pack<Scalar, L>
// for L > 1 is a GCC/Clang vector extension type (__attribute__((vector_size))),
// which the compiler maps onto whatever the target has (SSE2, AVX2,
// AVX-512, NEON) and splits or scalarises otherwise. Every operation is
// lane-wise; horizontal reductions (any/all) are only used for loop control.
// Compilers without vector extensions (MSVC) use one lane (kLanes = 1).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>

#if (defined(__GNUC__) || defined(__clang__)) && !defined(MAGCAL_NO_VECTOR_EXTENSIONS)
#define MAGCAL_VECTOR_EXTENSIONS 1
#endif

#if defined(__GNUC__) || defined(__clang__)
#define MAGCAL_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define MAGCAL_ALWAYS_INLINE inline
#endif

namespace magcal {
namespace detail {

/// Bytes of the target's widest vector register the kernel uses.
#if defined(__AVX512F__)
constexpr int kSimdBytes = 64;
#elif defined(__AVX__)
constexpr int kSimdBytes = 32;
#else
constexpr int kSimdBytes = 16;  // SSE2, NEON, or scalarised by the compiler
#endif

/// Planes evaluated together by the batched kernel for this Scalar: one
/// vector register of lanes (1 without vector extensions).
template <class Scalar>
constexpr int simd_lanes() {
#ifdef MAGCAL_VECTOR_EXTENSIONS
  return kSimdBytes / static_cast<int>(sizeof(Scalar));
#else
  return 1;
#endif
}

template <class Scalar, int L, class = void>
struct Pack;

/// One lane: plain scalars and bools.
template <class Scalar>
struct Pack<Scalar, 1> {
  using V = Scalar;
  using M = bool;
  static MAGCAL_ALWAYS_INLINE V bc(Scalar x) { return x; }
  static MAGCAL_ALWAYS_INLINE V select(M m, V a, V b) { return m ? a : b; }
  static MAGCAL_ALWAYS_INLINE M land(M a, M b) { return a && b; }
  static MAGCAL_ALWAYS_INLINE M lor(M a, M b) { return a || b; }
  static MAGCAL_ALWAYS_INLINE M lnot(M a) { return !a; }
  static MAGCAL_ALWAYS_INLINE bool any(M a) { return a; }
  static MAGCAL_ALWAYS_INLINE bool all(M a) { return a; }
  static MAGCAL_ALWAYS_INLINE V abs(V x) { return std::abs(x); }
  static MAGCAL_ALWAYS_INLINE V max(V a, V b) { return a > b ? a : b; }
  static MAGCAL_ALWAYS_INLINE V sqrt(V x) { return std::sqrt(x); }
  static MAGCAL_ALWAYS_INLINE M finite(V x) { return std::abs(x) <= std::numeric_limits<Scalar>::max(); }
  static MAGCAL_ALWAYS_INLINE Scalar get(V v, int) { return v; }
  static MAGCAL_ALWAYS_INLINE bool get(M m, int) { return m; }
  static MAGCAL_ALWAYS_INLINE void set(V& v, int, Scalar x) { v = x; }
};

#ifdef MAGCAL_VECTOR_EXTENSIONS
/// L lanes in one vector extension type; masks are integer vectors of the
/// same width (all bits set = true), as the comparison operators give them.
template <class Scalar, int L>
struct Pack<Scalar, L, std::enable_if_t<(L > 1)>> {
  using I = std::conditional_t<sizeof(Scalar) == 8, std::int64_t, std::int32_t>;
  typedef Scalar V __attribute__((vector_size(sizeof(Scalar) * L)));
  typedef I M __attribute__((vector_size(sizeof(Scalar) * L)));
  static MAGCAL_ALWAYS_INLINE V bc(Scalar x) { return V{} + x; }
  static MAGCAL_ALWAYS_INLINE V select(M m, V a, V b) {
    return (V)(((M)a & m) | ((M)b & ~m));
  }
  static MAGCAL_ALWAYS_INLINE M land(M a, M b) { return a & b; }
  static MAGCAL_ALWAYS_INLINE M lor(M a, M b) { return a | b; }
  static MAGCAL_ALWAYS_INLINE M lnot(M a) { return ~a; }
  static MAGCAL_ALWAYS_INLINE bool any(M a) {
    I r = 0;
    for (int l = 0; l < L; ++l) r |= a[l];
    return r != 0;
  }
  static MAGCAL_ALWAYS_INLINE bool all(M a) {
    I r = ~I(0);
    for (int l = 0; l < L; ++l) r &= a[l];
    return r != 0;
  }
  static MAGCAL_ALWAYS_INLINE V abs(V x) {
    const M mag = (M{} + ~I(0)) & ~(M{} + std::numeric_limits<I>::min());
    return (V)((M)x & mag);
  }
  static MAGCAL_ALWAYS_INLINE V max(V a, V b) { return select(a > b, a, b); }
  static MAGCAL_ALWAYS_INLINE V sqrt(V x) {
    for (int l = 0; l < L; ++l) x[l] = std::sqrt(x[l]);
    return x;
  }
  static MAGCAL_ALWAYS_INLINE M finite(V x) { return abs(x) <= std::numeric_limits<Scalar>::max(); }
  static MAGCAL_ALWAYS_INLINE Scalar get(V v, int l) { return v[l]; }
  static MAGCAL_ALWAYS_INLINE bool get(M m, int l) { return m[l] != 0; }
  static MAGCAL_ALWAYS_INLINE void set(V& v, int l, Scalar x) { v[l] = x; }
};
#endif

/// 64-bit unsigned integer lanes next to Pack<double, L> (the same register
/// width; comparisons give Pack<double, L>::M masks): the GA's random
/// number generation and index arithmetic across children (ga.hpp).
/// Integer arithmetic is exact, so lanes give the scalar results bit for bit.
template <int L, class = void>
struct UPack;

template <int L>
struct UPack<L, std::enable_if_t<(L == 1)>> {
  using U = std::uint64_t;
  using V = double;
  using M = bool;
  static MAGCAL_ALWAYS_INLINE U bc(std::uint64_t x) { return x; }
  static MAGCAL_ALWAYS_INLINE U iota() { return 0; }
  static MAGCAL_ALWAYS_INLINE U select(M m, U a, U b) { return m ? a : b; }
  /// The double whose bit pattern is u.
  static MAGCAL_ALWAYS_INLINE V as_double(U u) {
    V d;
    std::memcpy(&d, &u, sizeof d);
    return d;
  }
  /// The bit pattern of d.
  static MAGCAL_ALWAYS_INLINE U bits(V d) {
    U u;
    std::memcpy(&u, &d, sizeof u);
    return u;
  }
  static MAGCAL_ALWAYS_INLINE V gather(const double* base, U idx, std::size_t stride = 1) {
    return base[idx * stride];
  }
  static MAGCAL_ALWAYS_INLINE std::uint64_t get(U u, int) { return u; }
};

#ifdef MAGCAL_VECTOR_EXTENSIONS
template <int L>
struct UPack<L, std::enable_if_t<(L > 1)>> {
  // (A dependent element type: g++ drops a dependent vector_size on a
  // non-dependent one.)
  using E = std::conditional_t<(L > 1), std::uint64_t, void>;
  typedef E U __attribute__((vector_size(8 * L)));
  using V = typename Pack<double, L>::V;
  using M = typename Pack<double, L>::M;
  static MAGCAL_ALWAYS_INLINE U bc(std::uint64_t x) { return U{} + x; }
  static MAGCAL_ALWAYS_INLINE U iota() {
    U u{};
    for (int l = 0; l < L; ++l) u[l] = static_cast<std::uint64_t>(l);
    return u;
  }
  static MAGCAL_ALWAYS_INLINE U select(M m, U a, U b) { return (U)(((M)a & m) | ((M)b & ~m)); }
  static MAGCAL_ALWAYS_INLINE V as_double(U u) { return (V)u; }
  static MAGCAL_ALWAYS_INLINE U bits(V d) { return (U)d; }
  static MAGCAL_ALWAYS_INLINE V gather(const double* base, U idx, std::size_t stride = 1) {
    V r{};
    for (int l = 0; l < L; ++l) r[l] = base[idx[l] * stride];
    return r;
  }
  static MAGCAL_ALWAYS_INLINE std::uint64_t get(U u, int l) { return u[l]; }
};
#endif

}  // namespace detail
}  // namespace magcal
