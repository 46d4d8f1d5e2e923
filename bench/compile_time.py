#!/usr/bin/env python3
"""Compile cost of a consumer translation unit, header-only vs magcal::instances.

Compiles bench/compile_consumer.cpp (includes magcal.hpp, calls
fit_method<double>) twice with the same flags: header-only, and with the
extern declarations of the compiled instances (the defines that linking
magcal::instances adds), links the second against the instance library, and
runs both programs (they must print the same calibration). Reports the
compiler's CPU time (user + system of the child, from getrusage: robust to
other load on the machine) and peak memory, and their ratio.

    cmake -S . -B build-inst -DCMAKE_BUILD_TYPE=Release -DMAGCAL_BUILD_INSTANCES=ON
    cmake --build build-inst
    python3 bench/compile_time.py --instances build-inst/libmagcal_instances.a

Options: --cxx (default g++), --opt (default -O2), --repeat (default 1).
"""
import argparse
import os
import resource
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def eigen_include():
    for d in ("/usr/include/eigen3", "/usr/local/include/eigen3"):
        if os.path.isdir(d):
            return d
    sys.exit("Eigen 3.4 headers not found (apt-get install libeigen3-dev)")


def timed(cmd):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, after.ru_maxrss / 1024.0  # MiB (peak over children so far)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", required=True, help="path of libmagcal_instances.a")
    ap.add_argument("--cxx", default="g++")
    ap.add_argument("--opt", default="-O2")
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    src = os.path.join(ROOT, "bench", "compile_consumer.cpp")
    base = [a.cxx, "-std=c++17", a.opt, "-fopenmp", "-I" + os.path.join(ROOT, "include"),
            "-I" + eigen_include()]
    extern = ["-DMAGCAL_EXTERN_INSTANCES=1", "-DMAGCAL_EXTERN_INSTANCES_XD=1"]
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, defs, libs in (("header-only", [], []), ("instances", extern, [a.instances])):
            obj = os.path.join(tmp, name + ".o")
            exe = os.path.join(tmp, name)
            best = None
            for _ in range(a.repeat):
                cpu, rss = timed(base + defs + ["-c", src, "-o", obj])
                best = cpu if best is None else min(best, cpu)
            subprocess.run(base + [obj] + libs + ["-o", exe], check=True)
            run = subprocess.run([exe], check=True, capture_output=True, text=True).stdout
            out[name] = (best, rss, run.strip())
            print(f"{name:12s} compile {best:6.1f} s CPU   program: {run.strip()}")
    h, i = out["header-only"], out["instances"]
    if h[2] != i[2]:
        sys.exit("the two programs disagree")
    print(f"ratio        {h[0] / i[0]:.1f}x faster with magcal::instances ({a.cxx} {a.opt})")


if __name__ == "__main__":
    main()
