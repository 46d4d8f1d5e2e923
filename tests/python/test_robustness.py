"""Hardening (issue 6): units, extreme offsets and scales, float against
double, odd-but-valid inputs, bad shapes, concurrency across every method.
docs/robustness.md lists the cases and the messages."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import warnings

import numpy as np
import pytest

import magcal
import synth

#: Options that keep the GA methods quick; the others take none.
FAST = {"ga": {"ga": magcal.GaSettings.fast()}, "ga-scale-free": {"ga": magcal.GaSettings.fast()}}
METHODS = sorted(magcal.methods())
#: Reproducibility under rescaling/duplication in double: 1e-9 for every
#: method (ga-scale-free polishes its GA plane to make it so, docs/robustness.md)
#: but diagonal, whose Levenberg-Marquardt stops at its own tolerance
#: (3.3e-9 measured at a unit of 1e-9).
EXACT: dict = {"diagonal": 2e-8}


#: Methods without (cross-axis) soft iron: their verdict on this module's
#: skewed data is poor fit, a CalibrationWarning these numerics tests ignore.
SIMPLE = ("minmax", "sphere", "diagonal")


def fit(X, method, **kw):
    if method in SIMPLE:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="poor fit", category=magcal.CalibrationWarning)
            return magcal.fit(X, method, **FAST.get(method, {}), **kw)
    return magcal.fit(X, method, **FAST.get(method, {}), **kw)


def rel(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def microtesla():
    """1500 samples of a 48 uT field with hard and soft iron, in uT."""
    return synth.make(1500, seed=21, scale=48.0, offset=(0.5, -0.3, 0.2), noise=0.004)


# One field in four units: uT, nT, gauss, and raw counts of a 0.15 uT/LSB
# sensor (kept unrounded: rounding would change the data, not its unit).
UNITS = {"nT": 1e3, "gauss": 1e-2, "counts": 1 / 0.15}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("unit", sorted(UNITS))
def test_units_agree_to_1e_9(microtesla, method, unit):
    X, _ = microtesla
    k = UNITS[unit]
    tol = EXACT.get(method, 1e-9)
    a = fit(X, method)
    c = fit(X * k, method)
    assert rel(c.b, k * a.b) < tol, (c.b, a.b)
    assert rel(c.G, a.G / k) < tol
    # The same calibrated field in the caller's unit: field scales G only.
    f = fit(X * k, method, field=48.0 * k)
    assert rel(f.G, 48.0 * a.G) < tol and rel(f.b, k * a.b) < tol


@pytest.mark.parametrize("method", METHODS)
def test_huge_offset_1e3_radii(method):
    """Hard iron 1000 times the field radius (double): still recovered."""
    X, truth = synth.make(1500, seed=5, scale=1.0, offset=(600.0, -700.0, 400.0), noise=0.0)
    cal = fit(X, method)
    if method in SIMPLE:  # no cross-axis soft iron: only b is close
        assert np.linalg.norm(cal.b - truth.b) < 0.2
        return
    assert np.linalg.norm(cal.b - truth.b) < 1e-6, cal.b - truth.b
    assert rel(cal.H, truth.H()) < 1e-6
    assert cal.diagnostics["norm_spread"] < 1e-6


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("scale", [1e-9, 1e9])
def test_tiny_and_huge_units(method, scale):
    """Tesla-sized (1e-9) and 1e9 data give the unit-scale calibration, rescaled."""
    X, _ = synth.make(1200, seed=8, noise=0.005)
    a = fit(X, method)
    for dtype in ("float64", "float32"):
        c = fit(X * scale, method, dtype=dtype)
        tol = EXACT.get(method, 1e-9) if dtype == "float64" else 2e-3
        assert rel(c.b, scale * a.b) < tol, (dtype, c.b / scale, a.b)
        assert rel(c.G, a.G / scale) < tol * 5


@pytest.mark.parametrize("method", METHODS)
def test_float32_agrees_with_double_on_well_conditioned_data(microtesla, method):
    X, truth = microtesla
    d = fit(X, method)
    f = fit(X, method, dtype="float32")
    assert f.diagnostics["dtype"] == "float32"
    assert np.linalg.norm(f.b - d.b) < 1e-4 * truth.radius
    assert rel(f.H, d.H) < 2e-3


@pytest.mark.parametrize("method", METHODS)
def test_float32_refuses_what_float_cannot_resolve(method):
    """An offset of 1e6 radii: float32 keeps ~7 digits, so the samples are
    quantised to about a tenth of the radius. The float path says so (and
    what to do); double still fits."""
    X, truth = synth.make(1500, seed=6, offset=(6e5, -7e5, 4e5), noise=0.0)
    if method == "minmax":
        # minmax reads the extremes and needs no conditioning: it returns a
        # calibration, and the judge (diagnose, which conditions) says why
        # it cannot be trusted, as the C++ fit_method does (refuse_planar
        # is off by default, so nothing else conditions the samples).
        with pytest.warns(magcal.CalibrationWarning) as caught:
            cal = fit(X, method, dtype="float32")
        assert cal.diagnostics["verdict"] == "degenerate"
        msg = str(caught[0].message)
        assert "numerical range" in msg and "use double" in msg and "subtract" in msg, msg
        return
    with pytest.raises(magcal.CalibrationError) as info:
        fit(X, method, dtype="float32")
    assert info.value.code == "numerical_range"
    msg = str(info.value)
    assert "float" in msg and "use double" in msg and "subtract" in msg, msg
    if method not in SIMPLE:
        assert np.linalg.norm(fit(X, method).b - truth.b) < 1e-3


@pytest.mark.parametrize("method", METHODS)
def test_duplicated_points_are_fine(microtesla, method):
    """Every sample twice: the same calibration (duplicates only reweight)."""
    X, _ = microtesla
    a = fit(X, method)
    c = fit(np.repeat(X, 2, axis=0), method)
    tol = EXACT.get(method, 1e-9)
    assert rel(c.b, a.b) < tol and rel(c.G, a.G) < tol
    # Many exact duplicates of a few points beside full data: still a fit.
    d = fit(np.vstack([X, np.repeat(X[:5], 50, axis=0)]), method)
    assert np.all(np.isfinite(d.G)) and np.linalg.norm(d.b - a.b) < 0.05 * 48


@pytest.mark.parametrize("method", METHODS)
def test_integer_and_float32_input(microtesla, method):
    X, _ = microtesla
    counts = np.round(X / 0.15).astype(np.int16)
    a = fit(counts, method)
    b = fit(counts.astype(np.float64), method)
    assert np.array_equal(a.G, b.G) and np.array_equal(a.b, b.b)
    c = fit(X.astype(np.float32), method)
    d = fit(X.astype(np.float32).astype(np.float64), method)
    assert np.array_equal(c.G, d.G) and np.array_equal(c.b, d.b)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(
    "shape",
    [(0, 3), (9, 3), (40,), (40, 2), (40, 4), (3, 40), (2, 40, 3)],
    ids=["empty", "9 rows", "(N,)", "(N, 2)", "(N, 4)", "(3, N)", "3-D"],
)
def test_bad_shapes_and_counts(method, shape):
    X = np.ones(shape)
    if shape[-1] == 3 and len(shape) == 2:
        with pytest.raises(magcal.CalibrationError) as info:
            fit(X, method)
        assert info.value.code == "too_few_samples"
        assert f"got {shape[0]}, need at least 10" in str(info.value)
        assert "record more samples" in str(info.value)
        return
    with pytest.raises(ValueError) as info:
        fit(X, method)
    assert not isinstance(info.value, magcal.CalibrationError)
    msg = str(info.value)
    assert "(N, 3)" in msg and str(shape).replace(" ", "") in msg.replace(" ", ""), msg
    if shape == (3, 40):
        assert "transpose" in msg, msg


@pytest.mark.parametrize("method", METHODS)
def test_non_finite_says_how_many_and_the_first_row(microtesla, method):
    X = microtesla[0].copy()
    X[17, 2] = np.inf
    X[40, 0] = np.nan
    X[41, 1] = -np.inf
    with pytest.raises(magcal.CalibrationError) as info:
        fit(X, method)
    assert info.value.code == "non_finite"
    assert str(info.value).startswith("3 non-finite value(s) (NaN or infinity) in the samples, first in row 17")


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("kind", ["identical", "line", "plane"])
def test_degenerate_clouds(method, kind):
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    X = {
        "identical": np.tile([3.0, -1.0, 2.0], (200, 1)),
        "line": np.c_[t, 2 * t + 1, -t],
        "plane": np.c_[np.cos(t), np.sin(t), np.full_like(t, 0.5)],  # a level turntable
    }[kind]
    if method == "minmax" and kind == "line":
        # minmax reads the per-axis extremes, not the conditioned cloud (the
        # planarity check that conditioned it is off by default,
        # refuse_planar): it fits a line, and the judge says degenerate.
        with pytest.warns(magcal.CalibrationWarning, match="lie on a line"):
            cal = fit(X, method)
        assert cal.diagnostics["verdict"] == "degenerate"
        return
    with pytest.raises(magcal.CalibrationError) as info:
        fit(X, method)
    assert info.value.code == "degenerate"
    msg = str(info.value)
    if method == "minmax":
        kind = "never changes"  # an axis of a point or a level circle: min == max
    assert kind in msg and ("rotate" in msg or "tilt" in msg), msg


def test_apply_to_wrong_shape(microtesla):
    cal = fit(microtesla[0], "auto")
    for bad in (np.zeros((5, 2)), np.zeros((3, 5)), np.zeros(2), np.zeros((2, 2, 3))):
        with pytest.raises(ValueError) as info:
            cal.apply(bad)
        assert "(N, 3)" in str(info.value)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"population": 1}, "population must be at least 2"),
        ({"population": 0}, "population must be at least 2"),
        ({"generations": 0}, "generations must be at least 1"),
        ({"crossover": -0.01}, "crossover probability must be in [0, 1]"),
        ({"crossover": 1.01}, "crossover probability must be in [0, 1]"),
        ({"crossover": float("nan")}, "crossover probability must be in [0, 1]"),
        ({"mutation_sigma_final": float("inf")}, "mutation sigmas must be positive"),
    ],
)
@pytest.mark.parametrize("method", ["ga", "ga-scale-free"])
def test_ga_options_out_of_range(microtesla, method, kwargs, words):
    with pytest.raises(magcal.CalibrationError) as info:
        fit(microtesla[0], method, **kwargs)
    assert info.value.code == "invalid_argument"
    assert words in str(info.value)


def test_every_method_from_threads_equals_serial(microtesla, wagonwheel):
    """Several threads fitting at once (different methods, dtypes, data)
    give exactly the serial results."""
    jobs = [(X, m, dt) for m in METHODS for X in (microtesla[0], wagonwheel) for dt in ("float64", "float32")]

    def run(job):
        try:
            return magcal.fit(job[0], job[1], dtype=job[2], **FAST.get(job[1], {}))
        except magcal.CalibrationError as e:  # the same error, too
            return (e.code, str(e))

    # One warnings filter for all threads (catch_warnings is process-global:
    # entered per thread it races).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", magcal.CalibrationWarning)
        serial = [run(j) for j in jobs]
        assert sum(isinstance(r, magcal.Calibration) for r in serial) >= len(jobs) - 4
        with ThreadPoolExecutor(max_workers=4) as pool:
            parallel = list(pool.map(run, jobs))
    for (X, m, dt), a, b in zip(jobs, serial, parallel):
        assert a == b, (m, dt)
