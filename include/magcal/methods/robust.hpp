// magcal: robust fitting. Gross outliers (spikes, saturated or zeroed rows,
// single-axis glitches) and clipped axes are found and excluded before any
// method fits: a least-median-of-squares start over random subsets, then
// iterative trimming on the relative residual with a robust (MAD) scale.
// docs/robustness.md, "Outliers"; docs/methods.md, "Robust estimation".
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <type_traits>
#include <utility>
#include <vector>

#include "magcal/common.hpp"
#include "magcal/detail/linalg.hpp"
#include "magcal/detail/rng.hpp"
#include "magcal/methods/li_griffiths.hpp"
#include "magcal/methods/sphere.hpp"
#include "magcal/quality/coverage.hpp"
#include "magcal/model.hpp"
#include "magcal/report.hpp"
#include "magcal/result.hpp"
#include "magcal/scatter.hpp"

namespace magcal {

/// Whether fit_method excludes outliers before fitting (MethodSettings::outliers).
enum class OutlierMode : int {
  none = 0,   ///< every finite sample is fitted
  automatic,  ///< "auto": clipped samples and gross outliers are found and excluded
};

template <>
struct EnumNames<OutlierMode> {
  static constexpr EnumName<OutlierMode> table[] = {{OutlierMode::none, "none"},
                                                    {OutlierMode::automatic, "auto"}};
};

/// Thresholds of the outlier stage (MethodSettings::robust).
struct OutlierSettings {
  /// A sample is an outlier when its relative residual |G (x - b)| / field - 1
  /// is further from the median than this many robust sigmas (1.4826 times
  /// the median absolute deviation). 0: automatic, the two-sided normal
  /// quantile at which N Gaussian samples would lose 0.05 of a sample on
  /// average (4.06 for N = 1000, 4.56 for 10^4), and never below 3.5.
  double threshold = 0;
  /// Residuals this small (relative to the radius) are never outliers: a
  /// sample 5 % off the ellipsoid moves a fit of hundreds by little, and
  /// trimming real recordings' tails at a few robust sigmas (their misfit is
  /// structured, not noise) excluded 5 % of clean recordings and could lock
  /// onto part of the directions (wagonwheel + 5 % spikes: 80 deg at 1e-4,
  /// 0.11 deg at 0.05). A corrupted sample this close to the ellipsoid (an
  /// axis zeroed where it was near zero) is no outlier of the model.
  double min_residual = 0.05;
  /// The most the stage may exclude (a fraction of the samples): beyond it
  /// the samples are not one ellipsoid with a few outliers, and the stage
  /// keeps its previous set (OutlierReport::capped; the verdict is poor fit).
  double max_fraction = 0.3;
  /// Trimming rounds (each one fit of the method) at most.
  int max_rounds = 6;
  /// Random subsets of the least-median-of-squares start, and their size.
  /// With 10 % outliers a subset of 12 is clean with probability 0.28, and
  /// 80 subsets all miss with probability 4e-12 (20 %: 0.07 and 3e-3).
  int subsets = 80;
  int subset_size = 12;
  std::uint64_t subset_seed = 1;  ///< seed of the subsets
  /// Find clipped axes (a pile of identical values at an axis extreme) and
  /// exclude the rows that touch them.
  bool detect_clipping = true;
  /// Test contiguous segments of the log for a consistent hard iron and
  /// field strength (detail::inconsistent_segments) and exclude those that
  /// disagree with the rest (a motor current, the sensor near iron, a
  /// changed field), while at least half of the samples remain. Off by
  /// default: on 6 of the 12 shared real recordings it reports a
  /// disturbance that nothing else confirms (docs/robustness.md,
  /// "Disturbances"); opt in where the log is known to be taken with the
  /// disturbance switched on and off.
  bool detect_disturbances = false;
  /// A segment disagrees when its samples' relative residuals change by
  /// more than this RMS (a fraction of the field; 0.005 moves a heading by
  /// about 0.5 deg at 60 deg dip) between its own hard iron and field
  /// strength and the segments' median ones, and significantly so
  /// (Wald statistic over 25, chi^2 with 4 degrees of freedom, the noise
  /// scaled by its autocorrelation time).
  double segment_shift = 0.005;

  Error validate() const {
    if (!(threshold >= 0) || !std::isfinite(threshold))
      return make_error(ErrorCode::invalid_argument,
                        "robust.threshold must be 0 (automatic) or a positive number of sigmas");
    if (!(min_residual >= 0) || !std::isfinite(min_residual))
      return make_error(ErrorCode::invalid_argument, "robust.min_residual must be >= 0");
    if (!(max_fraction > 0 && max_fraction < 0.5))
      return make_error(ErrorCode::invalid_argument, "robust.max_fraction must be in (0, 0.5)");
    if (max_rounds < 1)
      return make_error(ErrorCode::invalid_argument, "robust.max_rounds must be at least 1");
    if (!(segment_shift > 0) || !std::isfinite(segment_shift))
      return make_error(ErrorCode::invalid_argument, "robust.segment_shift must be positive");
    if (subsets < 0 || subset_size < static_cast<int>(kMinSamples) || subset_size > 1000)
      return make_error(ErrorCode::invalid_argument,
                        "robust.subsets must be >= 0 and robust.subset_size in [10, 1000]");
    return Error{};
  }
};

/// What the outlier stage excluded and why (MethodFit::outliers).
struct OutlierReport {
  /// Excluded rows (indices into the caller's samples), ascending; the
  /// clipped rows are among them.
  std::vector<std::int64_t> rows;
  std::int64_t clipped = 0;  ///< rows excluded because an axis was clipped
  int clipped_axes = 0;      ///< bit i: axis i (x, y, z) clipped
  double clip_value[3] = {0, 0, 0};  ///< the clipped value of each clipped axis (the
                                     ///< larger-magnitude end when both ends are)
  int rounds = 0;            ///< fits made by the trimming
  double sigma = 0;          ///< robust sigma of the relative residual at the fit
  double threshold = 0;      ///< in sigmas
  bool capped = false;       ///< more than max_fraction would have been excluded
  double max_fraction = 0;   ///< OutlierSettings::max_fraction of the run
  /// The samples span a single plane (thinner than 3 robust sigmas): only
  /// clipping was excluded, no trimming.
  bool planar = false;
  bool ran = false;          ///< the stage ran (OutlierMode::automatic)
  /// Rows of log segments whose hard iron or field strength disagreed with
  /// the rest (OutlierSettings::detect_disturbances): excluded (they are
  /// among `rows`) unless `disturbance_kept`.
  std::int64_t disturbed = 0;
  std::int64_t disturbed_first = -1;  ///< first row of the first such segment
  std::int64_t disturbed_last = -1;   ///< last row of the last one
  double disturbance = 0;   ///< largest RMS change of the relative residual (field units)
  bool disturbance_kept = false;  ///< found, but excluding it would leave under half
  std::int64_t count() const { return static_cast<std::int64_t>(rows.size()); }
};

namespace detail {

/// Two-sided standard normal quantile: z with erfc(z / sqrt 2) = p (bisection).
inline double normal_two_sided_quantile(double p) {
  double lo = 0, hi = 40;
  for (int i = 0; i < 200 && hi - lo > 1e-12; ++i) {
    const double mid = (lo + hi) / 2;
    (std::erfc(mid / std::sqrt(2.0)) > p ? lo : hi) = mid;
  }
  return (lo + hi) / 2;
}

/// The automatic threshold of OutlierSettings::threshold for n samples.
inline double outlier_threshold(const OutlierSettings& set, std::int64_t n) {
  if (set.threshold > 0) return set.threshold;
  const double p = 0.05 / static_cast<double>(n > 1 ? n : 1);
  return std::max(3.5, normal_two_sided_quantile(p));
}

/// Median of v (reorders v); 0 for an empty v.
template <class T>
T median_of(std::vector<T>& v) {
  if (v.empty()) return T(0);
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
  T m = v[h];
  if (v.size() % 2 == 0) {
    const T lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h));
    m = (m + lower) / 2;
  }
  return m;
}

/// Relative residual of one sample: |G (x - b)| / field - 1.
template <class Scalar, class Row>
Scalar relative_residual(const Calibration<Scalar>& c, const Row& row) {
  const Vector3<Scalar> x = row.transpose().template cast<Scalar>();
  return (c.G * (x - c.b)).norm() / c.field - Scalar(1);
}

/// Clipped axes: at each end of each axis, a pile of at least
/// max(5, 0.2 % of N) samples with exactly the extreme value, at least four
/// times (plus one) the mean count of the next five distinct values (which a
/// continuous or merely quantised axis has about as often as its extreme).
/// Marks the rows touching a clipped value in `excluded`.
template <class Derived>
void find_clipping(const Eigen::MatrixBase<Derived>& X, std::vector<char>& excluded,
                   OutlierReport& rep) {
  using T = typename Derived::Scalar;
  const Eigen::Index N = X.rows();
  const std::int64_t pile_min = std::max<std::int64_t>(5, (2 * static_cast<std::int64_t>(N)) / 1000);
  std::vector<T> v(static_cast<std::size_t>(N));
  for (int a = 0; a < 3; ++a) {
    for (Eigen::Index r = 0; r < N; ++r) v[static_cast<std::size_t>(r)] = X(r, a);
    std::sort(v.begin(), v.end());
    for (int end = 0; end < 2; ++end) {
      // Walk the distinct values from this end: counts of the first six.
      std::int64_t counts[6] = {0, 0, 0, 0, 0, 0};
      int k = 0;
      std::size_t i = 0;
      const std::size_t n = v.size();
      auto at = [&](std::size_t j) { return end == 0 ? v[n - 1 - j] : v[j]; };
      while (i < n && k < 6) {
        const T val = at(i);
        std::size_t j = i;
        while (j < n && at(j) == val) ++j;
        counts[k++] = static_cast<std::int64_t>(j - i);
        i = j;
      }
      if (k < 2) continue;
      double next_mean = 0;
      for (int q = 1; q < k; ++q) next_mean += static_cast<double>(counts[q]);
      next_mean /= static_cast<double>(k - 1);
      if (counts[0] < pile_min || static_cast<double>(counts[0]) < 4 * (next_mean + 1)) continue;
      const T clip = at(0);
      if (!(rep.clipped_axes & (1 << a)) || std::abs(static_cast<double>(clip)) > std::abs(rep.clip_value[a]))
        rep.clip_value[a] = static_cast<double>(clip);
      rep.clipped_axes |= 1 << a;
      for (Eigen::Index r = 0; r < N; ++r)
        if (X(r, a) == clip && !excluded[static_cast<std::size_t>(r)]) {
          excluded[static_cast<std::size_t>(r)] = 1;
          ++rep.clipped;
        }
    }
  }
}

/// The algebraic quadric minimising k^T S k subject to trace(H) = a + b + c
/// = 1 (a linear constraint: one 10x10 solve), which admits every
/// ellipsoid; not necessarily an ellipsoid (ellipsoid_to_calibration checks).
template <class Scalar>
Result<Vector10<Scalar>> trace_constrained_quadric(const ConditionedScatter<Scalar>& cs) {
  Vector10<Scalar> e = Vector10<Scalar>::Zero();
  e.template head<3>().setOnes();
  Vector10<Scalar> y;
  if (!linear_constrained_minimum<Scalar, 10>(cs.S, e, y))
    return make_error(ErrorCode::degenerate, "singular scatter");
  return y;
}

/// Median absolute relative residual of `c` over the scoring rows.
template <class Scalar, class Derived>
Scalar median_abs_residual(const Eigen::MatrixBase<Derived>& X, const Calibration<Scalar>& c,
                           const std::vector<std::int64_t>& score_rows, std::vector<Scalar>& buf) {
  buf.clear();
  for (const std::int64_t r : score_rows) {
    const Scalar e = relative_residual(c, X.row(static_cast<Eigen::Index>(r)));
    buf.push_back(std::isfinite(e) ? std::abs(e) : std::numeric_limits<Scalar>::infinity());
  }
  return median_of(buf);
}

/// Least median of squares (Rousseeuw 1984) over ellipsoids: the
/// trace-constrained algebraic, Li-Griffiths and sphere fits of all usable
/// rows and of random subsets of
/// them, scored by the median absolute relative residual over up to 256
/// evenly spaced usable rows. The number of subsets adapts as in RANSAC
/// (Fischler and Bolles 1981): with w the fraction of scoring rows within
/// `threshold` robust sigmas of the best candidate so far, subsets stop once
/// one of them was clean with probability 0.9999 (1 - (1 - w^m)^k), at most
/// `subsets`: on clean data the fit of all rows wins and 3 subsets confirm
/// it. Returns the three best candidates and the best fit of all rows (the
/// starts of the concentration steps; fit_robust keeps the one whose
/// settled set is the largest); empty when no candidate converted.
template <class Scalar, class Derived>
std::vector<Calibration<Scalar>> lmeds_start(const Eigen::MatrixBase<Derived>& X,
                                             const std::vector<std::int64_t>& usable,
                                             const OutlierSettings& set, double threshold) {
  const std::size_t n = usable.size();
  std::vector<std::int64_t> score_rows;
  const std::size_t step = std::max<std::size_t>(1, n / 256);
  for (std::size_t i = 0; i < n; i += step) score_rows.push_back(usable[i]);
  std::vector<Scalar> buf;
  buf.reserve(score_rows.size());
  std::optional<Calibration<Scalar>> best;
  Scalar best_score = std::numeric_limits<Scalar>::infinity();
  const std::size_t m = static_cast<std::size_t>(set.subset_size);
  int needed = set.subsets;
  // The subsets needed for a clean one with probability 0.9999, given the
  // best candidate so far.
  auto update_needed = [&]() {
    const Scalar limit = std::max(static_cast<Scalar>(threshold * 1.4826) * best_score,
                                  static_cast<Scalar>(set.min_residual));
    std::size_t in = 0;
    for (const std::int64_t r : score_rows)
      in += std::abs(relative_residual(*best, X.row(static_cast<Eigen::Index>(r)))) <= limit;
    const double w = static_cast<double>(in) / static_cast<double>(score_rows.size());
    const double clean = std::pow(w, static_cast<double>(m));
    if (clean >= 1 - 1e-12) {
      needed = std::min(needed, 3);
    } else if (clean > 0) {
      const double k = std::ceil(std::log(1e-4) / std::log1p(-clean));
      needed = std::min(needed, static_cast<int>(std::max(3.0, std::min(k, 1e6))));
    }
  };
  // The three best candidates (by score), kept as alternative starts.
  std::vector<std::pair<Scalar, Calibration<Scalar>>> top;
  auto score = [&](const Calibration<Scalar>& c) {
    const Scalar s = median_abs_residual(X, c, score_rows, buf);
    if (std::isfinite(s)) {
      top.emplace_back(s, c);
      std::sort(top.begin(), top.end(),
                [](const auto& a, const auto& b) { return a.first < b.first; });
      if (top.size() > 3) top.pop_back();
    }
    if (s < best_score) {
      best_score = s;
      best = c;
      update_needed();
    }
  };
  auto consider = [&](const ScatterAccumulator<Scalar>& acc) {
    const auto cs = acc.conditioned();
    if (!cs) return;
    // The trace-constrained algebraic ellipsoid (any axis ratio; Li-Griffiths
    // admits ratios up to 2 only).
    const auto tk = trace_constrained_quadric(cs.value());
    if (tk) {
      const auto c = solution_to_calibration<Scalar>(cs.value(), tk.value(), Scalar(1));
      if (c) score(c.value());
    }
    const auto lg = solve_li_griffiths(cs.value());
    if (lg) {
      const auto c = solution_to_calibration<Scalar>(cs.value(), lg->k, Scalar(1));
      if (c) score(c.value());
    }
    const auto sp = fit_sphere(cs.value(), FitSettings{});
    if (sp) score(sp->calibration);
  };
  {
    ScatterAccumulator<Scalar> all;
    for (const std::int64_t r : usable)
      all.add(Vector3<Scalar>(X.row(static_cast<Eigen::Index>(r)).transpose().template cast<Scalar>()));
    consider(all);
  }
  // The fit of all rows is a start of its own (with few outliers the
  // concentration steps from it find the clean set).
  std::optional<Calibration<Scalar>> all_rows = best;
  if (n > 2 * m) {
    std::vector<std::int64_t> pick(m);
    for (int s = 0; s < needed; ++s) {
      detail::Rng rng(set.subset_seed, 0x5EB5E7ull, static_cast<std::uint64_t>(s));
      // m distinct rows (rejection: m << n).
      for (std::size_t i = 0; i < m; ++i) {
        for (;;) {
          const std::int64_t r = usable[static_cast<std::size_t>(rng.uniform() * static_cast<double>(n)) % n];
          if (std::find(pick.begin(), pick.begin() + static_cast<std::ptrdiff_t>(i), r) ==
              pick.begin() + static_cast<std::ptrdiff_t>(i)) {
            pick[i] = r;
            break;
          }
        }
      }
      ScatterAccumulator<Scalar> acc;
      for (const std::int64_t r : pick)
        acc.add(Vector3<Scalar>(X.row(static_cast<Eigen::Index>(r)).transpose().template cast<Scalar>()));
      consider(acc);
    }
  }
  std::vector<Calibration<Scalar>> out;
  for (const auto& t : top) out.push_back(t.second);
  if (all_rows) out.push_back(*all_rows);
  return out;
}

/// The rows of X that are not excluded, as a sample matrix of a type the
/// compiled instances already cover: X's own type when it is a plain
/// matrix, a SampleMap over a copy when X is a SampleMap, else a plain N x 3
/// matrix of X's scalar.
template <class Derived, class Enable = void>
struct RowSubset {
  using Plain = std::conditional_t<
      std::is_base_of<Eigen::PlainObjectBase<Derived>, Derived>::value &&
          Derived::RowsAtCompileTime == Eigen::Dynamic,
      Derived, Eigen::Matrix<typename Derived::Scalar, Eigen::Dynamic, 3>>;
  Plain m;
  void assign(const Eigen::MatrixBase<Derived>& X, const std::vector<char>& excluded,
              std::int64_t kept) {
    m.resize(static_cast<Eigen::Index>(kept), 3);
    Eigen::Index o = 0;
    for (Eigen::Index r = 0; r < X.rows(); ++r)
      if (!excluded[static_cast<std::size_t>(r)]) m.row(o++) = X.row(r);
  }
  const Plain& view() const { return m; }
};

template <class T>
struct RowSubset<SampleMap<T>, void> {
  std::vector<T> buf;
  std::int64_t n = 0;
  void assign(const Eigen::MatrixBase<SampleMap<T>>& X, const std::vector<char>& excluded,
              std::int64_t kept) {
    buf.resize(static_cast<std::size_t>(3 * kept));
    n = kept;
    std::size_t o = 0;
    for (Eigen::Index r = 0; r < X.rows(); ++r)
      if (!excluded[static_cast<std::size_t>(r)])
        for (int c = 0; c < 3; ++c) buf[o++] = X(r, c);
  }
  SampleMap<T> view() const {
    return SampleMap<T>(buf.data(), static_cast<Eigen::Index>(n), 3,
                        Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(3, 1));
  }
};

/// Log segments whose hard iron or field strength disagree with the rest,
/// at calibration `c`, over the kept rows in log order: K = n / 100
/// segments (4 to 12); in each, the least squares of e = |y| - 1 on
/// (y / |y|, 1), y = G (x - b) / field: a hard-iron shift and a strength
/// change in field units (|y - c| ~ |y| - c . y / |y|). A segment
/// disagrees when its deviation d from the segments' coordinate-wise median
/// changes its residuals by more than `segment_shift` RMS (sqrt(d^T A d / n_s))
/// and significantly: d^T A d / (sigma_w^2 tau) > 25, sigma_w the pooled
/// within-segment residual and tau = (1 + rho) / (1 - rho) of its lag-1
/// autocorrelation (at most n_s / 4). Returns the disagreeing segments'
/// [begin, end) positions in `kept`; `worst` the largest RMS change.
template <class Scalar, class Derived>
std::vector<std::pair<std::size_t, std::size_t>> inconsistent_segments(
    const Eigen::MatrixBase<Derived>& X, const std::vector<std::int64_t>& kept,
    const Calibration<Scalar>& c, const OutlierSettings& set, double& worst) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  worst = 0;
  const std::size_t n = kept.size();
  if (n < 400) return out;
  const std::size_t K = std::min<std::size_t>(12, std::max<std::size_t>(4, n / 100));
  using M4 = Eigen::Matrix<double, 4, 4>;
  using V4 = Eigen::Matrix<double, 4, 1>;
  std::vector<M4> A(K, M4::Zero());
  std::vector<V4> g(K, V4::Zero()), th(K, V4::Zero());
  std::vector<std::size_t> lo(K), hi(K);
  auto sample = [&](std::size_t i, V4& a) {
    const Vector3<Scalar> x =
        X.row(static_cast<Eigen::Index>(kept[i])).transpose().template cast<Scalar>();
    const Vector3<Scalar> y = c.G * (x - c.b) / c.field;
    const double ny = static_cast<double>(y.norm());
    if (!(ny > 0) || !std::isfinite(ny)) return false;
    a << static_cast<double>(y[0]) / ny, static_cast<double>(y[1]) / ny, static_cast<double>(y[2]) / ny, 1.0;
    return true;
  };
  // The residual each direction has over the whole log (the median in its
  // cell of a 96-cell cube grid) is the model's static misfit, which a real
  // sensor has and which segments seeing different directions would
  // otherwise show as disagreement: it is subtracted first.
  std::vector<double> e(n, 0.0);
  std::vector<int> cell(n, -1);
  std::vector<std::vector<double>> by_cell(96);
  for (std::size_t i = 0; i < n; ++i) {
    V4 a;
    if (!sample(i, a)) continue;
    const Vector3<Scalar> x =
        X.row(static_cast<Eigen::Index>(kept[i])).transpose().template cast<Scalar>();
    e[i] = static_cast<double>((c.G * (x - c.b)).norm() / c.field) - 1.0;
    int k = 0;
    a.template head<3>().cwiseAbs().maxCoeff(&k);
    const double big = std::abs(a[k]);
    const int u = std::min(3, static_cast<int>((a[(k + 1) % 3] / big + 1) * 2));
    const int v = std::min(3, static_cast<int>((a[(k + 2) % 3] / big + 1) * 2));
    cell[i] = ((2 * k + (a[k] < 0)) * 4 + u) * 4 + v;
    by_cell[static_cast<std::size_t>(cell[i])].push_back(e[i]);
  }
  std::vector<double> cell_median(96, 0.0);
  for (std::size_t q = 0; q < 96; ++q) cell_median[q] = median_of(by_cell[q]);
  for (std::size_t i = 0; i < n; ++i)
    if (cell[i] >= 0) e[i] -= cell_median[static_cast<std::size_t>(cell[i])];
  for (std::size_t s = 0; s < K; ++s) {
    lo[s] = s * n / K;
    hi[s] = (s + 1) * n / K;
    for (std::size_t i = lo[s]; i < hi[s]; ++i) {
      V4 a;
      if (!sample(i, a)) continue;
      A[s].noalias() += a * a.transpose();
      g[s] += e[i] * a;
    }
    // A tiny ridge keeps a segment that sees few directions solvable; its
    // undetermined directions then neither deviate nor count.
    const double ridge = 1e-9 * std::max(A[s].trace(), 1e-300);
    th[s] = (A[s] + ridge * M4::Identity()).ldlt().solve(g[s]);
  }
  // Pooled within-segment residual and its lag-1 autocorrelation.
  double ss = 0, lag = 0;
  std::size_t cnt = 0;
  for (std::size_t s = 0; s < K; ++s) {
    double prev = 0;
    for (std::size_t i = lo[s]; i < hi[s]; ++i) {
      V4 a;
      if (!sample(i, a)) continue;
      const double r = e[i] - a.dot(th[s]);
      ss += r * r;
      if (i > lo[s]) lag += r * prev;
      prev = r;
      ++cnt;
    }
  }
  if (cnt <= 4 * K || !(ss > 0)) return out;
  const double var = ss / static_cast<double>(cnt - 4 * K);
  const double rho = lag / ss;
  const double seg_n = static_cast<double>(n) / static_cast<double>(K);
  const double tau = std::min(seg_n / 4, std::max(1.0, rho > 0 && rho < 1 ? (1 + rho) / (1 - rho) : 1.0));
  for (std::size_t s = 0; s < K; ++s) {
    // The residuals are relative to each direction's median over the log:
    // a consistent segment has no shift of its own.
    const V4 d = th[s];
    const double q = d.dot(A[s] * d);
    const double rms = std::sqrt(std::max(q, 0.0) / static_cast<double>(hi[s] - lo[s]));
    if (q / (var * tau) > 25 && rms > set.segment_shift) {
      out.emplace_back(lo[s], hi[s]);
      worst = std::max(worst, rms);
    }
  }
  return out;
}

}  // namespace detail

/// Fits X robustly: finds clipped axes (OutlierSettings::detect_clipping),
/// starts from the least-median-of-squares fit of random subsets
/// (detail::lmeds_start), then alternates fitting the kept rows with
/// `fit(samples)` and keeping the rows whose relative residual
/// |G (x - b)| / field - 1 at that fit is within `threshold` robust sigmas
/// (1.4826 MAD over all usable rows) of its median, until the kept set no
/// longer changes (or max_rounds). `fit` is called with the kept rows as a
/// sample matrix (detail::RowSubset) and returns a Result whose value has a
/// `calibration`; `use(result, kept_samples)` receives the final fit and
/// the samples it was made on. When nothing is excluded the final fit is
/// the one of all samples: on clean data the result is bit for bit the
/// unrobust one. Returns the fit's error when no round succeeded.
template <class Scalar, class Derived, class Fit, class Use>
Error fit_robust(const Eigen::MatrixBase<Derived>& X, const OutlierSettings& set, Fit&& fit,
                 Use&& use, OutlierReport& rep) {
  if (const Error e = set.validate()) return e;
  if (const Error e = detail::check_samples(X)) return e;
  rep = OutlierReport{};
  rep.ran = true;
  rep.max_fraction = set.max_fraction;
  const std::int64_t N = static_cast<std::int64_t>(X.rows());
  const std::size_t Nu = static_cast<std::size_t>(N);
  std::vector<char> clipped(Nu, 0);
  if (set.detect_clipping) detail::find_clipping(X, clipped, rep);
  if (N - rep.clipped < kMinSamples ||
      static_cast<double>(rep.clipped) > set.max_fraction * static_cast<double>(N)) {
    // Clipping that leaves too little: keep the clipped rows (the verdict
    // still names the clipping), trim the rest as usual.
    std::fill(clipped.begin(), clipped.end(), 0);
    rep.clipped = 0;
    rep.capped = rep.clipped_axes != 0;
  }
  const bool clipping_capped = rep.capped;
  std::vector<std::int64_t> usable;
  usable.reserve(Nu);
  for (std::int64_t r = 0; r < N; ++r)
    if (!clipped[static_cast<std::size_t>(r)]) usable.push_back(r);
  rep.threshold = detail::outlier_threshold(set, static_cast<std::int64_t>(usable.size()));
  const auto starts = detail::lmeds_start<Scalar>(X, usable, set, rep.threshold);

  std::vector<Scalar> e(Nu, Scalar(0)), buf;
  buf.reserve(Nu);
  // Marks as excluded the usable rows off `c` by more than the threshold;
  // returns false (and leaves `out` alone) when that would exceed max_fraction.
  auto classify = [&](const Calibration<Scalar>& c, std::vector<char>& out) {
    buf.clear();
    for (const std::int64_t r : usable) {
      const Scalar v = detail::relative_residual(c, X.row(static_cast<Eigen::Index>(r)));
      e[static_cast<std::size_t>(r)] = std::isfinite(v) ? v : std::numeric_limits<Scalar>::infinity();
      buf.push_back(e[static_cast<std::size_t>(r)]);
    }
    const Scalar med = detail::median_of(buf);
    for (Scalar& v : buf) v = std::abs(v - med);
    const Scalar sigma = Scalar(1.4826) * detail::median_of(buf);
    const Scalar limit = std::max(static_cast<Scalar>(rep.threshold) * sigma,
                                  static_cast<Scalar>(set.min_residual));
    std::vector<char> next = clipped;
    std::int64_t excluded = rep.clipped;
    for (const std::int64_t r : usable)
      if (!(std::abs(e[static_cast<std::size_t>(r)] - med) <= limit)) {
        next[static_cast<std::size_t>(r)] = 1;
        ++excluded;
      }
    rep.sigma = static_cast<double>(sigma);
    if (static_cast<double>(excluded) > set.max_fraction * static_cast<double>(N) ||
        N - excluded < kMinSamples) {
      rep.capped = true;
      return false;
    }
    out.swap(next);
    return true;
  };

  std::vector<char> kept_mask = clipped;  // 1 = excluded
  // Concentration steps (Rousseeuw and Van Driessen's C-steps, with the
  // reweighting of reweighted least squares): refit the cheap algebraic
  // candidates on the kept rows and keep the rows near the best of them,
  // until the set settles. A subset's fit is a coarse start; these steps
  // make it the least-squares fit of the clean rows before the method
  // (costlier, and swayed by any gross outlier left) sees them. From each
  // start; the settled set with the largest consensus wins (RANSAC's
  // criterion: a fit that locked onto part of a real recording's directions
  // excludes good rows and loses to one that keeps them).
  auto concentrate = [&](Calibration<Scalar> cur, std::vector<char>& mask, Scalar& sigma_out) {
    classify(cur, mask);
    sigma_out = static_cast<Scalar>(rep.sigma);
    for (int step = 0; step < 8; ++step) {
      ScatterAccumulator<Scalar> acc;
      std::vector<std::int64_t> kept_rows;
      for (const std::int64_t r : usable)
        if (!mask[static_cast<std::size_t>(r)]) {
          acc.add(Vector3<Scalar>(X.row(static_cast<Eigen::Index>(r)).transpose().template cast<Scalar>()));
          kept_rows.push_back(r);
        }
      const auto cs = acc.conditioned();
      if (!cs) break;
      std::optional<Calibration<Scalar>> next;
      Scalar next_score = std::numeric_limits<Scalar>::infinity();
      std::vector<Scalar> sbuf;
      auto take = [&](const Result<Calibration<Scalar>>& c) {
        if (!c) return;
        const Scalar sc = detail::median_abs_residual(X, c.value(), kept_rows, sbuf);
        if (sc < next_score) {
          next_score = sc;
          next = c.value();
        }
      };
      const auto tk = detail::trace_constrained_quadric(cs.value());
      if (tk) take(solution_to_calibration<Scalar>(cs.value(), tk.value(), Scalar(1)));
      const auto lg = solve_li_griffiths(cs.value());
      if (lg) take(solution_to_calibration<Scalar>(cs.value(), lg->k, Scalar(1)));
      if (!next) break;
      cur = *next;
      std::vector<char> m2 = mask;
      if (!classify(cur, m2)) break;
      sigma_out = static_cast<Scalar>(rep.sigma);
      if (m2 == mask) break;
      mask.swap(m2);
    }
    return cur;
  };
  if (!starts.empty()) {
    std::vector<std::vector<char>> masks;
    std::vector<Calibration<Scalar>> ends;
    std::vector<Scalar> sig;
    for (const auto& st : starts) {
      std::vector<char> m = clipped;
      Scalar sg = 0;
      ends.push_back(concentrate(st, m, sg));
      masks.push_back(std::move(m));
      sig.push_back(sg);
    }
    // One yardstick for every settled fit, in raw units (a relative
    // residual, or a floor relative to each fit's own radius, favours huge,
    // nearly flat ellipsoids through an outlier): rows within
    // max(t sigma, min_residual) R of the tightest settled fit (smallest
    // sigma R), measured as |e_i| R_i at each fit i.
    std::size_t tight = 0;
    for (std::size_t i = 1; i < ends.size(); ++i)
      if (sig[i] * ends[i].mean_radius() < sig[tight] * ends[tight].mean_radius()) tight = i;
    const Scalar lim = std::max(static_cast<Scalar>(rep.threshold) * sig[tight], static_cast<Scalar>(set.min_residual)) *
                       ends[tight].mean_radius();
    std::size_t pick = 0;
    std::int64_t pick_count = -1;
    for (std::size_t i = 0; i < ends.size(); ++i) {
      const Scalar R = ends[i].mean_radius();
      std::int64_t cnt = 0;
      for (const std::int64_t r : usable)
        cnt += std::abs(detail::relative_residual(ends[i], X.row(static_cast<Eigen::Index>(r)))) * R <= lim;
      if (cnt > pick_count) {
        pick_count = cnt;
        pick = i;
      }
    }
    kept_mask = masks[pick];
    // Samples that span a single plane (a level turntable) have no
    // meaningful relative residual off that plane: the fit is free along it
    // and tiny out-of-plane noise looks like a gross error. When the cloud is
    // thinner than 3 robust sigmas of the settled fit, only clipping is
    // excluded (outliers make a cloud thick, so they still are found).
    const auto cs = condition_samples<Scalar>(X);
    if (cs && cloud_shape(cs.value()).thickness <
                  Scalar(3) * sig[pick] * ends[pick].mean_radius()) {
      kept_mask = clipped;
      rep.planar = true;
    }
  }
  // The starts' classifications may have hit max_fraction (a wild start):
  // only the trimming with the method's own fit below says `capped`.
  rep.capped = clipping_capped;
  detail::RowSubset<Derived> sub;
  using FitValue = std::decay_t<decltype(fit(sub.view()).value())>;
  std::optional<FitValue> last;
  std::vector<char> last_mask;
  Error last_error{};
  for (int round = 0; round < set.max_rounds; ++round) {
    std::int64_t excluded = 0;
    for (const char c : kept_mask) excluded += c;
    sub.assign(X, kept_mask, N - excluded);
    auto r = fit(sub.view());
    ++rep.rounds;
    if (!r) {
      last_error = r.error();
      break;
    }
    last = std::move(r.value());
    last_mask = kept_mask;
    std::vector<char> next = kept_mask;
    if (rep.planar || !classify(last->calibration, next) || next == kept_mask) break;
    kept_mask.swap(next);
  }
  // Disturbances: exclude log segments that disagree with the rest and
  // refit, while at least half of the samples remain.
  std::vector<char> disturbed(Nu, 0);
  for (int pass = 0; last && set.detect_disturbances && pass < 4; ++pass) {
    std::vector<std::int64_t> kept;
    for (std::int64_t r = 0; r < N; ++r)
      if (!last_mask[static_cast<std::size_t>(r)]) kept.push_back(r);
    double worst = 0;
    const auto segs = detail::inconsistent_segments(X, kept, last->calibration, set, worst);
    if (segs.empty()) break;
    rep.disturbance = std::max(rep.disturbance, worst);
    std::vector<char> next = last_mask;
    std::int64_t excluded = 0;
    for (const auto& sg : segs)
      for (std::size_t i = sg.first; i < sg.second; ++i) next[static_cast<std::size_t>(kept[i])] = 1;
    for (const char m : next) excluded += m;
    if (2 * excluded > N) {
      rep.disturbance_kept = true;
      for (const auto& sg : segs) {
        const std::int64_t a = kept[sg.first], b = kept[sg.second - 1];
        if (rep.disturbed_first < 0 || a < rep.disturbed_first) rep.disturbed_first = a;
        rep.disturbed_last = std::max(rep.disturbed_last, b);
      }
      break;
    }
    sub.assign(X, next, N - excluded);
    auto r = fit(sub.view());
    ++rep.rounds;
    if (!r) break;
    for (const auto& sg : segs)
      for (std::size_t i = sg.first; i < sg.second; ++i) disturbed[static_cast<std::size_t>(kept[i])] = 1;
    last = std::move(r.value());
    last_mask.swap(next);
  }
  if (!last) {
    // No trimmed fit succeeded: the fit of every sample, or its error.
    std::vector<char> none(Nu, 0);
    sub.assign(X, none, N);
    auto r = fit(sub.view());
    ++rep.rounds;
    if (!r) return last_error ? last_error : r.error();
    last = std::move(r.value());
    last_mask = none;
    rep.clipped = 0;
  }
  rep.rows.clear();
  for (std::int64_t r = 0; r < N; ++r)
    if (last_mask[static_cast<std::size_t>(r)]) rep.rows.push_back(r);
  std::int64_t clipped_kept = 0;
  for (const std::int64_t r : rep.rows) {
    clipped_kept += clipped[static_cast<std::size_t>(r)];
    if (disturbed[static_cast<std::size_t>(r)]) {
      ++rep.disturbed;
      if (rep.disturbed_first < 0 || r < rep.disturbed_first) rep.disturbed_first = r;
      rep.disturbed_last = std::max(rep.disturbed_last, r);
    }
  }
  rep.clipped = clipped_kept;
  std::int64_t excluded = static_cast<std::int64_t>(rep.rows.size());
  sub.assign(X, last_mask, N - excluded);
  use(*last, sub.view());
  return Error{};
}

}  // namespace magcal
