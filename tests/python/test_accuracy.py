"""auto as the default, single-plane samples, the uncertainty prediction, and
the accuracy benchmark bench/accuracy.py (its smallest run, end to end)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import magcal
from magcal import _core

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "bench" / "accuracy.py"


def _bench():
    spec = importlib.util.spec_from_file_location("magcal_accuracy_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses need the module registered
    spec.loader.exec_module(mod)
    return mod


A = _bench()
CASE = {c.name: c for c in A.CASES}


def _turntable(n=1000, noise=0.01, seed=5):
    """A level turntable: yaw only, the synthetic distortion of the bench."""
    rng = np.random.default_rng(seed)
    R = A.rot_ypr(2 * np.pi * rng.random(n), np.zeros(n), np.zeros(n))
    u = np.einsum("nji,j->ni", R, A.field_ned())
    K, b = A.default_K(), A.DEFAULT_B
    return u @ K.T + b + noise * rng.normal(size=(n, 3)), K, b


def test_auto_is_the_default(noisy):
    X, truth = noisy
    cal = magcal.fit(X)
    assert cal.method == "auto"
    assert cal.diagnostics["verdict"] == "good", cal.diagnostics["reason"]
    assert np.linalg.norm(cal.b - truth.b) < 3 * truth.noise


def test_plane_and_ga_flag_single_plane_samples():
    X, _, _ = _turntable()
    for method, opts in (("plane", {}), ("ga", {"ga": magcal.GaSettings.fast()})):
        with pytest.warns(magcal.CalibrationWarning, match="span only a plane"):
            cal = magcal.fit(X, method, **opts)
        assert cal.diagnostics["verdict"] == "degenerate"
        assert "rotate" in cal.diagnostics["reason"] or "tilt" in cal.diagnostics["reason"]


def test_plane_and_ga_say_nothing_on_good_samples(noisy):
    X, _ = noisy
    with warnings.catch_warnings():
        warnings.simplefilter("error", magcal.CalibrationWarning)
        for method, opts in (("plane", {}), ("ga", {"ga": magcal.GaSettings.fast()})):
            # diagnose is on for every method (MethodSettings.diagnose): a verdict, no warning.
            assert magcal.fit(X, method, **opts).diagnostics["verdict"] == "good"


def test_auto_on_a_turntable_warns_and_holds_at_level():
    X, K, b = _turntable()
    with pytest.warns(magcal.CalibrationWarning):
        cal = magcal.fit(X)
    d = cal.diagnostics
    assert d["verdict"] == "degenerate"
    assert "span only a plane" in d["reason"]  # the C++ Diagnostics reason, as it is
    assert d["model"] == "single_ellipse"
    # Level heading (the attitudes the turntable covers) is determined:
    # measured 0.03-0.2 deg over 15 turntables (0.5-2 % noise), against
    # 5-100 deg for the geometric refinement, which wanders along the four
    # parameters one ellipse leaves free.
    e = A.heading_errors(np.asarray(cal.G), np.asarray(cal.b), K, b, A.test_attitudes(0.0))
    assert np.sqrt(np.mean(e**2)) < 0.5
    with pytest.raises(magcal.CalibrationError) as info:
        magcal.fit(X, refuse_planar=True)
    assert info.value.code == "degenerate"


def test_auto_single_ellipse_is_decided_in_the_core():
    # The C++ run_auto picks Li-Griffiths (AutoFit::model) with or without
    # diagnose; the Python layer only reports it. The warning is the C++
    # Diagnostics::warns(): with diagnose, warned; without, no verdict and
    # no warning (one policy, decided in C++).
    X, K, b = _turntable(seed=6)
    assert _core.fit_method(X, "auto").automatic.model == _core.AutoModel.single_ellipse
    lg = _core.fit_method(X, "li-griffiths").calibration
    with pytest.warns(magcal.CalibrationWarning, match="span only a plane"):
        judged = magcal.fit(X)
    assert judged.diagnostics["verdict"] == "degenerate" and judged.result.diagnostics.warns
    with warnings.catch_warnings():
        warnings.simplefilter("error", magcal.CalibrationWarning)
        cal = magcal.fit(X, diagnose=False)
    assert cal.diagnostics["model"] == "single_ellipse"
    assert "verdict" not in cal.diagnostics and cal.result.diagnostics is None
    assert np.array_equal(cal.G, judged.G) and np.array_equal(cal.b, judged.b)
    assert np.array_equal(np.asarray(cal.G), np.asarray(lg.G)) and np.array_equal(np.asarray(cal.b), np.asarray(lg.b))
    # Tilting +-20 deg: the refinement, with the poor-coverage warning
    # (every verdict but good warns).
    Xv, _, _ = A.make_samples(CASE["tilt20"], 1000, 0.01, 1)
    with pytest.warns(magcal.CalibrationWarning, match="^poor coverage"):
        assert magcal.fit(Xv).diagnostics["model"] == "refined"


def test_check_not_planar_binding():
    X, _, _ = _turntable()
    reason = _core.check_not_planar(X)
    assert reason is not None and "span only a plane" in reason and "fit_reduced_2d" in reason
    Xv, _, _ = A.make_samples(CASE["full"], 500, 0.01, 1)
    assert _core.check_not_planar(Xv) is None
    assert _core.check_not_planar(Xv, dtype="float32") is None
    # The same sentence as fit_method's refusal.
    refuse = _core.MethodSettings()
    refuse.refuse_planar = True
    with pytest.raises(magcal.CalibrationError) as info:
        _core.fit_method(X, "sphere", refuse)
    assert str(info.value) == reason
    with pytest.raises(magcal.CalibrationError):
        _core.check_not_planar(X[:5])


def test_reduced_2d_model_on_a_turntable():
    # Level heading of the noise-free samples against the true yaw, after the
    # constant offset between the fitted (u, v) axes and the body axes.
    rng = np.random.default_rng(8)
    n = 1000
    yaw = 2 * np.pi * rng.random(n)
    R = A.rot_ypr(yaw, np.zeros(n), np.zeros(n))
    u = np.einsum("nji,j->ni", R, A.field_ned())
    K, b = A.default_K(), A.DEFAULT_B
    x0 = u @ K.T + b
    X = x0 + 0.005 * rng.normal(size=(n, 3))
    cal = magcal.fit_reduced_2d(X, field=2.0)
    assert isinstance(cal, magcal.Calibration2D)
    assert cal.axis == 2 and cal.field == 2.0
    assert cal.thickness == pytest.approx(0.005, rel=0.25)
    d = A.wrap180(cal.heading(x0) - np.degrees(yaw))
    offset = np.degrees(np.arctan2(np.mean(np.sin(np.radians(d))), np.mean(np.cos(np.radians(d)))))
    assert np.sqrt(np.mean(A.wrap180(d - offset) ** 2)) < 0.2
    assert np.abs(np.linalg.norm(cal.apply(x0), axis=1) / 2.0 - 1).max() < 0.01
    # The centre: the hard iron plus the vertical field seen through K.
    assert np.linalg.norm(cal.hard_iron() - (b + K @ (A.field_ned() * [0, 0, 1]))) < 5e-3
    assert cal.apply(X[0]).shape == (2,) and isinstance(cal.heading(X[0]), float)
    assert magcal.fit_reduced_2d(X, dtype="float32").axis == 2
    with pytest.raises(magcal.CalibrationError) as info:
        magcal.fit_reduced_2d(np.c_[np.arange(50.0), 2 * np.arange(50.0), np.ones(50)])
    assert info.value.code == "degenerate"
    with pytest.raises(ValueError):
        cal.apply(np.ones((4, 2)))


def test_auto_beats_the_paper_at_small_tilt_in_the_covered_range():
    # +-5 deg of tilt, 1 % noise: thickness ~2.5 x noise, flagged degenerate,
    # yet auto's heading within +-5 deg beats the paper's GA and the
    # algebraic fits (medians over seeds).
    c = CASE["tilt5"]
    R = A.test_attitudes(c.test_tilt)
    err = {"auto": [], "ga": [], "li-griffiths": []}
    for seed in range(5):
        X, K, b = A.make_samples(c, 1000, 0.01, seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", magcal.CalibrationWarning)
            for m in err:
                opts = {"ga": {"ga": magcal.GaSettings.fast()}, "li-griffiths": {"refuse_planar": False}}.get(m, {})
                cal = magcal.fit(X, m, **opts)
                e = A.heading_errors(np.asarray(cal.G), np.asarray(cal.b), K, b, R)
                err[m].append(np.sqrt(np.mean(e**2)))
    med = {m: float(np.median(v)) for m, v in err.items()}
    assert med["auto"] < min(med["ga"], med["li-griffiths"]), med


def symmetric_K(K):
    """K whose inverse is the symmetric root of K^-T K^-1: the frame a fit's G keeps."""
    G = np.linalg.inv(K)
    w, V = np.linalg.eigh(G.T @ G)
    return np.linalg.inv(V @ np.diag(np.sqrt(w)) @ V.T)


def quiet_fit(X, **kw):
    """magcal.fit with the verdict's CalibrationWarning recorded, not raised."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", magcal.CalibrationWarning)
        return magcal.fit(X, **kw)


@pytest.mark.parametrize(
    "case, n, noise", [("full", 1000, 0.01), ("cap70", 1000, 0.01), ("tilt20", 1000, 0.01), ("tilt20", 3000, 0.02)]
)
def test_predicted_heading_error_matches_measured_within_1_5(case, n, noise):
    # The prediction (diagnostics heading_rms_deg, uncertainty.hpp) is the RMS
    # heading error over yaw x roll, pitch in {-30, 0, 30} deg at 60 deg dip;
    # measured over the same attitudes against the truth, RMS over 16 seeds.
    # tilt20 at N = 3000, 2 % noise is the worst ratio measured (1.44, see
    # docs/methods.md, "Uncertainty").
    c = CASE[case]
    R = A.test_attitudes(30.0, tilt_steps=3)
    pred, meas = [], []
    for seed in range(16):
        X, K, b = A.make_samples(c, n, noise, 200 + seed)
        cal = quiet_fit(X)
        pred.append(cal.diagnostics["heading_rms_deg"])
        # The prediction includes the calibrated frame's own uncertainty: the
        # truth is the symmetric-root frame of K, scored unaligned.
        e = A.heading_errors(np.asarray(cal.G), np.asarray(cal.b), symmetric_K(K), b, R, align=False)
        meas.append(np.sqrt(np.mean(e**2)))
    ratio = np.sqrt(np.mean(np.square(meas))) / np.sqrt(np.mean(np.square(pred)))
    assert 1 / 1.5 < ratio < 1.5, (ratio, np.mean(meas), np.mean(pred))


@pytest.mark.parametrize("cap", [False, True])
def test_predicted_heading_error_holds_with_noise_in_the_field(cap):
    # Noise before the distortion, m_b = K (m + w) + b, 3 %, axes 0.6 - 1.5:
    # auto keeps the field-noise fit (docs/methods.md, "Noise frame"), and the
    # covariance of that refinement predicts its heading error within 1.5x.
    K = np.array([[1.5, 0.15, -0.1], [0.0, 0.6, 0.1], [0.05, -0.05, 1.0]])
    b = np.array([0.4, -0.25, 0.6])
    R = A.test_attitudes(30.0, tilt_steps=3)
    pred, meas, field = [], [], 0
    for seed in range(16):
        rng = np.random.default_rng(500 + seed)
        u = rng.normal(size=(1000, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        if cap:
            u[:, 2] = np.abs(u[:, 2])  # a hemisphere
        X = (u + 0.03 * rng.normal(size=u.shape)) @ K.T + b
        cal = quiet_fit(X)
        field += cal.diagnostics["noise_frame"] == "field"
        pred.append(cal.diagnostics["heading_rms_deg"])
        e = A.heading_errors(np.asarray(cal.G), np.asarray(cal.b), symmetric_K(K), b, R, align=False)
        meas.append(np.sqrt(np.mean(e**2)))
    assert field >= 15
    ratio = np.sqrt(np.mean(np.square(meas))) / np.sqrt(np.mean(np.square(pred)))
    assert 1 / 1.5 < ratio < 1.5, (ratio, np.mean(meas), np.mean(pred))


def test_heading_error_metric_is_zero_for_the_truth_up_to_rotation():
    c = CASE["tilt20"]
    X, K, b = A.make_samples(c, 300, 0.01, 1)
    Q = A.rot_ypr(np.array([0.3]), np.array([-0.2]), np.array([0.1]))[0]
    G = Q @ np.linalg.inv(K)  # any rotation of the true G: not observable
    e = A.heading_errors(G, b, K, b, A.test_attitudes(20.0))
    assert np.max(np.abs(e)) < 1e-9
    e = A.heading_errors(np.linalg.inv(K), b + 0.05, K, b, A.test_attitudes(20.0))
    assert np.max(np.abs(e)) > 1.0


def test_benchmark_quick_run_end_to_end(tmp_path):
    md = tmp_path / "bench.md"
    md.write_text("# Benchmarks\n\n## Accuracy\n\nold\n\n## Other\n\nkept\n")
    out = subprocess.run(
        [sys.executable, str(BENCH), "--quick", "--jobs", "1", "--markdown", str(md), "--plots", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    text = md.read_text()
    assert "old" not in text and "## Other\n\nkept" in text
    for case in CASE:
        assert f"| {case} (+-" in text
    assert "| full (+-60) | **auto** |" in text
    assert "### Targets" in text
    for png in ("accuracy_heading.png", "accuracy_vs_n.png"):
        assert (tmp_path / png).stat().st_size > 1000
