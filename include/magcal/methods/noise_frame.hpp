// magcal: noise in the sensor or noise in the field? Vuong's likelihood-ratio
// test between the orthogonal and the calibrated-frame fits of the same
// samples. docs/methods.md, "Noise frame".
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

#include "magcal/methods/residuals.hpp"
#include "magcal/model.hpp"

namespace magcal {

/// Where a noise model puts the noise (AutoFit::noise_frame).
enum class NoiseFrame : int {
  sensor = 0,  ///< isotropic in raw sensor units: Sampson / orthogonal distance
  field = 1,   ///< isotropic in the calibrated frame: RefineDistance::calibrated
};

template <>
struct EnumNames<NoiseFrame> {
  static constexpr EnumName<NoiseFrame> table[] = {{NoiseFrame::sensor, "sensor"},
                                                   {NoiseFrame::field, "field"}};
};

/// "sensor", "field": name_of.
inline const char* noise_frame_name(NoiseFrame f) { return name_of(f); }

/// What compare_noise_frames found: the likelihoods of the samples under
/// noise in the sensor and under noise in the field, each at its own fit.
template <class Scalar>
struct NoiseFrameComparison {
  /// Sum of squared orthogonal distances to the sensor-noise fit, input units^2.
  Scalar sensor_cost = 0;
  /// sum_i d_i^2 / g^2 for the field-noise fit: d_i = ||G (x_i - b)|| - field,
  /// g the geometric mean of |G^T y_i| / |y_i|, y_i = G (x_i - b); input units^2.
  Scalar field_cost = 0;
  /// log L_field - log L_sensor = N / 2 log(sensor_cost / field_cost).
  Scalar log_likelihood_ratio = 0;
  /// Vuong's statistic: the log likelihood ratio over sqrt(N) times the
  /// standard deviation of its per-sample terms; about N(0, 1) when the two
  /// models fit equally well, large positive when the field model is better.
  Scalar z = 0;
  bool ok = false;  ///< both calibrations finite, the statistics defined
};

/// Compares two noise models of the same samples, each with its own fit
/// (docs/methods.md, "Noise frame"): noise isotropic in the sensor (`sensor`,
/// e.g. the orthogonal fit) and noise isotropic in the calibrated frame
/// (`field`, e.g. the RefineDistance::calibrated fit). Only a sample's
/// distance along the surface normal is observed. In raw units it is e_i,
/// the orthogonal distance, under the sensor model with one variance for
/// every sample; under the field model, to first order, d_i / w_i with
/// w_i = |G^T y_i| / |y_i| and d_i of one variance. With both variances
/// profiled out the per-sample log likelihoods are
///   l_s,i = -log(s_s) / 2 - e_i^2 / (2 s_s),        s_s = mean e^2,
///   l_f,i = -log(s_f) / 2 + log w_i - d_i^2 / (2 s_f), s_f = mean d^2,
/// so sum (l_f,i - l_s,i) = N / 2 log(sensor_cost / field_cost), and Vuong's
/// test for non-nested models (Vuong 1989) divides it by sqrt(N) times the
/// standard deviation of l_f,i - l_s,i. Two passes over the samples, no heap.
/// (The profiled cost of calibrated_residual does not compare fairly:
/// profiling the true points over three dimensions favours the sensor model
/// even on field-noise data.)
template <class Scalar, class Derived>
NoiseFrameComparison<Scalar> compare_noise_frames(const Eigen::MatrixBase<Derived>& X,
                                                  const Calibration<Scalar>& sensor,
                                                  const Calibration<Scalar>& field) {
  NoiseFrameComparison<Scalar> out;
  const Eigen::Index n = X.rows();
  if (n < 2 || !(sensor.field > 0) || !(field.field > 0)) return out;
  Vector9<Scalar> ts = calibration_parameters(sensor);
  ts.template tail<6>() /= sensor.field;
  const auto frame = detail::ellipsoid_frame<Scalar>(ts);
  if (!frame.ok || !field.G.allFinite() || !field.b.allFinite()) return out;
  // e (orthogonal distance), d (calibrated distance), log w of sample r.
  auto terms = [&](Eigen::Index r, Scalar& e, Scalar& d, Scalar& lw) {
    const Vector3<Scalar> x = X.row(r).transpose().template cast<Scalar>();
    e = detail::orthogonal_residual_in<Scalar>(x, ts, frame, nullptr);
    const Vector3<Scalar> y = field.G * (x - field.b);
    const Scalar ny = y.norm(), nh = (field.G.transpose() * y).norm();
    d = ny - field.field;
    lw = ny > 0 && nh > 0 ? std::log(nh / ny) : Scalar(0);  // the centre: no normal
  };
  Scalar se = 0, sd = 0, slw = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    Scalar e, d, lw;
    terms(r, e, d, lw);
    se += e * e;
    sd += d * d;
    slw += lw;
  }
  const Scalar N = static_cast<Scalar>(n);
  if (!(se > 0) || !(sd > 0) || !std::isfinite(se + sd + slw)) return out;
  out.sensor_cost = se;
  out.field_cost = sd * std::exp(-2 * slw / N);
  out.log_likelihood_ratio = N / 2 * std::log(out.sensor_cost / out.field_cost);
  const Scalar ms = se / N, mf = sd / N;
  const Scalar c = std::log(ms / mf) / 2;
  Scalar sum = 0, sq = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    Scalar e, d, lw;
    terms(r, e, d, lw);
    const Scalar m = c + lw - d * d / (2 * mf) + e * e / (2 * ms);
    sum += m;
    sq += m * m;
  }
  const Scalar mean = sum / N;
  const Scalar var = std::max(Scalar(0), sq / N - mean * mean);
  out.z = var > 0 ? out.log_likelihood_ratio / std::sqrt(N * var)
                  : (out.log_likelihood_ratio > 0 ? std::numeric_limits<Scalar>::infinity()
                                                  : Scalar(0));
  out.ok = std::isfinite(out.log_likelihood_ratio);
  return out;
}

}  // namespace magcal
