// Shared helpers for magcal's Catch2 tests: explicit-instantiation
// declarations (compile time), error measures, random planes, a tiny CSV
// reader for the bundled recordings.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <magcal/magcal.hpp>

#include "synthetic.hpp"

// The fit entry points come compiled from magcal::instances (linked by the
// test targets: MAGCAL_EXTERN_INSTANCES makes magcal.hpp declare them
// extern), so each test file compiles in seconds.

namespace magcal_test {

// Out-of-line forwarders (defined in instances_solver.test.cpp) for the
// PlaneSolver / PaperFitness members that go through the vectorised plane
// kernel: GCC inlines (and so recompiles) in-class members despite an extern
// template declaration. Each calls exactly the named member.
double solver_lambda(const magcal::PlaneSolver<double>& s, const Eigen::Vector3d& normal);
bool solver_admissible(const magcal::PlaneSolver<double>& s, const Eigen::Vector3d& normal);
void solver_lambda_batch(const magcal::PlaneSolver<double>& s, const Eigen::Vector3d* normals,
                         double* out, int count, bool* valid);
magcal::Result<magcal::PlaneSolution<double>> solver_solve(const magcal::PlaneSolver<double>& s,
                                                           const magcal::Plane<double>& plane);
double paper_fitness(const magcal::PaperFitness<double>& f, const Eigen::Vector3d& genes);
void paper_fitness_batch(const magcal::PaperFitness<double>& f, const Eigen::Vector3d* genes,
                         double* out, int n);

/// ||a - b|| / ||b|| (Frobenius for matrices).
template <class A, class B>
double rel(const A& a, const B& b) {
  return (a - b).norm() / b.norm();
}
inline double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

/// Distance between two vectors up to a common sign (k and -k are the same quadric).
template <class A, class B>
double rel_up_to_sign(const A& a, const B& b) {
  return std::min((a - b).norm(), (a + b).norm()) / b.norm();
}

/// Signed difference of two angles in degrees, in (-180, 180].
inline double angle_diff_deg(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d <= -180) d += 360;
  return d;
}

/// Adjugate of a 3x3 matrix from its cofactors (valid for singular matrices).
inline Eigen::Matrix3d adjugate(const Eigen::Matrix3d& H) {
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      C(i, j) = H(i1, j1) * H(i2, j2) - H(i1, j2) * H(i2, j1);  // cyclic: sign included
    }
  return C.transpose();
}

/// A random plane normal whose largest-magnitude component is on `axis`
/// (so Plane::branch() is that axis), with random signs and magnitude.
inline Eigen::Vector3d normal_on_branch(std::mt19937_64& rng, int axis) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Vector3d n(u(rng), u(rng), u(rng));
  const double big = 1.0 + 0.5 * std::abs(u(rng));
  n[axis] = (u(rng) < 0 ? -big : big);
  std::uniform_real_distribution<double> s(0.1, 10.0);
  return n * s(rng);
}

/// sum_i (k . m(x_i))^2 over raw samples, evaluated in long double.
inline long double lambda_direct(const Eigen::Matrix<double, 10, 1>& k, const Eigen::MatrixXd& X) {
  long double sum = 0;
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    const long double x = X(r, 0), y = X(r, 1), z = X(r, 2);
    const long double m[10] = {x * x, y * y, z * z, x * y, y * z, x * z, x, y, z, 1.0L};
    long double g = 0;
    for (int i = 0; i < 10; ++i) g += static_cast<long double>(k[i]) * m[i];
    sum += g * g;
  }
  return sum;
}

/// Spread (std / mean) of the norms of the rows of X.
inline double raw_norm_spread(const Eigen::MatrixXd& X) {
  const Eigen::VectorXd nrm = X.rowwise().norm();
  const double mean = nrm.mean();
  const double var = (nrm.array() - mean).square().mean();
  return std::sqrt(var) / mean;
}

inline bool file_exists(const std::string& path) { return std::ifstream(path).good(); }

/// Reads a CSV of three numeric columns; the first line is a header and is
/// skipped. Returns false (X empty) when the file cannot be opened or a row
/// does not hold three numbers.
inline bool read_csv(const std::string& path, Eigen::MatrixXd& X) {
  X.resize(0, 3);
  std::ifstream in(path);
  if (!in) return false;
  std::string line;
  std::getline(in, line);  // header mx,my,mz
  std::vector<double> v;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    for (char& c : line)
      if (c == ',' || c == ';' || c == '\t') c = ' ';
    std::istringstream ss(line);
    double a = 0, b = 0, c = 0;
    if (!(ss >> a >> b >> c)) return false;
    v.push_back(a);
    v.push_back(b);
    v.push_back(c);
  }
  const Eigen::Index n = static_cast<Eigen::Index>(v.size() / 3);
  X.resize(n, 3);
  for (Eigen::Index r = 0; r < n; ++r)
    for (int j = 0; j < 3; ++j) X(r, j) = v[static_cast<std::size_t>(3 * r + j)];
  return true;
}

/// Samples on the one-sheet hyperboloid x^2 + y^2 - z^2 = 1, |z| <= 1, with
/// noise `noise`: a quadric whose z-sections are ellipses, but no ellipsoid.
/// About half of all planes cut it in hyperbolas.
inline Eigen::MatrixXd hyperboloid_samples(int n = 400, double noise = 1e-3, std::uint64_t seed = 3) {
  Eigen::MatrixXd X(n, 3);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> nd(0.0, noise);
  for (int i = 0; i < n; ++i) {
    const double z = 2 * u(rng) - 1, phi = 2 * M_PI * u(rng), r = std::sqrt(1 + z * z);
    X.row(i) = Eigen::RowVector3d(r * std::cos(phi) + nd(rng), r * std::sin(phi) + nd(rng), z + nd(rng));
  }
  return X;
}

/// A small GA for unit tests (the paper's 400 x 600 is run once, in ga.test.cpp).
inline magcal::GaSettings small_ga(std::uint64_t seed = 7, int population = 40,
                                   int generations = 30) {
  magcal::GaSettings s;
  s.population = population;
  s.generations = generations;
  s.seed = seed;
  return s;
}

}  // namespace magcal_test
