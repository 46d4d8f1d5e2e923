"""The methods of the C++ fit_method (minmax, sphere, li-griffiths, als,
ga-scale-free, auto) through magcal.fit, against synthetic truth."""

from __future__ import annotations

import ast

import warnings

import numpy as np
import pytest

import magcal
import synth
from magcal import _core, _fit

NEW_METHODS = ("minmax", "sphere", "diagonal", "li-griffiths", "als", "ga-scale-free", "auto")
#: Methods without (cross-axis) soft iron: poor fit on the skewed test data.
SIMPLE = ("minmax", "sphere", "diagonal")


def quiet(fn, *args, **kw):
    """fn(...) with CalibrationWarnings recorded, not raised (numerics tests)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", magcal.CalibrationWarning)
        return fn(*args, **kw)
ELLIPSOID_METHODS = ("li-griffiths", "als", "ga-scale-free", "auto")


def rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(np.asarray(b))


def b_error(cal, truth):
    return np.linalg.norm(cal.b - truth.b) / truth.radius


def fast(method):
    return {"ga": magcal.GaSettings.fast()} if method == "ga-scale-free" else {}


@pytest.fixture(scope="module")
def axis_aligned():
    """Soft iron without cross-axis terms: what minmax can represent."""
    rng = np.random.default_rng(7)
    u = rng.normal(size=(3000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    s = np.array([1.2, 0.9, 1.05])
    b = np.array([0.3, -0.2, 0.1])
    return u * s + b, s, b


def test_methods_are_registered():
    assert set(NEW_METHODS) | {"plane", "ga"} == set(magcal.methods())
    for name in NEW_METHODS:
        assert name in magcal.fit.__doc__


@pytest.mark.parametrize("method", ELLIPSOID_METHODS)
def test_noise_free_truth_is_recovered(clean, method):
    X, truth = clean
    cal = magcal.fit(X, method, **fast(method))
    assert cal.method == method
    assert b_error(cal, truth) < 1e-6
    assert rel(cal.H, truth.H()) < 1e-6
    assert cal.diagnostics["norm_spread"] < 1e-6
    assert cal.diagnostics["n_samples"] == len(X)


@pytest.mark.parametrize("method", ELLIPSOID_METHODS)
def test_noisy_truth_is_recovered(noisy, method):
    X, truth = noisy
    cal = magcal.fit(X, method, **fast(method))
    # 1 % noise, 2000 samples (the same bounds as the paper's methods).
    assert b_error(cal, truth) < 5e-3
    assert rel(cal.H, truth.H()) < 2e-2
    assert 0.5 * truth.noise < cal.diagnostics["norm_spread"] < 2.0 * truth.noise


def test_minmax_recovers_axis_aligned_distortion(axis_aligned):
    X, s, b = axis_aligned
    cal = magcal.fit(X, "minmax", field=2.0)
    np.testing.assert_allclose(cal.b, b, atol=5e-3)
    np.testing.assert_allclose(cal.H, np.diag(4.0 / s**2), rtol=2e-2)
    assert cal.diagnostics["norm_spread"] < 0.01


def test_sphere_recovers_the_hard_iron_of_a_sphere():
    X, truth = synth.make(1500, seed=5, scales=(1.0, 1.0, 1.0), noise=0.005)
    cal = magcal.fit(X, "sphere")
    assert b_error(cal, truth) < 5e-3
    assert rel(cal.H, truth.H()) < 2e-2
    np.testing.assert_allclose(cal.G, cal.G[0, 0] * np.eye(3), atol=1e-12)


def test_sphere_and_minmax_cannot_model_skewed_soft_iron(noisy):
    X, truth = noisy
    best = magcal.fit(X, "auto")
    for method in ("minmax", "sphere"):
        with pytest.warns(magcal.CalibrationWarning, match="^poor fit"):
            cal = magcal.fit(X, method)
        assert cal.diagnostics["norm_spread"] > 3 * best.diagnostics["norm_spread"], method


@pytest.mark.parametrize("method", ("minmax", "sphere", "li-griffiths", "als"))
def test_refine_reaches_the_auto_calibration(noisy, method):
    X, _ = noisy
    # auto refines on the Sampson distance, then polishes on the orthogonal one
    auto = magcal.fit(X, "auto")
    assert auto.diagnostics["polished"] is True
    cal = magcal.fit(X, method, refine=True, distance="orthogonal")
    assert cal.diagnostics["refined"] is True
    # the same minimum (well within the statistical error, ~2e-4 here)
    np.testing.assert_allclose(cal.b, auto.b, atol=2e-5)
    np.testing.assert_allclose(cal.H, auto.H, rtol=1e-4, atol=2e-5)
    # and every start reaches the same Sampson minimum
    sampson = magcal.fit(X, method, refine=True)
    ref = magcal.fit(X, "als", refine=True)
    np.testing.assert_allclose(sampson.b, ref.b, atol=2e-5)
    np.testing.assert_allclose(sampson.H, ref.H, rtol=1e-4, atol=2e-5)


@pytest.mark.parametrize("method", NEW_METHODS)
def test_float32_input_and_computation(noisy, method):
    X, truth = noisy
    x32 = np.ascontiguousarray(X, dtype=np.float32)
    ref = quiet(magcal.fit, X, method, **fast(method))
    in_double = quiet(magcal.fit, x32, method, **fast(method))  # float32 read in place, computed in double
    assert in_double.diagnostics["dtype"] == "float64"
    in_float = quiet(magcal.fit, x32, method, dtype="float32", **fast(method))
    assert in_float.diagnostics["dtype"] == "float32"
    for cal in (in_double, in_float):
        assert np.linalg.norm(cal.b - ref.b) < 1e-3 * truth.radius
        assert rel(cal.H, ref.H) < 5e-3


def test_auto_verdict_on_full_coverage(noisy):
    X, truth = noisy
    cal = magcal.fit(X, "auto")
    d = cal.diagnostics
    assert d["verdict"] == "good", d["reason"]
    assert not d["reason"].startswith("good")  # the reason does not repeat the verdict
    assert d["cells_hit"] == d["cells_total"] == 26
    assert 0.5 * truth.noise < d["noise_sigma"] < 2.0 * truth.noise
    assert d["residual_relative"] < 0.05
    assert d["heading_rms_deg"] > 0
    assert magcal.Calibration.from_dict(cal.to_dict()) == cal  # JSON-compatible


def test_auto_verdict_on_a_hemisphere():
    X, _ = synth.make(3000, seed=8, noise=0.005)
    c = X.mean(axis=0)
    with pytest.warns(magcal.CalibrationWarning, match="^poor coverage"):  # every non-good verdict warns
        cal = magcal.fit(X[(X - c)[:, 2] > 0], "auto")
    assert cal.diagnostics["verdict"] == "poor coverage", cal.diagnostics["reason"]
    assert "rotate" in cal.diagnostics["reason"] or "turn" in cal.diagnostics["reason"]


def test_diagnose_option(noisy):
    X, _ = noisy
    plain = magcal.fit(X, "als", diagnose=False)
    assert "verdict" not in plain.diagnostics and plain.result.diagnostics is None
    assert plain.diagnostics["refined"] is False
    judged = magcal.fit(X, "als")  # MethodSettings.diagnose is true for every method
    assert judged.diagnostics["verdict"] == "good"
    np.testing.assert_array_equal(judged.G, plain.G)
    quiet = magcal.fit(X, "auto", diagnose=False)
    assert "verdict" not in quiet.diagnostics


def test_ga_scale_free_diagnostics(noisy):
    X, _ = noisy
    cal = magcal.fit(X, "ga-scale-free", ga=magcal.GaSettings.fast(), quality="norm_spread", seed=3)
    d = cal.diagnostics
    assert d["quality"] == "norm_spread" and d["seed"] == 3
    assert len(d["fitness_history"]) == d["ga_settings"]["generations"] > 0
    assert d["ga_evaluations"] > 0 and len(d["plane_normal"]) == 3
    again = magcal.fit(X, "ga-scale-free", ga=magcal.GaSettings.fast(), quality="norm_spread", seed=3, threads=1)
    np.testing.assert_array_equal(again.G, cal.G)


@pytest.mark.parametrize("method", NEW_METHODS)
def test_planar_samples_are_refused(method):
    rng = np.random.default_rng(2)
    t = rng.uniform(0, 2 * np.pi, 500)
    # a turntable: one rotation axis, thickness off the plane only noise
    X = np.c_[np.cos(t), 0.8 * np.sin(t), np.full(t.size, 0.2)] + 0.005 * rng.normal(size=(t.size, 3))
    # Every method returns single-plane fits with a warning unless asked to
    # refuse (refuse_planar is false for every method, as in C++).
    with pytest.raises(magcal.CalibrationError) as e:
        magcal.fit(X, method, refuse_planar=True, **fast(method))
    assert e.value.code == "degenerate"
    with pytest.warns(magcal.CalibrationWarning):
        cal = magcal.fit(X, method, **fast(method))
    assert cal.diagnostics["verdict"] == "degenerate"


def test_refine_distance_and_polish(noisy):
    X, truth = noisy
    auto = magcal.fit(X, "auto")
    assert auto.diagnostics["polished"] is True  # full coverage: the starts agree
    # auto's polish is the orthogonal refinement of its Sampson choice; the
    # orthogonal refinement of ALS reaches the same minimum.
    ortho = magcal.fit(X, "als", refine=True, distance="orthogonal")
    np.testing.assert_allclose(ortho.b, auto.b, atol=1e-7 * truth.radius)
    np.testing.assert_allclose(ortho.G, auto.G, rtol=1e-6)
    sampson = magcal.fit(X, "als", refine=True)
    assert np.linalg.norm(sampson.b - auto.b) > 0  # a different (biased) minimum
    assert np.linalg.norm(sampson.b - auto.b) < 0.01 * truth.radius  # an O(sigma^2) one
    all_ortho = magcal.fit(X, "auto", distance="orthogonal")
    assert all_ortho.diagnostics["polished"] is False  # already orthogonal
    np.testing.assert_allclose(all_ortho.b, auto.b, atol=1e-6 * truth.radius)
    assert magcal.fit(X, "als", refine=True).diagnostics.get("polished", False) is False
    with pytest.raises(ValueError, match="unknown RefineDistance 'euclid'; valid names: sampson, orthogonal, calibrated"):
        magcal.fit(X, "als", refine=True, distance="euclid")
    with pytest.raises(ValueError, match="RefineDistance"):
        magcal.fit(X, "auto", refinement_distance="euclid")
    with pytest.raises(ValueError, match="RefineDistance"):
        _core.RefineDistance.parse("euclid")


def _field_noise(seed, noise=0.03, n=1500):
    """m_b = K (m + w) + b: the noise in the field, before the distortion."""
    rng = np.random.default_rng(seed)
    K = synth.rotation(rng) @ np.diag([1.5, 1.0, 0.6]) @ synth.rotation(rng)
    b = np.array([0.3, -0.2, 0.15])
    m = synth.unit_vectors(rng, n)
    return (m + noise * rng.normal(size=m.shape)) @ K.T + b, synth.Truth(K=K, b=b, noise=noise, radius=1.0)


def test_noise_frame():
    """auto keeps the likelier noise model: field noise -> the calibrated-frame
    fit, which is nearer the truth there; sensor noise -> the orthogonal fit."""
    X, truth = _field_noise(5)
    auto = magcal.fit(X, "auto")
    d = auto.diagnostics
    assert d["noise_frame"] == "field"
    t = d["noise_frame_test"]
    assert t["field_cost"] < t["sensor_cost"] and t["z"] > 1.96
    assert t["log_likelihood_ratio"] == pytest.approx(len(X) / 2 * np.log(t["sensor_cost"] / t["field_cost"]))
    sensor = magcal.fit(X, "auto", select_noise_frame=False)
    assert sensor.diagnostics["noise_frame"] == "sensor"
    assert "noise_frame_test" not in sensor.diagnostics
    assert rel(auto.H, truth.H()) < rel(sensor.H, truth.H())
    # The field-frame report is the calibrated-frame refinement's minimum.
    calib = magcal.fit(X, "als", refine=True, distance="calibrated")
    np.testing.assert_allclose(calib.b, auto.b, atol=1e-6)
    assert magcal.fit(X, "auto", distance="calibrated").diagnostics["noise_frame"] == "field"
    Xs, _ = synth.make(1500, seed=5, scales=(1.5, 1.0, 0.6), noise=0.03)
    ds = magcal.fit(Xs, "auto").diagnostics
    assert ds["noise_frame"] == "sensor" and ds["noise_frame_test"]["z"] < 1.96
    with pytest.raises(TypeError, match="option 'select_noise_frame' must be bool"):
        magcal.fit(X, "auto", select_noise_frame="yes")
    # one MethodSettings for every method: als ignores select_noise_frame
    assert magcal.fit(X, "als", select_noise_frame=False) == magcal.fit(X, "als")


def test_error_paths(noisy):
    X, _ = noisy
    with pytest.raises(TypeError, match="unknown option"):
        magcal.fit(X, "als", refine_max_iterations=3)  # renamed: refinement_max_iterations
    with pytest.raises(TypeError, match="option 'refine' must be bool"):
        magcal.fit(X, "sphere", refine="yes")
    with pytest.raises(ValueError, match="unknown PlaneQuality 'lambda'"):
        magcal.fit(X, "ga-scale-free", quality="lambda")
    with pytest.raises(magcal.CalibrationError):
        magcal.fit(X[:5], "auto")
    with pytest.raises(magcal.CalibrationError):
        magcal.fit(np.where(np.arange(len(X))[:, None] == 3, np.nan, X), "li-griffiths")
    with pytest.raises(ValueError, match="unknown method 'nope'; valid names: .*li-griffiths"):
        _core.fit_method(X, "nope")
    with pytest.raises(ValueError, match="shape"):
        magcal.fit(X[:, :2], "minmax")


def test_option_defaults_are_the_bindings():
    """fit() keeps no defaults: it starts from _core.MethodSettings(), the C++ one."""
    assert _fit.settings_from_options() == _core.MethodSettings()
    s = _core.MethodSettings()
    assert s.diagnose is True and s.refuse_planar is False  # one policy for every method
    assert _fit.settings_from_options(refinement_max_iterations=7).refinement.max_iterations == 7
    assert _fit.settings_from_options(max_iterations=7) == _fit.settings_from_options(refinement_max_iterations=7)
    assert _fit.settings_from_options(als_noise_sigma=0.1).als.noise_sigma == 0.1
    assert _fit.settings_from_options(seed=4, ga=_core.GaSettings.fast()).ga == _fit.settings_from_options(
        ga=_core.GaSettings.fast(), ga_seed=4
    ).ga


def test_cli_methods(tmp_path, noisy, capsys):
    from magcal import cli

    X, _ = noisy
    f = tmp_path / "m.csv"
    np.savetxt(f, X, delimiter=",", header="mx,my,mz", comments="")
    assert cli.main(["fit", str(f), "--method", "auto"]) == 0
    out = capsys.readouterr().out
    assert "method    auto:" in out and "verdict   good: " in out and "good: good" not in out
    assert cli.main(["fit", str(f), "--method", "ga-scale-free", "--preset", "fast", "--threads", "1"]) == 0
    assert "preset 'fast'" in capsys.readouterr().out
    try:
        code = cli.main(["fit", str(f), "--method", "als", "--path", "fast"])
    except SystemExit as e:
        code = e.code
    assert code not in (0, None)
    assert "--path applies to --method plane, ga and ga-scale-free only" in capsys.readouterr().err
