// magcal: three-axis magnetometer calibration.
// Common types, per-Scalar constants and the precondition macro.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

/// Precondition check that works with -fno-exceptions: prints and aborts.
/// Only used for programming errors (wrong indices, calling value() on an
/// error); data errors are reported through magcal::Result instead.
#ifndef MAGCAL_ENSURE
#define MAGCAL_ENSURE(cond, msg)                                                     \
  do {                                                                               \
    if (!(cond)) {                                                                   \
      std::fprintf(stderr, "magcal: precondition failed: %s (%s:%d)\n", msg, __FILE__, \
                   __LINE__);                                                        \
      std::abort();                                                                  \
    }                                                                                \
  } while (0)
#endif

namespace magcal {

template <class Scalar>
using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
template <class Scalar>
using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
template <class Scalar>
using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
template <class Scalar>
using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
/// Ellipsoid coefficient vector k = [a b c d e f h i j l]^T (Eq. 12).
template <class Scalar>
using Vector10 = Eigen::Matrix<Scalar, 10, 1>;
template <class Scalar>
using Matrix10 = Eigen::Matrix<Scalar, 10, 10>;
template <class Scalar>
using Vector6 = Eigen::Matrix<Scalar, 6, 1>;
template <class Scalar>
using Matrix6 = Eigen::Matrix<Scalar, 6, 6>;
/// Refinement parameters (b, upper-triangular G): 9 of them.
template <class Scalar>
using Vector9 = Eigen::Matrix<Scalar, 9, 1>;
template <class Scalar>
using Matrix9 = Eigen::Matrix<Scalar, 9, 9>;

/// An N x 3 array of samples seen in place, in any storage order and with any
/// positive element strides (e.g. a NumPy array or every second row of a
/// buffer). One of the sample types of the compiled instances (instances.hpp).
template <class T>
using SampleMap = Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, 3, Eigen::RowMajor>,
                             Eigen::Unaligned, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>>;

/// Thresholds that depend on the floating-point type (cf. Sophus' Constants).
template <class Scalar>
struct Constants {
  /// Machine epsilon.
  static constexpr Scalar eps() { return std::numeric_limits<Scalar>::epsilon(); }
  /// Relative size below which a spread, pivot or eigenvalue counts as zero.
  static Scalar degenerate_tol() { return Scalar(1e3) * eps(); }
};

/// Minimum number of samples any fitting entry point accepts. An ellipsoid
/// has 9 degrees of freedom; 10 samples make the 10x10 scatter matrix
/// generically nonsingular.
constexpr std::ptrdiff_t kMinSamples = 10;

/// Largest rounding of the samples in the computation's Scalar type,
/// eps * |x| / spread, that the fits accept (ErrorCode::numerical_range
/// beyond it: float with a hard-iron offset of more than ~1e5 spreads).
constexpr double kMaxQuantisation = 1e-2;

/// One entry of an enum's name table (EnumNames).
template <class E>
struct EnumName {
  E value;
  const char* name;
};

/// The names of an enum used as a string: specialised next to each enum as
///   template <> struct EnumNames<E> {
///     static constexpr EnumName<E> table[] = {{E::a, "a"}, ...};
///   };
/// one entry per value. Names are identifiers (lower case, words joined by
/// '_' or '-'); the one table serves name_of and parse_enum.
template <class E>
struct EnumNames;

/// The name of `e` in its table; "unknown" for a value outside the enum.
template <class E>
const char* name_of(E e) {
  for (const EnumName<E>& n : EnumNames<E>::table)
    if (n.value == e) return n.name;
  return "unknown";
}

/// Parses a name of E's table; false (and `out` untouched) if unknown or null.
template <class E>
bool parse_enum(const char* s, E& out) {
  if (!s) return false;
  for (const EnumName<E>& n : EnumNames<E>::table)
    if (std::strcmp(s, n.name) == 0) {
      out = n.value;
      return true;
    }
  return false;
}

/// Number of values in E's table.
template <class E>
constexpr int enum_count() {
  return static_cast<int>(sizeof(EnumNames<E>::table) / sizeof(EnumNames<E>::table[0]));
}

}  // namespace magcal
