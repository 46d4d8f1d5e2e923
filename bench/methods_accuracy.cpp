// Accuracy of every calibration method on synthetic data with known truth:
// heading RMS error over tilted test attitudes (after removing the constant
// unobservable rotation), hard-iron error and shape error of G^T G, for
// full / hemisphere / 70 deg cap / vehicle +-20 deg / +-5 deg coverage,
// noise 0.5 / 1 / 2 % and N = 200 / 1000 / 5000.
//
//   methods_accuracy [seeds=10] [csv-file]
//
// Prints one table per coverage case (median over seeds and over the noise
// and N grid of the per-run metric, and the number of failed runs), then the
// per-configuration medians to the CSV file if one is given.
// Uses tests/cpp/synthetic.hpp for the data (compile with -I tests/cpp).
// g++ 12 -O3 reports a false -Wmaybe-uninitialized inside Eigen's
// tridiagonalization (SelfAdjointEigenSolver<10x10>, used by the paper's
// reference path) in this translation unit.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <magcal/magcal.hpp>
#include <magcal/methods/registry.hpp>

#include "synthetic.hpp"

namespace {

using magcal::Calibration;
using magcal::FitReport;
using magcal::Result;

struct CaseDef {
  const char* name;
  magcal_test::Coverage coverage;
  double cap_deg, tilt_deg;
};

const CaseDef kCases[] = {
    {"full", magcal_test::Coverage::full, 0, 0},
    {"cap90", magcal_test::Coverage::cap, 90, 0},
    {"cap70", magcal_test::Coverage::cap, 70, 0},
    {"tilt20", magcal_test::Coverage::vehicle, 0, 20},
    {"tilt5", magcal_test::Coverage::vehicle, 0, 5},
};

using Fit = std::function<Result<FitReport<double>>(const Eigen::MatrixXd&)>;

struct MethodDef {
  std::string name;
  Fit fit;
};

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

}  // namespace

int main(int argc, char** argv) {
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 10;
  FILE* csv = argc > 2 ? std::fopen(argv[2], "w") : nullptr;
  magcal::GaSettings ga = magcal::GaSettings::fast();
  ga.threads = 1;
  auto refined = [](const Eigen::MatrixXd& X, const Result<FitReport<double>>& start) {
    if (!start) return start;
    return magcal::fit_refined(X, start->calibration);
  };
  std::vector<MethodDef> methods = {
      {"minmax", [](const Eigen::MatrixXd& X) { return magcal::fit_minmax<double>(X); }},
      {"sphere", [](const Eigen::MatrixXd& X) { return magcal::fit_sphere<double>(X); }},
      {"li-griffiths", [](const Eigen::MatrixXd& X) { return magcal::fit_li_griffiths<double>(X); }},
      {"als", [](const Eigen::MatrixXd& X) { return magcal::fit_als<double>(X); }},
      {"ga-paper", [ga](const Eigen::MatrixXd& X) { return magcal::fit_ga<double>(X, ga); }},
      {"ga-sampson",
       [ga](const Eigen::MatrixXd& X) {
         return magcal::fit_ga_scale_free<double>(X, ga, {}, magcal::PlaneQuality::sampson);
       }},
      {"ga-spread",
       [ga](const Eigen::MatrixXd& X) {
         return magcal::fit_ga_scale_free<double>(X, ga, {}, magcal::PlaneQuality::norm_spread);
       }},
      {"lg+refine",
       [refined](const Eigen::MatrixXd& X) {
         return refined(X, magcal::fit_li_griffiths<double>(X));
       }},
      {"als+refine",
       [refined](const Eigen::MatrixXd& X) { return refined(X, magcal::fit_als<double>(X)); }},
      {"ga-paper+refine",
       [refined, ga](const Eigen::MatrixXd& X) {
         return refined(X, magcal::fit_ga<double>(X, ga));
       }},
      {"auto", [](const Eigen::MatrixXd& X) { return magcal::fit_auto<double>(X); }},
  };
  const double noises[] = {0.005, 0.01, 0.02};
  const int sizes[] = {200, 1000, 5000};
  magcal::HeadingTestSettings hts;  // tilts up to 30 deg, dip 60 deg
  if (csv) std::fprintf(csv, "case,noise,n,method,heading_deg,bias,shape,failures\n");
  std::printf("Median over %d seeds x noise {0.5,1,2}%% x N {200,1000,5000}; heading RMS over "
              "yaw x roll,pitch in {-30,0,30} deg, dip 60 deg, after removing the constant "
              "rotation; bias = |b - b_true| / F; shape = |H - H_true|_F / |H_true|_F\n",
              seeds);
  for (const CaseDef& cd : kCases) {
    std::map<std::string, std::vector<double>> hd, bi, sh;
    std::map<std::string, int> fails;
    for (double noise : noises)
      for (int n : sizes) {
        std::map<std::string, std::vector<double>> chd, cbi, csh;
        std::map<std::string, int> cf;
        for (int s = 0; s < seeds; ++s) {
          magcal_test::Spec sp;
          sp.coverage = cd.coverage;
          sp.cap_deg = cd.cap_deg;
          sp.tilt_deg = cd.tilt_deg;
          sp.noise = noise;
          sp.n = n;
          sp.seed = 1000 + static_cast<std::uint64_t>(s);
          const auto c = magcal_test::make_case(sp);
          Calibration<double> truth;
          truth.G = c.K.inverse();
          truth.b = c.b;
          const Eigen::Matrix3d Ht = c.H();
          for (const auto& m : methods) {
            const auto r = m.fit(c.X);
            if (!r) {
              ++cf[m.name];
              ++fails[m.name];
              continue;
            }
            const double h = magcal::heading_rms_error(r->calibration, truth, hts);
            const double be = (r->calibration.b - c.b).norm() / c.field;
            const double se = (r->calibration.H() / (c.field * c.field) - Ht).norm() / Ht.norm();
            chd[m.name].push_back(h);
            cbi[m.name].push_back(be);
            csh[m.name].push_back(se);
            hd[m.name].push_back(h);
            bi[m.name].push_back(be);
            sh[m.name].push_back(se);
          }
        }
        if (csv)
          for (const auto& m : methods)
            std::fprintf(csv, "%s,%g,%d,%s,%.5g,%.5g,%.5g,%d\n", cd.name, noise, n,
                         m.name.c_str(), median(chd[m.name]), median(cbi[m.name]),
                         median(csh[m.name]), cf[m.name]);
      }
    std::printf("\n%-8s %-16s %12s %10s %10s %6s\n", cd.name, "method", "heading deg", "bias",
                "shape", "fails");
    for (const auto& m : methods)
      std::printf("%-8s %-16s %12.3f %10.2e %10.2e %6d\n", "", m.name.c_str(),
                  median(hd[m.name]), median(bi[m.name]), median(sh[m.name]), fails[m.name]);
    std::fflush(stdout);
  }
  if (csv) std::fclose(csv);
  return 0;
}
