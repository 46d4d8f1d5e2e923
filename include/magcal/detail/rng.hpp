// magcal: a small counter-seeded random number generator (SplitMix64).
#pragma once

#include <cmath>
#include <cstdint>

namespace magcal {
namespace detail {

/// SplitMix64 finaliser: a bijective 64-bit mix.
inline std::uint64_t mix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// x % d for a fixed d > 0 and 32-bit x, exactly, by a multiplication
/// (Lemire, Kaser and Kurz's direct remainder) where 128-bit products exist.
class FastMod {
 public:
  explicit FastMod(std::uint32_t d) : d_(d), m_(~std::uint64_t(0) / d + 1) {}
  std::uint32_t mod(std::uint32_t x) const {
#if defined(__SIZEOF_INT128__)
    const std::uint64_t low = m_ * x;
    return static_cast<std::uint32_t>((static_cast<unsigned __int128>(low) * d_) >> 64);
#else
    return x % d_;
#endif
  }
  /// mod() lane by lane for 32-bit values held in 64-bit integer lanes (a
  /// std::uint64_t or a UPack vector, simd.hpp), with 64-bit products only:
  /// the same numbers as mod(). The high half of the 128-bit product is
  /// assembled from the two 32-bit halves of the low factor.
  template <class U>
  U mod_lanes(U x) const {
    const U low = x * m_;  // m x mod 2^64
    const U lh = low >> 32, ll = low & 0xFFFFFFFFull;
    return (lh * static_cast<std::uint64_t>(d_) + ((ll * static_cast<std::uint64_t>(d_)) >> 32)) >> 32;
  }
  std::uint32_t divisor() const { return d_; }

 private:
  std::uint32_t d_;
  std::uint64_t m_;
};

/// A random stream derived from (seed, a, b): every GA slot in every
/// generation draws from its own stream, so results do not depend on which
/// thread computes which slot.
class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t a, std::uint64_t b)
      : state_(mix64(mix64(mix64(seed) ^ a) ^ (b * 0xD1B54A32D192ED03ull))) {}

  /// Draws `stride * i + 1` ... `stride * (i + 1)` of the SplitMix64
  /// sequence that starts at state `base`: streams of different i are
  /// disjoint segments of one sequence, and opening one costs a multiply
  /// (no mixing), which is what one stream per GA child needs.
  static Rng segment(std::uint64_t base, std::uint64_t stride, std::uint64_t i) {
    Rng r(0, 0, 0);
    r.state_ = base + i * stride * 0x9E3779B97F4A7C15ull;
    return r;
  }

  std::uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ull;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n).
  int below(int n) { return static_cast<int>((next() >> 33) % static_cast<std::uint64_t>(n)); }
  /// The same number as below(m.divisor()), without a division.
  int below(const FastMod& m) { return static_cast<int>(m.mod(static_cast<std::uint32_t>(next() >> 33))); }
  /// Approximately standard normal: the sum of four 16-bit uniforms from
  /// one draw (Irwin-Hall), centred and scaled to unit variance. Bounded
  /// by +-3.46; cheap (no log or cos), which is what a mutation step needs.
  double normal() { return normal_from(next()); }
  /// normal() from a given 64-bit draw.
  static double normal_from(std::uint64_t r) {
    const double s = static_cast<double>((r & 0xFFFF) + ((r >> 16) & 0xFFFF) +
                                         ((r >> 32) & 0xFFFF) + (r >> 48));
    // Each term is uniform on {0..65535}: mean 32767.5, variance (65536^2 - 1) / 12.
    return (s - 4 * 32767.5) * (1.7320508075688772 / 65536.0);
  }

 private:
  std::uint64_t state_;
};

}  // namespace detail
}  // namespace magcal
