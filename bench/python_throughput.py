#!/usr/bin/env python3
"""Python-side throughput of magcal, against C++ baselines in the same run.

Run after ``pip install .``::

    python bench/python_throughput.py            # about a minute on 2 cores
    python bench/python_throughput.py --quick    # seconds: the smallest configuration

1. ``magcal.plane_lambda`` on 1e6 planes (1000 samples) against the C++
   batched kernel timed inside the extension by the benchmark hook
   ``magcal._core._bench_plane_lambda`` (same kernel, same compiler flags, no
   Python in the timed region). Issue 5's target: the Python call within
   1.5x of the C++ figure.
2. End-to-end ``magcal.fit(samples, method)`` for every method name in
   ``magcal.methods()`` at N = 200, 1000, 5000, 100 000: median of a few
   runs, and the ratio against the fastest method at the same N.

Every figure is a median of repeated runs, and ratios compare figures of the
same run (the machine is shared: the load average is printed).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
import warnings
from typing import Callable, Dict, List, Optional

import numpy as np

import magcal
from magcal import _core

TARGET_RATIO = 1.5


def load() -> str:
    try:
        return "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:  # pragma: no cover
        return "load average unavailable"


def tumble(n: int, seed: int = 1, scale: float = 300.0, noise: float = 0.01) -> np.ndarray:
    """A full tumble: raw = K m + b + w with |m| = 1, raw-count scale, 1 % noise."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    K = scale * q @ np.diag([1.15, 0.95, 0.85]) @ q.T
    K[0, 1] += 0.05 * scale
    b = scale * np.array([0.4, -0.25, 0.3])
    m = rng.normal(size=(n, 3))
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    return m @ K.T + b + noise * scale * rng.normal(size=(n, 3))


def median_time(f: Callable[[], object], repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def throughput(n_planes: int, repeats: int) -> List[Dict[str, object]]:
    x = tumble(1000)
    rng = np.random.default_rng(5)
    normals = rng.normal(size=(n_planes, 3))  # (M, 3) float64, C order: read in place
    rows = []
    for dtype in ("float64", "float32"):
        magcal.plane_lambda(x, normals[:1000], dtype=dtype)  # warm-up
        # Interleave the two measurements so that a load change hits both.
        py, py_cpu, cpp = [], [], []
        for _ in range(repeats):
            c0, t0 = time.thread_time(), time.perf_counter()
            lam = magcal.plane_lambda(x, normals, dtype=dtype)
            py.append(time.perf_counter() - t0)
            py_cpu.append(time.thread_time() - c0)  # the C++ work runs on this thread
            cpp.extend(_core._bench_plane_lambda(x, normals, repeats=1, dtype=dtype))
        assert lam.shape == (n_planes,) and np.isfinite(lam).mean() > 0.99
        t_py, t_cpp = statistics.median(py), statistics.median(cpp)
        rows.append({"dtype": dtype, "python": t_py, "python_cpu": statistics.median(py_cpu),
                     "cpp": t_cpp, "ratio": t_py / t_cpp})
    return rows


def cxx_bench(path: str, min_time: float) -> Dict[str, float]:
    """CPU ns per plane of BM_FastOne / BM_FastBatch (double and float) from
    a bench/magcal_bench binary (Google Benchmark, JSON output; its
    items_per_second is per CPU second)."""
    out = subprocess.run(
        [path, "--benchmark_filter=BM_Fast(One|Batch)", "--benchmark_format=json",
         f"--benchmark_min_time={min_time}"],
        check=True, capture_output=True, text=True).stdout
    res = {}
    for b in json.loads(out)["benchmarks"]:
        # "BM_FastOne<double>", or with suffixes such as "/real_time/threads:1":
        # keep the one-thread figure under the bare name.
        name = b["name"]
        base = name.split("/")[0]
        if name == base or name.endswith("threads:1"):
            res[base] = 1e9 / float(b["items_per_second"])
    return res


def fits(sizes: List[int], repeats: int, methods: List[str]) -> Dict[int, Dict[str, float]]:
    out: Dict[int, Dict[str, float]] = {}
    with warnings.catch_warnings():
        # minmax, sphere and diagonal get "poor fit" on the skewed tumble:
        # timed here, judged elsewhere.
        warnings.simplefilter("ignore", magcal.CalibrationWarning)
        for n in sizes:
            x = tumble(n, seed=2)
            out[n] = {}
            for m in methods:
                magcal.fit(x[: min(n, 200)], m)  # warm-up (first-call costs)
                out[n][m] = median_time(lambda: magcal.fit(x, m), repeats)
    return out


def fmt_time(s: float) -> str:
    if s >= 1:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.3g} ms"
    return f"{s * 1e6:.3g} us"


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smallest configuration (seconds), for the test")
    ap.add_argument("--planes", type=int, default=None, help="planes per plane_lambda call (default 1e6)")
    ap.add_argument("--repeats", type=int, default=None, help="repeats per figure (median; default 7 / 5)")
    ap.add_argument("--skip-fits", action="store_true", help="only the plane_lambda throughput")
    ap.add_argument("--cxx-bench", default=None,
                    help="path of a bench/magcal_bench binary: also run its BM_FastOne/BM_FastBatch "
                         "right after and compare")
    args = ap.parse_args(argv)
    quick = args.quick
    n_planes = args.planes or (20_000 if quick else 1_000_000)
    repeats = args.repeats or (2 if quick else 7)
    sizes = [200, 1000] if quick else [200, 1000, 5000, 100_000]
    fit_repeats = 1 if quick else (args.repeats or 5)

    print(f"# Python throughput: magcal {magcal.__version__}, NumPy {np.__version__}, "
          f"OpenMP {'on' if _core.openmp else 'off'}, "
          f"{'-march=native' if getattr(_core, 'native', False) else 'portable'} build")
    print(f"{load()} at start\n")
    print(f"## magcal.plane_lambda on {n_planes:,} planes (1000 samples), median of {repeats}\n")
    print("| dtype | Python `magcal.plane_lambda` | C++ batched kernel (`_bench_plane_lambda`) "
          "| Python / C++ | target |")
    print("|---|---|---|---|---|")
    ok = True
    measured = throughput(n_planes, repeats)
    for r in measured:
        per_py = r["python"] / n_planes * 1e9
        per_cpp = r["cpp"] / n_planes * 1e9
        met = r["ratio"] <= TARGET_RATIO
        ok &= met
        print(f"| {r['dtype']} | {fmt_time(r['python'])} ({per_py:.1f} ns/plane, "
              f"{n_planes / r['python'] / 1e6:.1f} M/s) | {fmt_time(r['cpp'])} ({per_cpp:.1f} ns/plane, "
              f"{n_planes / r['cpp'] / 1e6:.1f} M/s) | {r['ratio']:.2f}x | "
              f"{'met' if met else 'NOT met'} (<= {TARGET_RATIO}x) |")
    print(f"\n{load()}\n")
    if args.cxx_bench:
        ns = cxx_bench(args.cxx_bench, 0.5)
        print(f"C++ benchmark binary {args.cxx_bench} (its own compiler flags), run right after:\n")
        print("CPU time per plane (Google Benchmark reports CPU time; Python: thread CPU time of "
              "the plane_lambda call):\n")
        print("| dtype | magcal_bench one plane per call | magcal_bench batched | Python plane_lambda "
              "| Python / batched |")
        print("|---|---|---|---|---|")
        for r in measured:
            t = "double" if r["dtype"] == "float64" else "float"
            one, batch = ns.get(f"BM_FastOne<{t}>"), ns.get(f"BM_FastBatch<{t}>")
            py_ns = r["python_cpu"] / n_planes * 1e9
            if one and batch:
                print(f"| {r['dtype']} | {one:.1f} ns | {batch:.1f} ns | {py_ns:.1f} ns | {py_ns / batch:.2f}x |")
        print(f"\n{load()}\n")

    if not args.skip_fits:
        methods = list(magcal.methods())
        print(f"## End-to-end magcal.fit(samples, method), median of {fit_repeats}\n")
        res = fits(sizes, fit_repeats, methods)
        print("| method | " + " | ".join(f"N = {n:,}" for n in sizes) + " |")
        print("|---|" + "---|" * len(sizes))
        fastest = {n: min(res[n].values()) for n in sizes}
        for m in methods:
            cells = [f"{fmt_time(res[n][m])} ({res[n][m] / fastest[n]:.3g}x)" for n in sizes]
            print(f"| {m} | " + " | ".join(cells) + " |")
        print("\n(ratio: against the fastest method at the same N, in this run)")
        print(f"\n{load()} at end")
    del ok
    return 0


if __name__ == "__main__":
    sys.exit(main())
