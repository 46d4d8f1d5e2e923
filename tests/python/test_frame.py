"""The calibrated frame (issue 13, item 2): cal.apply() is in the sensor's axes.

Every fit returns G as the symmetric positive-definite root of H = G^T G. For
a symmetric true soft iron K = R diag(s) R^T (no rotation in the distortion),
the heading computed from cal.apply() with no alignment at all is then within
noise of the aligned figure; the upper-triangular factor (magcal's G before
calibration format version 2) is off by degrees. Headings are computed here
with numpy from the truth, independently of the C++ heading-error code.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import magcal

DEG = np.pi / 180


def symmetric_truth(seed):
    """K = R diag(s) R^T with axis ratio 1.5-3, a hard iron up to 0.6 field."""
    rng = np.random.default_rng(100 + seed)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    ratio = rng.uniform(1.5, 3.0)
    s = 0.7 * np.array([1.0, 1.0 + (ratio - 1.0) * rng.uniform(), ratio])
    K = R @ np.diag(s) @ R.T
    return K, rng.uniform(-0.6, 0.6, size=3)


def tumble(K, b, n=1000, noise=0.005, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u @ K.T + b + noise * rng.normal(size=(n, 3))


def attitudes(max_tilt=30.0, tilt_steps=3, yaw_steps=36, inclination=60.0):
    """(true body field m, accelerometer specific force) per tilted attitude (FRD/NED)."""
    inc = inclination * DEG
    f_ned = np.array([np.cos(inc), 0.0, np.sin(inc)])
    tilts = np.linspace(-max_tilt, max_tilt, tilt_steps) * DEG
    out_m, out_a = [], []
    for roll in tilts:
        for pitch in tilts:
            for yaw in np.arange(yaw_steps) * 2 * np.pi / yaw_steps:
                cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
                Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
                Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
                Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
                Rb = Rz @ Ry @ Rx  # body to NED
                out_m.append(Rb.T @ f_ned)
                out_a.append(-Rb.T[:, 2])  # specific force at rest points up
    return np.array(out_m), np.array(out_a)


M_TRUE, ACCEL = attitudes()
PSI_TRUE = magcal.heading(M_TRUE, ACCEL)


def heading_rms(calibrated, align=False):
    """RMS heading error (deg) of calibrated vectors against the truth,
    optionally after removing the best rotation (Kabsch)."""
    c = np.asarray(calibrated)
    if align:
        U, _, Vt = np.linalg.svd(M_TRUE.T @ c)
        D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
        c = c @ (U @ D @ Vt).T
    e = (magcal.heading(c, ACCEL) - PSI_TRUE + 180.0) % 360.0 - 180.0
    return float(np.sqrt(np.mean(e * e)))


def fit_quiet(X, **opts):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", magcal.CalibrationWarning)
        return magcal.fit(X, **opts)


SEEDS = range(1, 9)


@pytest.fixture(scope="module")
def runs():
    out = []
    for seed in SEEDS:
        K, b = symmetric_truth(seed)
        cal = fit_quiet(tumble(K, b, seed=seed))
        raw = M_TRUE @ K.T + b  # what the sensor reads at each test attitude
        out.append(
            dict(
                none=heading_rms(cal.apply(raw)),
                aligned=heading_rms(cal.apply(raw), align=True),
                triangular=heading_rms(cal.triangular().apply(raw)),
                cal=cal,
                K=K,
            )
        )
    return out


def test_unaligned_heading_is_within_noise_of_aligned(runs):
    none = np.array([r["none"] for r in runs])
    aligned = np.array([r["aligned"] for r in runs])
    assert np.median(none) <= 0.15, none
    assert none.max() <= 0.3, none
    assert np.all(none <= aligned + 0.1), (none, aligned)


def test_triangular_factor_rotates_the_output(runs):
    """The same data through the old upper-triangular G: degrees of heading
    error (the test above can fail), though the norms are identical."""
    tri = np.array([r["triangular"] for r in runs])
    assert np.median(tri) > 3.0, tri
    assert tri.min() > 1.0, tri


def test_fits_return_the_true_symmetric_inverse(runs):
    for r in runs:
        G, Ginv = r["cal"].G, np.linalg.inv(r["K"])
        assert np.array_equal(G, G.T)
        assert np.all(np.linalg.eigvalsh(G) > 0)
        # 0.5 % noise, 1000 samples: G within a few 1e-3 of K^-1, rotation included
        assert np.abs(G - Ginv).max() < 0.02 * np.abs(Ginv).max()
        U = r["cal"].G_triangular
        assert np.allclose(U.T @ U, G.T @ G, rtol=0, atol=1e-12 * np.abs(G).max() ** 2)


@pytest.mark.parametrize("method", magcal.methods())
def test_every_method_returns_a_symmetric_G(method):
    K, b = symmetric_truth(3)
    cal = fit_quiet(tumble(K, b, n=400, seed=9), method=method)
    assert np.array_equal(cal.G, cal.G.T)
    assert np.all(np.linalg.eigvalsh(cal.G) > 0)


def test_reduced_2d_G_is_symmetric():
    rng = np.random.default_rng(2)
    t = rng.uniform(0, 2 * np.pi, 300)
    A = np.array([[1.3, 0.2], [0.2, 0.8]])
    xy = np.c_[np.cos(t), np.sin(t)] @ A.T + [0.3, -0.1]
    X = np.c_[xy, np.full(len(t), 0.5)] + 0.002 * rng.normal(size=(len(t), 3))
    cal = magcal.fit_reduced_2d(X)
    assert cal.G[0, 1] == cal.G[1, 0]
    assert np.all(np.linalg.eigvalsh(cal.G) > 0)
    # (u, v) ~ (x, y) here, and the in-plane soft iron A is symmetric: G = A^-1
    assert np.abs(cal.G - np.linalg.inv(A)).max() < 0.01
    assert np.abs(np.linalg.norm(cal.apply(X), axis=1) - 1).max() < 0.02
