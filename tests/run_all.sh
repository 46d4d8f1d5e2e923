#!/usr/bin/env bash
# Installs what magcal's tests need on a fresh Debian/Ubuntu machine, then
# builds and runs every test: the C++ suite (Catch2, ctest) in Release, the
# same suite under AddressSanitizer + UBSan (a separate -O1 build), and the
# Python suite (pytest) against a fresh, sanitizer-free `pip install .[test,plot]`.
#   bash tests/run_all.sh            # everything
#   MAGCAL_SKIP_PYTHON=1 bash tests/run_all.sh     # C++ only
#   MAGCAL_SKIP_SANITIZE=1 bash tests/run_all.sh   # without the sanitizer build
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build=${MAGCAL_BUILD_DIR:-$root/build-ci}
jobs=$(nproc 2>/dev/null || echo 2)

# 1. System packages (compiler, CMake, Eigen, Catch2, Google Benchmark).
need=()
for pkg in g++ cmake ninja-build libeigen3-dev catch2 python3-venv; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if ((${#need[@]})); then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "== installing ${need[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
  else
    echo "missing packages: ${need[*]} (install them, e.g. with apt-get)" >&2
    exit 1
  fi
fi

# 2. C++: configure, build, ctest.
echo "== C++ tests"
# The tests link magcal::instances built for Eigen::MatrixXd samples only
# (the Python build compiles the strided-view group it needs itself).
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DMAGCAL_BUILD_TESTS=ON -DMAGCAL_BUILD_EXAMPLES=ON -DMAGCAL_INSTANCE_SAMPLES=xd >/dev/null
cmake --build "$build" -j "$jobs"
(cd "$build" && ctest --output-on-failure -j "$jobs" --no-tests=error)

# 2b. C++ under ASan + UBSan (docs/robustness.md): the whole Catch2 suite at
# -O1 with Eigen's assertions on; no examples, no install test (packaging is
# tested above); the fuzz-corpus replay runs here too.
if [ "${MAGCAL_SKIP_SANITIZE:-0}" != 1 ]; then
  echo "== C++ tests under AddressSanitizer + UBSan"
  cmake -S . -B "$build-asan" -G Ninja -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS=-O1 \
    -DMAGCAL_BUILD_TESTS=ON -DMAGCAL_SANITIZE=ON -DMAGCAL_INSTANCE_SAMPLES=xd >/dev/null
  cmake --build "$build-asan" -j "$jobs"
  (cd "$build-asan" &&
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --output-on-failure -j "$jobs" --no-tests=error)
fi

# 3. Python: a fresh virtual environment, pip install .[test,plot], pytest.
if [ "${MAGCAL_SKIP_PYTHON:-0}" != 1 ]; then
  echo "== Python tests"
  venv="$build/venv"
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$venv/bin/python" -m pip install -q ".[test,plot]"
  # The C++ command-line example, for the test that C++ and Python give
  # bit-identical calibrations (tests/python/test_one_vocabulary.py).
  export MAGCAL_CALIBRATE_BIN="$build/examples/magcal_calibrate"
  set +e
  (cd "$build" && "$venv/bin/python" -m pytest "$root/tests/python" -q -p no:cacheprovider)
  rc=$?
  set -e
  if [ $rc -eq 5 ]; then
    echo "pytest collected no tests: tests/python must not be empty" >&2
    exit 1
  fi
  [ $rc -eq 0 ] || exit $rc
fi
echo "== all tests passed"
