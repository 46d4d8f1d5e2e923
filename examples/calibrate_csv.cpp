// Calibrates a magnetometer log (CSV of mx,my,mz) with the paper's method:
// the GA searches the intersecting plane, then the plane-constrained
// ellipsoid fit gives G and b.  Usage: magcal_calibrate FILE.csv [field]
#include <magcal/magcal.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "csv.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s FILE.csv [field]\n", argv[0]);
    return 2;
  }
  Eigen::MatrixXd X;
  std::string err;
  if (!read_xyz_csv(argv[1], X, err)) {
    std::fprintf(stderr, "magcal: %s\n", err.c_str());
    return 1;
  }
  magcal::FitSettings opt;
  if (argc > 2) opt.field = std::atof(argv[2]);
  const auto t0 = std::chrono::steady_clock::now();
  const auto fit = magcal::fit_ga<double>(X, magcal::GaSettings::paper(), opt);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!fit) {
    std::fprintf(stderr, "magcal: %s\n", fit.message().c_str());
    return 1;
  }
  // Spread of the raw norm about its mean, for comparison.
  const Eigen::VectorXd raw = X.rowwise().norm();
  const double raw_spread =
      std::sqrt((raw.array() - raw.mean()).square().mean()) / raw.mean();
  const auto& c = fit->calibration;
  std::printf("samples        %lld\n", static_cast<long long>(fit->n_samples));
  std::printf("plane (a,b,g)  %.6f %.6f %.6f\n", fit->plane.normal[0], fit->plane.normal[1],
              fit->plane.normal[2]);
  std::printf("lambda         %.6g (input units^4)\n", fit->lambda);
  std::printf("b              %.6f %.6f %.6f\n", c.b[0], c.b[1], c.b[2]);
  std::printf("G              %.6g %.6g %.6g\n", c.G(0, 0), c.G(0, 1), c.G(0, 2));
  std::printf("               %.6g %.6g %.6g\n", c.G(1, 0), c.G(1, 1), c.G(1, 2));
  std::printf("               %.6g %.6g %.6g\n", c.G(2, 0), c.G(2, 1), c.G(2, 2));
  std::printf("norm spread    raw %.4f -> calibrated %.4f (std/mean)\n", raw_spread,
              fit->norm.spread());
  std::printf("GA             %d x %d, %lld evaluations, %.1f ms\n",
              static_cast<int>(fit->ga.history.size()), magcal::GaSettings::paper().population,
              static_cast<long long>(fit->ga.evaluations), ms);
  return fit->norm.spread() < raw_spread ? 0 : 1;
}
