// No heap allocation inside a GA generation: global operator new/delete are
// replaced by counting versions (this executable only), and run_ga must
// allocate exactly as often for 2 generations as for 40, serial and with
// two threads, with the paper's fitness on a PlaneSolver. A generation that
// allocated even once would make the counts differ. The geometric
// refinement (Sampson and orthogonal distance) must not allocate at all.
// Plain main (no Catch2): Catch2 itself allocates.
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

#include <magcal/magcal.hpp>

namespace {
std::atomic<long> g_allocs{0};
}

void* operator new(std::size_t n) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, std::align_val_t a) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  const std::size_t al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

int failures = 0;

void check(bool ok, const char* what) {
  std::printf("%s: %s\n", ok ? "ok  " : "FAIL", what);
  if (!ok) ++failures;
}

template <class Fitness>
long allocations(const Fitness& fit, magcal::GaSettings set, int generations) {
  set.generations = generations;
  const long before = g_allocs.load();
  const auto r = magcal::run_ga(fit, set);
  const long after = g_allocs.load();
  if (!r.ok()) {
    std::printf("run_ga failed\n");
    ++failures;
  }
  return after - before;
}

}  // namespace

int main() {
  // Samples on a known ellipsoid (deterministic, no RNG library).
  Eigen::MatrixXd X(600, 3);
  for (int i = 0; i < 600; ++i) {
    const double t = 0.37 * i, u = std::acos(1.0 - 2.0 * (i + 0.5) / 600.0);
    X.row(i) << 1.2 * std::cos(t) * std::sin(u) + 0.3, 0.9 * std::sin(t) * std::sin(u) - 0.1,
        1.05 * std::cos(u) + 0.2;
  }
  const auto cs = magcal::condition_samples<double>(X);
  if (!cs) return 2;
  const auto solver = magcal::PlaneSolver<double>::create(cs.value());
  if (!solver) return 2;
  const magcal::PaperFitness<double> fit(solver.value());

  // The counter counts: a vector allocates.
  {
    const long before = g_allocs.load();
    std::vector<int> v(10);
    int* volatile sink = v.data();
    (void)sink;
    check(g_allocs.load() - before == 1, "the counting allocator sees a std::vector");
  }
  magcal::GaSettings set = magcal::GaSettings::fast();
  set.population = 64;
  for (const int threads : {1, 2}) {
    set.threads = threads;
    allocations(fit, set, 2);  // warm-up (OpenMP's thread pool)
    const long a2 = allocations(fit, set, 2);
    const long a40 = allocations(fit, set, 40);
    std::printf("threads=%d: %ld allocations for 2 generations, %ld for 40\n", threads, a2, a40);
    check(a2 == a40, threads == 1 ? "no allocation per generation (1 thread)"
                                  : "no allocation per generation (2 threads)");
  }
  // And a fitness that allocates is caught (the test can fail).
  struct Allocating {
    double operator()(const Eigen::Vector3d& g) const {
      std::vector<double> v(3, g[0]);
      return -v[0] * v[0];
    }
  };
  set.threads = 1;
  check(allocations(Allocating{}, set, 2) != allocations(Allocating{}, set, 40),
        "an allocating fitness is detected");
  // The refinement on a fixed-size view of the samples: no allocation at all.
  {
    magcal::Calibration<double> start;
    start.G = Eigen::Vector3d(1 / 1.25, 1 / 0.85, 1 / 1.1).asDiagonal();
    start.b = Eigen::Vector3d(0.25, -0.05, 0.15);
    for (const auto d : {magcal::RefineDistance::sampson, magcal::RefineDistance::orthogonal,
                         magcal::RefineDistance::calibrated}) {
      magcal::RefineSettings rs;
      rs.distance = d;
      const long before = g_allocs.load();
      const auto r = magcal::refine(X, start, rs);
      const long n = g_allocs.load() - before;
      const char* name = magcal::refine_distance_name(d);
      std::printf("refine (%s): %ld allocations, %d passes\n", name, n,
                  r.ok() ? r->iterations : -1);
      check(r.ok() && (r->calibration.b - Eigen::Vector3d(0.3, -0.1, 0.2)).norm() < 1e-6,
            "the refinement recovers the ellipsoid");
      check(n == 0, (std::string("no allocation in refine (") + name + ")").c_str());
    }
    // The noise-frame comparison reads the samples without a copy.
    const long before = g_allocs.load();
    const auto cmp = magcal::compare_noise_frames(X, start, start);
    check(g_allocs.load() == before && cmp.ok, "no allocation in compare_noise_frames");
  }
  return failures == 0 ? 0 : 1;
}
