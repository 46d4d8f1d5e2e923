// Calibrates a magnetometer log (CSV of mx,my,mz) with any method of
// fit_method (default: the paper's GA), prints the calibration and the
// verdict of its diagnostics.
//   magcal_calibrate [--method NAME] [--field F] [--exact] FILE.csv
// --exact prints b, G (row-major, one line) and the verdict with every digit
// (%.17g), for the test that C++ and Python give the same calibration
// (tests/python/test_one_vocabulary.py).
#include <magcal/magcal.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "csv.hpp"

namespace {

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s [--method NAME] [--field F] [--exact] FILE.csv\n", argv0);
  return 2;
}

void print_exact(const magcal::MethodFit<double>& fit) {
  const auto& c = fit.calibration;
  std::printf("b %.17g %.17g %.17g\n", c.b[0], c.b[1], c.b[2]);
  std::printf("G");
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) std::printf(" %.17g", c.G(r, k));
  std::printf("\n");
  if (fit.diagnostics) {
    std::printf("verdict %s\n", magcal::name_of(fit.diagnostics->verdict));
    std::printf("warns %d\n", fit.diagnostics->warns() ? 1 : 0);
  }
}

void print_report(const Eigen::MatrixXd& X, const magcal::MethodFit<double>& fit, double ms) {
  // Spread of the raw norm about its mean, for comparison.
  const Eigen::VectorXd raw = X.rowwise().norm();
  const double raw_spread = std::sqrt((raw.array() - raw.mean()).square().mean()) / raw.mean();
  const auto& c = fit.calibration;
  std::printf("method         %s\n", magcal::name_of(fit.method));
  std::printf("samples        %lld\n", static_cast<long long>(fit.n_samples));
  if (fit.method == magcal::Method::ga || fit.method == magcal::Method::plane) {
    std::printf("plane (a,b,g)  %.6f %.6f %.6f\n", fit.plane.normal[0], fit.plane.normal[1],
                fit.plane.normal[2]);
    std::printf("lambda         %.6g (input units^4)\n", fit.lambda);
  }
  std::printf("b              %.6f %.6f %.6f\n", c.b[0], c.b[1], c.b[2]);
  for (int r = 0; r < 3; ++r)
    std::printf("%s %.6g %.6g %.6g\n", r == 0 ? "G             " : "              ", c.G(r, 0),
                c.G(r, 1), c.G(r, 2));
  std::printf("norm spread    raw %.4f -> calibrated %.4f (std/mean)\n", raw_spread,
              fit.norm.spread());
  if (!fit.ga.history.empty())
    std::printf("GA             %d generations, %lld evaluations\n",
                static_cast<int>(fit.ga.history.size()),
                static_cast<long long>(fit.ga.evaluations));
  if (fit.diagnostics)
    std::printf("verdict        %s: %s\n", magcal::name_of(fit.diagnostics->verdict),
                fit.diagnostics->reason);
  std::printf("time           %.1f ms\n", ms);
}

}  // namespace

int main(int argc, char** argv) {
  std::string method = "ga", file;
  magcal::MethodSettings set;
  bool exact = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--method") && i + 1 < argc) {
      method = argv[++i];
    } else if (!std::strcmp(argv[i], "--field") && i + 1 < argc) {
      set.fit.field = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--exact")) {
      exact = true;
    } else if (argv[i][0] != '-' && file.empty()) {
      file = argv[i];
    } else {
      return usage(argv[0]);
    }
  }
  if (file.empty()) return usage(argv[0]);
  Eigen::MatrixXd X;
  std::string err;
  if (!read_xyz_csv(file, X, err)) {
    std::fprintf(stderr, "magcal: %s\n", err.c_str());
    return 1;
  }
  const auto t0 = std::chrono::steady_clock::now();
  const auto fit = magcal::fit_method<double>(X, method.c_str(), set);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!fit) {
    std::fprintf(stderr, "magcal: %s\n", fit.message().c_str());
    return 1;
  }
  if (exact) {
    print_exact(fit.value());
    return 0;
  }
  print_report(X, fit.value(), ms);
  return fit->diagnostics && fit->diagnostics->warns() ? 3 : 0;
}
