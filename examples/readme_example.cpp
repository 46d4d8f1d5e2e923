#include <magcal/magcal.hpp>
#include <cstdio>

int main() {
  // Raw samples, one per row (N x 3), here from a simulated tumble.
  Eigen::MatrixXd X(500, 3);
  for (int i = 0; i < 500; ++i) {
    double z = 1 - 2 * (i + 0.5) / 500, t = 2.39996 * i, r = std::sqrt(1 - z * z);
    Eigen::Vector3d u(r * std::cos(t), r * std::sin(t), z);
    X.row(i) = (Eigen::Vector3d(1.2, 0.9, 1.0).asDiagonal() * u * 48.5 +
                Eigen::Vector3d(12, -7, 30)).transpose();
  }
  magcal::MethodSettings set;
  set.fit.field = 48.5;  // scale calibrated output to 48.5 uT
  auto fit = magcal::fit_method<double>(X, "auto", set);  // or "ga": the paper's GA
  if (!fit) { std::printf("%s\n", fit.message().c_str()); return 1; }
  const magcal::Calibration<double>& cal = fit->calibration;
  Eigen::Vector3d m = cal.apply(X.row(0).transpose());  // G (x - b)
  std::printf("b = %.3f %.3f %.3f, |m| = %.3f, spread %.2e\n",
              cal.b[0], cal.b[1], cal.b[2], m.norm(), fit->norm.spread());
  std::printf("%s: %s\n", magcal::name_of(fit->diagnostics->verdict), fit->diagnostics->reason);
}
