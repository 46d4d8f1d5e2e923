// magcal Python bindings: definitions of kernels.hpp, included only by
// kernels_double.cpp and kernels_float.cpp.
#pragma once

#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "kernels.hpp"
#include "magcal/paper/plane_solver.hpp"
#include "magcal/scatter.hpp"

namespace magcal_py {

template <class S, class T>
magcal::Error plane_lambda_rows(const RowsMap<T>& X, const RowsMap<double>& normals,
                                bool reference, double* out) {
  const auto cs = magcal::condition_samples<S>(X);
  if (!cs) return cs.error();
  const Eigen::Index M = normals.rows();
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  if (reference) {
    for (Eigen::Index i = 0; i < M; ++i) {
      const magcal::Plane<S> plane(magcal::Vector3<S>(normals.row(i).transpose().template cast<S>()));
      const auto sol = magcal::solve_plane_reference(cs.value(), plane);
      out[i] = sol ? static_cast<double>(cs->to_input_lambda(sol->lambda)) : nan;
    }
    return magcal::Error{};
  }
  const auto solver = magcal::PlaneSolver<S>::create(cs.value());
  if (!solver) return solver.error();
  // The batched kernel (PlaneSolver::lambda_batch: planes grouped by branch,
  // kBatch lanes at a time) on blocks of kBlock planes. lambda_batch reads
  // packed Vector3d; the normals (the Eigen::Map `normals`, any strides) are
  // copied block by block into a stack buffer (24 KiB; 1-2 ns per plane,
  // a visible share of the 15-45 ns kernel: docs/benchmarks.md, Python).
  constexpr Eigen::Index kBlock = 1024;
  using N3 = Eigen::Matrix<double, 3, 1>;
  N3 buf[kBlock];
  S lam[kBlock];
  for (Eigen::Index c0 = 0; c0 < M; c0 += kBlock) {
    const Eigen::Index m = M - c0 < kBlock ? M - c0 : kBlock;
    for (Eigen::Index i = 0; i < m; ++i) buf[i] = normals.row(c0 + i).transpose();
    solver->lambda_batch(buf, lam, static_cast<int>(m));
    for (Eigen::Index i = 0; i < m; ++i)
      out[c0 + i] = std::isfinite(lam[i]) ? static_cast<double>(cs->to_input_lambda(lam[i])) : nan;
  }
  return magcal::Error{};
}

template <class S>
magcal::Error bench_lambda_batch_rows(const RowsMap<double>& X, const RowsMap<double>& normals,
                                      int repeats, double* seconds) {
  const auto cs = magcal::condition_samples<S>(X);
  if (!cs) return cs.error();
  const auto solver = magcal::PlaneSolver<S>::create(cs.value());
  if (!solver) return solver.error();
  // Set-up outside the timed region: normals as packed Vector3d (what the
  // C++ benchmark and the GA pass), one output buffer.
  const Eigen::Index M = normals.rows();
  std::vector<Eigen::Matrix<double, 3, 1>> ns(static_cast<std::size_t>(M));
  for (Eigen::Index i = 0; i < M; ++i) ns[static_cast<std::size_t>(i)] = normals.row(i).transpose();
  std::vector<S> out(static_cast<std::size_t>(M));
  volatile S sink = 0;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    solver->lambda_batch(ns.data(), out.data(), static_cast<int>(M));
    const auto t1 = std::chrono::steady_clock::now();
    seconds[r] = std::chrono::duration<double>(t1 - t0).count();
    sink = sink + (M > 0 ? out[0] : S(0));
  }
  return magcal::Error{};
}

#define MAGCAL_PY_INSTANTIATE_KERNELS(S, T)                                                \
  template magcal::Error plane_lambda_rows<S, T>(const RowsMap<T>&, const RowsMap<double>&, \
                                                 bool, double*);

#define MAGCAL_PY_INSTANTIATE_BENCH(S)                                                     \
  template magcal::Error bench_lambda_batch_rows<S>(const RowsMap<double>&,                \
                                                    const RowsMap<double>&, int, double*);

}  // namespace magcal_py
