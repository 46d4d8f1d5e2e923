"""The Python benchmark scripts run end to end (their --quick configuration).

They are benchmarks, not tests: nothing here checks a speed. This only keeps
bench/compare_peers.py and bench/python_throughput.py from rotting, and
checks what they assert about correctness on the way (the SciPy
reimplementation of Eq. 21 agrees with magcal.plane_lambda; the heading
scoring reproduces the true heading exactly from noise-free samples).
"""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"


def run(script: str, *args: str) -> int:
    module = runpy.run_path(str(BENCH / script), run_name="magcal_bench_script")
    return module["main"](list(args))


def test_python_throughput_quick(capsys):
    assert run("python_throughput.py", "--quick") == 0
    out = capsys.readouterr().out
    assert "| float64 |" in out and "| float32 |" in out
    assert "| ga |" in out and "| li-griffiths |" in out


def test_compare_peers_quick(tmp_path, capsys):
    pytest.importorskip("scipy")
    pytest.importorskip("matplotlib")
    png = tmp_path / "peers.png"
    assert run("compare_peers.py", "--quick", "--plot", str(png)) == 0
    out = capsys.readouterr().out
    for row in ("magcal ga (paper preset)", "(a) scipy eigh", "(b) numpy Li-Griffiths",
                "(c) scipy least_squares", "(d) scipy DE"):
        assert f"| {row}" in out
    assert png.stat().st_size > 10_000
