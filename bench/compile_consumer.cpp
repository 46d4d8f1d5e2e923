// The consumer translation unit of bench/compile_time.py: includes the
// umbrella header and calls fit_method<double> on an Eigen::MatrixXd, as a
// navigation code base would. Compiled once header-only and once against
// magcal::instances (MAGCAL_EXTERN_INSTANCES), then linked and run.
#include <magcal/magcal.hpp>

#include <cmath>
#include <cstdio>

int main() {
  Eigen::MatrixXd X(400, 3);
  for (int i = 0; i < 400; ++i) {
    const double z = 1 - 2 * (i + 0.5) / 400, t = 2.39996 * i, r = std::sqrt(1 - z * z);
    const Eigen::Vector3d u(r * std::cos(t), r * std::sin(t), z);
    X.row(i) = (Eigen::Vector3d(1.2, 0.9, 1.0).asDiagonal() * u * 48.5 +
                Eigen::Vector3d(12, -7, 30))
                   .transpose();
  }
  const auto fit = magcal::fit_method<double>(X, "auto");
  if (!fit) {
    std::printf("%s\n", fit.message().c_str());
    return 1;
  }
  std::printf("b = %.6f %.6f %.6f\n", fit->calibration.b[0], fit->calibration.b[1],
              fit->calibration.b[2]);
  return 0;
}
