// Synthetic magnetometer data with known truth: m_b = K m_n + b + w (Eq. 2).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace magcal_test {

enum class Coverage {
  full,     ///< orientations over the whole sphere
  cap,      ///< field directions within `cap_deg` of the body z axis
  vehicle,  ///< any yaw, roll and pitch within +-`tilt_deg`
  plane,    ///< rotation about the body z axis only (level turntable)
};

struct Spec {
  Coverage coverage = Coverage::full;
  int n = 1000;
  double noise = 0.0;          ///< white noise sigma, as a fraction of the field
  double field = 1.0;          ///< true field strength (units of the output)
  double cap_deg = 90.0;
  double tilt_deg = 20.0;
  double inclination_deg = 60.0;  ///< dip of the Earth field (vehicle/plane cases)
  std::uint64_t seed = 1;
  /// Noise in the field, before the distortion: m_b = K (m_n + w) + b
  /// (disturbances), instead of in the sensor, m_b = K m_n + b + w.
  bool field_noise = false;
};

struct Case {
  Eigen::Matrix3d K;        ///< soft iron and scale, m_b = K m_n + b
  Eigen::Vector3d b;        ///< hard iron
  double field = 1;
  Eigen::MatrixXd X;        ///< N x 3 raw samples
  Eigen::MatrixXd truth;    ///< N x 3 noise-free m_n
  std::vector<Eigen::Matrix3d> attitude;  ///< body-to-NED rotations (vehicle/plane)

  /// H = G^T G of the true calibration when the fit is asked for norm `field`.
  Eigen::Matrix3d H() const {
    const Eigen::Matrix3d G = K.inverse();
    return G.transpose() * G;
  }
};

/// Body-to-NED rotation from yaw, pitch, roll (aerospace z-y-x sequence).
inline Eigen::Matrix3d ypr(double yaw, double pitch, double roll) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// A default, clearly non-trivial distortion: scale 0.8-1.25, skew, offset.
inline Eigen::Matrix3d default_K() {
  Eigen::Matrix3d K;
  K << 1.20, 0.08, -0.05,  //
      0.03, 0.85, 0.07,    //
      -0.04, 0.02, 1.05;
  return K;
}

inline Case make_case(const Spec& s, const Eigen::Matrix3d& K = default_K(),
                      const Eigen::Vector3d& b = Eigen::Vector3d(0.4, -0.25, 0.6)) {
  std::mt19937_64 rng(s.seed);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  const double deg = M_PI / 180.0;
  const double inc = s.inclination_deg * deg;
  const Eigen::Vector3d f_ned(std::cos(inc), 0.0, std::sin(inc));
  Case c;
  c.K = K;  // raw = K (field * unit direction) + b
  c.b = b * s.field;
  c.field = s.field;
  c.X.resize(s.n, 3);
  c.truth.resize(s.n, 3);
  for (int i = 0; i < s.n; ++i) {
    Eigen::Vector3d u = Eigen::Vector3d::UnitZ();
    switch (s.coverage) {
      case Coverage::full: {
        u = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized();
        break;
      }
      case Coverage::cap: {
        const double cmin = std::cos(s.cap_deg * deg);
        const double z = cmin + (1.0 - cmin) * ud(rng);  // uniform on the cap
        const double phi = 2 * M_PI * ud(rng);
        const double r = std::sqrt(std::max(0.0, 1 - z * z));
        u = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
        break;
      }
      case Coverage::vehicle: {
        const double t = s.tilt_deg * deg;
        const Eigen::Matrix3d R =
            ypr(2 * M_PI * ud(rng), t * (2 * ud(rng) - 1), t * (2 * ud(rng) - 1));
        c.attitude.push_back(R);
        u = R.transpose() * f_ned;
        break;
      }
      case Coverage::plane: {
        const Eigen::Matrix3d R = ypr(2 * M_PI * ud(rng), 0, 0);
        c.attitude.push_back(R);
        u = R.transpose() * f_ned;
        break;
      }
    }
    const Eigen::Vector3d mn = s.field * u;
    const Eigen::Vector3d w(nd(rng), nd(rng), nd(rng));
    c.truth.row(i) = mn.transpose();
    const Eigen::Vector3d e = s.noise * s.field * w;
    c.X.row(i) = (s.field_noise ? Eigen::Vector3d(K * (mn + e) + c.b)
                                : Eigen::Vector3d(K * mn + c.b + e))
                     .transpose();
  }
  return c;
}

}  // namespace magcal_test
