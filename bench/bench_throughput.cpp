// Fitness-evaluation throughput of the plane-constrained fit and the GA.
// Run: build/bench/magcal_bench   (items_per_second = evaluations or samples /s)
#include <benchmark/benchmark.h>

#include <magcal/magcal.hpp>

#include <algorithm>
#include <string>

#include "bench_data.hpp"

namespace {

template <class Scalar>
struct Fixture {
  Eigen::MatrixXd X = magcal_bench::tumble(1000);
  magcal::ConditionedScatter<Scalar> cs =
      magcal::condition_samples<Scalar>(X.cast<Scalar>().eval()).value();
  magcal::PlaneSolver<Scalar> solver = magcal::PlaneSolver<Scalar>::create(cs).value();
  std::vector<Eigen::Vector3d> normals = magcal_bench::random_normals(4096);
  static const Fixture& get() {
    static const Fixture f;
    return f;
  }
};

// Baseline: the 10x10 reference path (Cholesky reduction + symmetric eigen).
template <class Scalar>
void BM_Reference10x10(benchmark::State& st) {
  const auto& f = Fixture<Scalar>::get();
  std::size_t i = 0;
  for (auto _ : st) {
    const auto r = magcal::solve_plane_reference(
        f.cs, magcal::Plane<Scalar>(f.normals[i++ % f.normals.size()].template cast<Scalar>()));
    benchmark::DoNotOptimize(r.value().lambda);
  }
  st.SetItemsProcessed(st.iterations());
}

// Fast path, one plane per call (lambda only).
template <class Scalar>
void BM_FastOne(benchmark::State& st) {
  const auto& f = Fixture<Scalar>::get();
  std::vector<magcal::Vector3<Scalar>> ns;
  for (const auto& n : f.normals) ns.push_back(n.template cast<Scalar>());
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(f.solver.lambda(ns[i++ & 4095]));
  }
  st.SetItemsProcessed(st.iterations());
}

// Fast path, a population of 4096 planes per call, vectorised across planes.
template <class Scalar>
void BM_FastBatch(benchmark::State& st) {
  const auto& f = Fixture<Scalar>::get();
  std::vector<Scalar> out(f.normals.size());
  for (auto _ : st) {
    f.solver.lambda_batch(f.normals.data(), out.data(), static_cast<int>(f.normals.size()));
    benchmark::DoNotOptimize(out.data());
  }
  st.SetItemsProcessed(st.iterations() * static_cast<long long>(f.normals.size()));
}

// The paper's fitness (lambda plus the ellipsoid test), batched.
template <class Scalar>
void BM_PaperFitnessBatch(benchmark::State& st) {
  const auto& f = Fixture<Scalar>::get();
  const magcal::PaperFitness<Scalar> fit(f.solver);
  std::vector<double> out(f.normals.size());
  for (auto _ : st) {
    fit.evaluate(f.normals.data(), out.data(), static_cast<int>(f.normals.size()));
    benchmark::DoNotOptimize(out.data());
  }
  st.SetItemsProcessed(st.iterations() * static_cast<long long>(f.normals.size()));
}

// The paper's full GA (Table 1: 400 x 600) and the fast preset.
void BM_GA(benchmark::State& st) {
  const auto& f = Fixture<double>::get();
  const magcal::PaperFitness<double> fit(f.solver);
  magcal::GaSettings set = st.range(0) ? magcal::GaSettings::paper() : magcal::GaSettings::fast();
  set.threads = static_cast<int>(st.range(1));
  std::int64_t evals = 0;
  for (auto _ : st) {
    const auto r = magcal::run_ga(fit, set);
    evals += r.value().evaluations;
    benchmark::DoNotOptimize(r.value().fitness);
  }
  st.SetItemsProcessed(evals);
  st.SetLabel(std::string(st.range(0) ? "paper" : "fast") + ", threads=" + std::to_string(set.threads));
}

// J^T J accumulation, samples per second, streamed: one chunk of 4096
// samples (a stand-in for a sensor's buffer) is fed repeatedly until N
// samples are in, so memory is the accumulator (state_bytes) plus the chunk
// whatever N. arg 1: 1 = add_rows (blocked), 0 = add() per sample (rank-1
// update, the baseline).
void BM_Accumulate(benchmark::State& st) {
  const std::int64_t n = st.range(0);
  const bool blocked = st.range(1) != 0;
  static const Eigen::MatrixXd chunk = magcal_bench::tumble(4096);
  for (auto _ : st) {
    magcal::ScatterAccumulator<double> acc;
    for (std::int64_t done = 0; done < n;) {
      const Eigen::Index m = static_cast<Eigen::Index>(std::min<std::int64_t>(4096, n - done));
      if (blocked) {
        acc.add_rows(chunk.topRows(m));
      } else {
        for (Eigen::Index r = 0; r < m; ++r) acc.add(chunk.row(r).transpose());
      }
      done += m;
    }
    benchmark::DoNotOptimize(acc.raw());
  }
  st.SetItemsProcessed(st.iterations() * n);
  st.counters["ns_per_sample"] = benchmark::Counter(
      static_cast<double>(st.iterations() * n), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["state_bytes"] = static_cast<double>(sizeof(magcal::ScatterAccumulator<double>));
  st.SetLabel(blocked ? "add_rows" : "add");
}

// End-to-end C++ fits: fit_method(X, name) (conditioning, the method, the
// norm statistics), default options (the paper's GA for ga / ga-scale-free)
// except the judge (MethodSettings::diagnose off: the fit alone, as measured
// before diagnose() became fit_method's last stage).
void BM_Fit(benchmark::State& st) {
  static const char* names[] = {"minmax", "sphere", "li-griffiths", "als",
                                "ga",     "ga-scale-free", "auto"};
  const char* name = names[st.range(0)];
  const int n = static_cast<int>(st.range(1));
  const Eigen::MatrixXd X = magcal_bench::tumble(n);
  magcal::MethodSettings settings;
  settings.diagnose = false;
  for (auto _ : st) {
    const auto r = magcal::fit_method<double>(X, name, settings);
    if (!r.ok()) st.SkipWithError("fit failed");
    benchmark::DoNotOptimize(r);
  }
  st.SetItemsProcessed(st.iterations() * n);
  st.SetLabel(std::string(name) + " N=" + std::to_string(n));
}

// auto's stages after the Sampson refinements, as ratios within this
// binary: 0 = Sampson only (AutoSettings::orthogonal_polish off), 1 = the
// orthogonal polish, 2 = the polish and the noise-frame choice
// (select_noise_frame, the default).
void BM_AutoPolish(benchmark::State& st) {
  const int stage = static_cast<int>(st.range(0));
  const int n = static_cast<int>(st.range(1));
  const Eigen::MatrixXd X = magcal_bench::tumble(n);
  magcal::AutoSettings set;
  set.orthogonal_polish = stage >= 1;
  set.select_noise_frame = stage >= 2;
  set.diagnose = false;  // the fit's stages only
  for (auto _ : st) {
    const auto r = magcal::run_auto<double>(X, set);
    if (!r.ok() || r->polished != (stage >= 1) || r->noise_frames.ok != (stage >= 2))
      st.SkipWithError("auto failed or its stages not as asked");
    benchmark::DoNotOptimize(r);
  }
  st.SetItemsProcessed(st.iterations() * n);
  static const char* label[] = {"sampson only", "polished", "polished+noise frame"};
  st.SetLabel(std::string(label[stage]) + " N=" + std::to_string(n));
}

}  // namespace

// Each on 1 and 2 threads (this machine's cores; items/s over wall time).
BENCHMARK_TEMPLATE(BM_Reference10x10, double)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_Reference10x10, float)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_FastOne, double)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_FastOne, float)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_FastBatch, double)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_FastBatch, float)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_PaperFitnessBatch, double)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK_TEMPLATE(BM_PaperFitnessBatch, float)->ThreadRange(1, 2)->UseRealTime();
BENCHMARK(BM_GA)->Args({1, 1})->Args({1, 2})->Args({0, 1})->Args({0, 2})
    ->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Accumulate)
    ->ArgsProduct({{100, 1000, 10000, 100000, 1000000, 10000000}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Fit)
    ->ArgsProduct({{0, 1, 2, 3, 4, 5, 6}, {200, 1000, 5000, 100000}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_AutoPolish)
    ->ArgsProduct({{0, 1, 2}, {200, 1000, 5000, 100000}})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
