// magcal: the one random number generator (SplitMix64), on one 64-bit state
// or on SIMD lanes of them, and the uniforms and near-normals drawn from it.
#pragma once

#include <cstdint>

#include "magcal/detail/simd.hpp"

namespace magcal {
namespace detail {

/// SplitMix64 (Steele, Lea and Flood) on a 64-bit state U: a std::uint64_t,
/// or a UPack<L>::U vector (simd.hpp) whose lanes are L independent
/// generators stepped together. Integer arithmetic is exact, so every lane
/// draws the numbers the scalar generator draws from the same state.
template <class U>
struct SplitMix64 {
  static constexpr std::uint64_t kGamma = 0x9E3779B97F4A7C15ull;  ///< the state increment

  U state;

  /// The finaliser: a bijective 64-bit mix.
  static MAGCAL_ALWAYS_INLINE U mix(U z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// The next draw.
  MAGCAL_ALWAYS_INLINE U next() {
    state += kGamma;
    return mix(state);
  }
};

/// The first draw of SplitMix64 from state z: a bijective 64-bit hash.
inline std::uint64_t mix64(std::uint64_t z) { return SplitMix64<std::uint64_t>{z}.next(); }

/// Uniform in [0, 1) with the top 53 bits of a draw, lane by lane (L = 1:
/// plain scalars): the high 52 through a [1, 2) mantissa, the lowest as 0
/// or 2^-53 (both steps exact), so no integer-to-double instruction is needed.
template <int L>
MAGCAL_ALWAYS_INLINE typename UPack<L>::V uniform53(typename UPack<L>::U r) {
  using UP = UPack<L>;
  return (UP::as_double((r >> 12) | 0x3FF0000000000000ull) - 1.0) +
         UP::as_double((0 - ((r >> 11) & 1ull)) & 0x3CA0000000000000ull);
}

/// Approximately standard normal from one draw, lane by lane: the sum of its
/// four 16-bit fields (Irwin-Hall of order 4; two fields per 32-bit half at
/// a time), centred and scaled to unit variance. Bounded by +-3.46; cheap
/// (no log or cos), which is what a mutation step needs.
template <int L>
MAGCAL_ALWAYS_INLINE typename UPack<L>::V irwin_hall4(typename UPack<L>::U r) {
  using UP = UPack<L>;
  const typename UP::U pair = (r & 0x0000FFFF0000FFFFull) + ((r >> 16) & 0x0000FFFF0000FFFFull);
  const typename UP::U sum = (pair & 0xFFFFFFFFull) + (pair >> 32);  // < 2^18
  // sum as a double: exact through the mantissa of 2^52.
  const typename UP::V s = UP::as_double(sum | 0x4330000000000000ull) - 0x1.0p52;
  // Each field is uniform on {0..65535}: mean 32767.5, variance (65536^2 - 1) / 12.
  return (s - 4 * 32767.5) * (1.7320508075688772 / 65536.0);
}

/// x % d for a fixed d > 0 and 32-bit x, exactly, by 64-bit multiplications
/// (Lemire, Kaser and Kurz's direct remainder), lane by lane for 32-bit
/// values held in 64-bit integer lanes (a std::uint64_t or a UPack vector,
/// simd.hpp). The high half of the 128-bit product is assembled from the two
/// 32-bit halves of the low factor.
class FastMod {
 public:
  explicit FastMod(std::uint32_t d) : d_(d), m_(~std::uint64_t(0) / d + 1) {}
  template <class U>
  U mod_lanes(U x) const {
    const U low = x * m_;  // m x mod 2^64
    const U lh = low >> 32, ll = low & 0xFFFFFFFFull;
    return (lh * static_cast<std::uint64_t>(d_) + ((ll * static_cast<std::uint64_t>(d_)) >> 32)) >> 32;
  }

 private:
  std::uint32_t d_;
  std::uint64_t m_;
};

/// A random stream derived from (seed, a, b): every GA slot of generation 0
/// and every draw of calibration_uncertainty has its own stream, so results
/// do not depend on which thread computes which.
class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t a, std::uint64_t b)
      : sm_{mix64(mix64(mix64(seed) ^ a) ^ (b * 0xD1B54A32D192ED03ull))} {}

  std::uint64_t next() { return sm_.next(); }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return uniform53<1>(next()); }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// irwin_hall4 of the next draw.
  double normal() { return irwin_hall4<1>(next()); }

 private:
  SplitMix64<std::uint64_t> sm_;
};

}  // namespace detail
}  // namespace magcal
