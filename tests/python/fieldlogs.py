"""Field-log cases with known truth, and the metrics of issue 13 (docs/field_logs.md).

Importable by the tests and by bench/field_logs.py; needs NumPy (and magcal
only for the fits and the real-data truths). Nothing here depends on pytest.

Model: raw = K m + b + w, with m the body-frame Earth field (|m| = field,
default 1), K the soft iron and scale (raw units per field unit), b the hard
iron and w the noise. The true calibration is m = K^-1 (raw - b).

Layout:
- Truth, symmetric_truth, general_truth
- attitude paths (rotation sequences, body -> world) and body_field()
- noise models
- corruptions: each returns (corrupted samples, indices of the injected rows)
- real recordings and their partial-coverage cuts
- metrics: heading errors (unaligned and Kabsch-aligned), outlier recall,
  diagnostics read with missing keys tolerated
- CASES: the named cases the bench and the tests share
"""

from __future__ import annotations

import functools
import math
import os
import time
import warnings
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from synth import rotation  # a uniformly random rotation (tests/python/synth.py)

FULL_SCALE = 32767.0  # int16 rail, counts
DIP_DEG = 60.0  # inclination of the Earth field used for the logs and the metric


# ------------------------------------------------------------------ truths


@dataclass(frozen=True)
class Truth:
    """raw = K m + b with |m| = field."""

    K: np.ndarray
    b: np.ndarray
    field: float = 1.0

    def raw(self, m: np.ndarray) -> np.ndarray:
        return np.asarray(m, dtype=float) @ self.K.T + self.b

    def body(self, raw: np.ndarray) -> np.ndarray:
        """The true body field of raw samples (noise and corruption included)."""
        return (np.asarray(raw, dtype=float) - self.b) @ np.linalg.inv(self.K).T

    @property
    def radius(self) -> float:
        """Mean semi-axis of the raw ellipsoid, raw units."""
        return float(np.mean(np.linalg.svd(self.K, compute_uv=False)) * self.field)

    @property
    def axis_ratio(self) -> float:
        s = np.linalg.svd(self.K, compute_uv=False)
        return float(s[0] / s[-1])

    @property
    def symmetric(self) -> bool:
        return bool(np.allclose(self.K, self.K.T, rtol=0, atol=1e-12 * np.abs(self.K).max()))




def _axis_scales(rng: np.random.Generator, max_ratio: float) -> np.ndarray:
    """Three scales with largest/smallest uniform in [1, max_ratio], geometric mean 1."""
    ratio = rng.uniform(1.0, max_ratio)
    s = np.array([1.0, rng.uniform(1.0, ratio), ratio])
    rng.shuffle(s)
    return s / np.prod(s) ** (1 / 3)


def _offset(rng: np.random.Generator, radius: float, offset: Tuple[float, float]) -> np.ndarray:
    u = rng.normal(size=3)
    return radius * rng.uniform(*offset) * u / np.linalg.norm(u)


def symmetric_truth(
    rng: np.random.Generator,
    *,
    max_ratio: float = 3.0,
    radius: float = 1000.0,
    offset: Tuple[float, float] = (0.2, 0.6),
    field: float = 1.0,
) -> Truth:
    """K = R diag(s) R^T (soft iron without rotation), axis ratio up to max_ratio.

    radius: mean semi-axis in raw units (counts); |b| is offset[0]-offset[1] of it.
    """
    R = rotation(rng)
    s = _axis_scales(rng, max_ratio)
    K = R @ np.diag(s) @ R.T
    K = K * radius / (np.mean(s) * field)
    K = 0.5 * (K + K.T)
    return Truth(K=K, b=_offset(rng, radius, offset), field=field)


def general_truth(
    rng: np.random.Generator,
    *,
    max_ratio: float = 3.0,
    radius: float = 1000.0,
    offset: Tuple[float, float] = (0.2, 0.6),
    field: float = 1.0,
) -> Truth:
    """K = R1 diag(s) R2: soft iron plus a rotation of the sensor axes."""
    s = _axis_scales(rng, max_ratio)
    K = rotation(rng) @ np.diag(s) @ rotation(rng) * radius / (np.mean(s) * field)
    return Truth(K=K, b=_offset(rng, radius, offset), field=field)


# ------------------------------------------------------------------ paths


def _skew_exp(w: np.ndarray) -> np.ndarray:
    """exp([w]x), Rodrigues."""
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3)
    k = w / th
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * Kx + (1 - math.cos(th)) * Kx @ Kx


def _ou(rng: np.random.Generator, n: int, dim: int, sigma: float, tau_samples: float) -> np.ndarray:
    """Stationary Ornstein-Uhlenbeck / AR(1) sequence, (n, dim), std sigma."""
    phi = math.exp(-1.0 / tau_samples) if tau_samples > 0 else 0.0
    q = sigma * math.sqrt(1 - phi * phi)
    out = np.empty((n, dim))
    x = sigma * rng.normal(size=dim)
    for i in range(n):
        out[i] = x
        x = phi * x + q * rng.normal(size=dim)
    return out


def integrate_rates(omega: np.ndarray, rate_hz: float, R0: Optional[np.ndarray] = None) -> np.ndarray:
    """Attitudes (n, 3, 3), body -> world, from body angular velocities (rad/s)."""
    n = len(omega)
    Rs = np.empty((n, 3, 3))
    R = np.eye(3) if R0 is None else R0.copy()
    dt = 1.0 / rate_hz
    for i in range(n):
        Rs[i] = R
        R = R @ _skew_exp(omega[i] * dt)
        if i % 64 == 0:  # keep it orthonormal
            u, _, vt = np.linalg.svd(R)
            R = u @ vt
    return Rs


def tumble(
    rng: np.random.Generator,
    n: int = 1000,
    *,
    rate_hz: float = 50.0,
    omega_rms: float = 2.5,
    omega_tau_s: float = 1.0,
) -> np.ndarray:
    """Hand-held tumble: smoothly varying random body rate (AR(1) per axis, rms
    omega_rms rad/s, correlation time omega_tau_s), integrated from a random start."""
    w = _ou(rng, n, 3, omega_rms, omega_tau_s * rate_hz)
    return integrate_rates(w, rate_hz, rotation(rng))


def ypr(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll), (n, 3, 3), body (FRD) -> world (NED)."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    R = np.empty((len(yaw), 3, 3))
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R


def vehicle(
    rng: np.random.Generator,
    n: int = 1000,
    *,
    rate_hz: float = 50.0,
    tilt_deg: Tuple[float, float] = (5.0, 20.0),
    turns: Tuple[float, float] = (2.0, 4.0),
) -> np.ndarray:
    """Mostly yaw (2-4 turns at a varying rate), roll and pitch slow sinusoids
    with amplitudes uniform in tilt_deg."""
    t = np.arange(n) / rate_hz
    T = t[-1] if n > 1 else 1.0
    rate = np.abs(1 + 0.5 * _ou(rng, n, 1, 1.0, 2.0 * rate_hz)[:, 0])
    yaw = rng.uniform(0, 2 * np.pi) + 2 * np.pi * rng.uniform(*turns) * np.cumsum(rate) / rate.sum()
    a_r, a_p = np.radians(rng.uniform(*tilt_deg, size=2))
    f_r, f_p = rng.uniform(1.5, 4.0, size=2) / T
    roll = a_r * np.sin(2 * np.pi * f_r * t + rng.uniform(0, 2 * np.pi))
    pitch = a_p * np.sin(2 * np.pi * f_p * t + rng.uniform(0, 2 * np.pi))
    return ypr(yaw, pitch, roll)


def sweep(rng: np.random.Generator, n: int = 1000, *, turns: float = 8.0, max_pitch_deg: float = 80.0) -> np.ndarray:
    """The calibration dance done in order: yaw turning (turns in all) while
    pitch goes from -max_pitch to +max_pitch over the log, so the field
    direction spirals from one side of the sphere to the other and attitude
    is ordered by time (what makes a drift bias the fit)."""
    t = np.arange(n) / max(n - 1, 1)
    yaw = rng.uniform(0, 2 * np.pi) + 2 * np.pi * turns * t
    pitch = np.radians(max_pitch_deg) * (2 * t - 1)
    roll = np.radians(10.0) * np.sin(2 * np.pi * 3 * t + rng.uniform(0, 2 * np.pi))
    return ypr(yaw, pitch, roll)


def turntable(rng: np.random.Generator, n: int = 1000, *, turns: float = 2.0) -> np.ndarray:
    """Level rotation about z only (a single plane of field directions)."""
    yaw = rng.uniform(0, 2 * np.pi) + 2 * np.pi * turns * np.arange(n) / n
    z = np.zeros(n)
    return ypr(yaw, z, z)


def earth_field(field: float = 1.0, dip_deg: float = DIP_DEG) -> np.ndarray:
    """World (NED) field: north and down components at the given dip."""
    d = math.radians(dip_deg)
    return field * np.array([math.cos(d), 0.0, math.sin(d)])


def body_field(R: np.ndarray, field: float = 1.0, dip_deg: float = DIP_DEG) -> np.ndarray:
    """m_body = R^T f_world for each attitude, (n, 3)."""
    return np.einsum("nji,j->ni", R, earth_field(field, dip_deg))


def restrict(
    m: np.ndarray, axis: np.ndarray, *, max_angle_deg: float = 90.0, n: Optional[int] = None
) -> np.ndarray:
    """The rows of m (in log order) whose direction is within max_angle_deg of
    axis (90: a hemisphere), the first n of them."""
    u = m / np.linalg.norm(m, axis=1, keepdims=True)
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    keep = np.flatnonzero(u @ a >= math.cos(math.radians(max_angle_deg)) - 1e-12)
    if n is not None:
        keep = keep[:n]
    return m[keep]


def cap_field(rng: np.random.Generator, n: int = 1000, *, max_angle_deg: float = 65.0, field: float = 1.0) -> np.ndarray:
    """Body field directions within max_angle_deg of a random body axis: the
    in-cap stretches of a long tumble, in log order, first n."""
    axis = rng.normal(size=3)
    frac = (1 - math.cos(math.radians(max_angle_deg))) / 2
    for mult in (3, 6, 12):
        m = restrict(body_field(tumble(rng, int(mult * n / frac) + 100), field), axis, max_angle_deg=max_angle_deg, n=n)
        if len(m) == n:
            return m
    raise RuntimeError("cap_field: tumble too short")


def cells_hit(u: np.ndarray) -> int:
    """How many of the 26 cube-direction cells (nearest of the directions
    {-1,0,1}^3 minus 0) the directions u hit."""
    d = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)], float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    uu = u / np.linalg.norm(u, axis=1, keepdims=True)
    return int(len(np.unique(np.argmax(uu @ d.T, axis=1))))


# ------------------------------------------------------------------ noise


def white_noise(rng: np.random.Generator, n: int, sigma: float, *, axes=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Independent Gaussian noise, std sigma * axes[k] on axis k (raw units)."""
    return sigma * np.asarray(axes, float) * rng.normal(size=(n, 3))


def ar1_noise(rng: np.random.Generator, n: int, sigma: float, *, tau_s: float = 1.0, rate_hz: float = 50.0) -> np.ndarray:
    """Stationary AR(1) noise per axis: std sigma, correlation time tau_s."""
    return _ou(rng, n, 3, sigma, tau_s * rate_hz)


def quantise(X: np.ndarray) -> np.ndarray:
    """To integer counts (the int16 rail kept)."""
    return np.clip(np.round(X), -FULL_SCALE - 1, FULL_SCALE)


# ------------------------------------------------------------------ corruptions
# Each takes (rng, X, truth, ...) and returns (X', rows): rows are the indices
# of the injected bad samples (sorted, int64), empty where the corruption has
# no distinct bad rows (a drift).


def _rows(rng: np.random.Generator, n: int, frac: float, minimum: int = 1) -> np.ndarray:
    k = max(minimum, int(round(frac * n)))
    return np.sort(rng.choice(n, size=min(k, n), replace=False)).astype(np.int64)


def _segment(rng: np.random.Generator, n: int, frac: float) -> np.ndarray:
    k = max(1, int(round(frac * n)))
    start = int(rng.integers(0, n - k + 1))
    return np.arange(start, start + k, dtype=np.int64)


def _unit(rng: np.random.Generator, k: int = 1) -> np.ndarray:
    u = rng.normal(size=(k, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def spikes(rng, X, truth: Truth, frac: float = 0.01, *, low: float = 2.0, high: float = 10.0):
    """frac of the rows replaced by b + r * U(low, high) * (random unit vector),
    r the mean raw radius."""
    X = X.copy()
    rows = _rows(rng, len(X), frac)
    X[rows] = truth.b + truth.radius * rng.uniform(low, high, size=(len(rows), 1)) * _unit(rng, len(rows))
    return X, rows


def saturated_row(rng, X, truth: Truth, value: float = FULL_SCALE):
    """One row (at a random index) set to (value, value, value)."""
    X = X.copy()
    row = int(rng.integers(0, len(X)))
    X[row] = value
    return X, np.array([row], dtype=np.int64)


def axis_glitches(rng, X, truth: Truth, frac: float = 0.01, *, kinds=("zero", "rail", "jump")):
    """frac of the rows get one axis corrupted: set to 0, set to +-FULL_SCALE,
    or jumped by +-U(2, 10) radii (kind chosen uniformly per row)."""
    X = X.copy()
    rows = _rows(rng, len(X), frac)
    for r in rows:
        ax = int(rng.integers(0, 3))
        kind = kinds[int(rng.integers(0, len(kinds)))]
        if kind == "zero":
            X[r, ax] = 0.0
        elif kind == "rail":
            X[r, ax] = FULL_SCALE * rng.choice((-1.0, 1.0))
        else:
            X[r, ax] += truth.radius * rng.uniform(2, 10) * rng.choice((-1.0, 1.0))
    return X, rows


def clip(rng, X, truth: Truth, level: Tuple[float, float] = (0.80, 0.95)):
    """Clipping per axis at level (uniform in the range) of that axis's largest
    |value| in the log (the sensor's range just covers the clean log): values
    beyond +-limit set to +-limit. rows: every row with a clipped axis."""
    X = X.copy()
    frac = rng.uniform(*level) if isinstance(level, tuple) else float(level)
    lim = frac * np.abs(X).max(axis=0)
    hit = np.any(np.abs(X) > lim, axis=1)
    X = np.clip(X, -lim, lim)
    return X, np.flatnonzero(hit).astype(np.int64)


def body_disturbance(rng, X, truth: Truth, strength: float = 0.20, frac: float = 0.30):
    """A body-fixed field d (|d| = strength * field, random direction) over a
    contiguous frac of the log (motor current): raw += K d there."""
    X = X.copy()
    rows = _segment(rng, len(X), frac)
    d = strength * truth.field * _unit(rng)[0]
    X[rows] += truth.K @ d
    return X, rows


def hard_iron_shift(rng, X, truth: Truth, strength: Tuple[float, float] = (0.05, 0.15), frac: Tuple[float, float] = (0.10, 0.30)):
    """An extra hard iron (|db| uniform in strength x radius, raw units) over a
    contiguous part (fraction uniform in frac) of the log."""
    X = X.copy()
    rows = _segment(rng, len(X), rng.uniform(*frac))
    X[rows] += truth.radius * rng.uniform(*strength) * _unit(rng)[0]
    return X, rows


def field_step(rng, X, truth: Truth, step: Tuple[float, float] = (0.03, 0.10), frac: Tuple[float, float] = (0.3, 0.5)):
    """Part of the log (a contiguous fraction uniform in frac) in a field
    1 + U(step) times stronger (the sensor moved near iron)."""
    X = X.copy()
    rows = _segment(rng, len(X), rng.uniform(*frac))
    k = 1 + rng.uniform(*step)
    X[rows] = truth.b + k * (X[rows] - truth.b)
    return X, rows


def drift(rng, X, truth: Truth, strength: float = 0.02):
    """Hard iron drifting linearly over the log by strength x radius (raw
    units, random direction), starting at 0. No distinct bad rows."""
    n = len(X)
    t = np.arange(n)[:, None] / max(n - 1, 1)
    return X + t * strength * truth.radius * _unit(rng)[0], np.zeros(0, dtype=np.int64)


# ------------------------------------------------------------------ logs


@dataclass
class Log:
    """One case's samples with its truth and injected rows."""

    X: np.ndarray
    truth: Truth
    bad_rows: np.ndarray = dc_field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    info: Dict[str, Any] = dc_field(default_factory=dict)


def synthetic_log(
    seed: int,
    *,
    path: str = "tumble",
    n: int = 1000,
    truth: str = "symmetric",
    max_ratio: float = 3.0,
    noise: float = 0.005,
    noise_kind: str = "white",
    corrupt: Optional[Callable[..., Tuple[np.ndarray, np.ndarray]]] = None,
    corrupt_kwargs: Optional[Dict[str, Any]] = None,
    extra: Sequence[Callable[..., Tuple[np.ndarray, np.ndarray]]] = (),
    quantised: bool = True,
    radius: float = 1000.0,
    offset: Tuple[float, float] = (0.2, 0.6),
    rate_hz: float = 50.0,
) -> Log:
    """A log of n samples in counts (radius ~1000, |b| 0.2-0.6 radius) on the given path.

    path: tumble | sweep | vehicle | turntable | cap | hemisphere. noise: std relative to
    the radius; noise_kind: white | aniso (z 3x) | ar1 (1 s at rate_hz).
    corrupt: one of the corruption functions (its rows become bad_rows);
    extra: further corruptions applied after it without recording rows
    (e.g. drift on top of AR(1) noise).
    """
    rng = np.random.default_rng(seed)
    T = (symmetric_truth if truth == "symmetric" else general_truth)(rng, max_ratio=max_ratio, radius=radius, offset=offset)
    if path == "tumble":
        m = body_field(tumble(rng, n, rate_hz=rate_hz))
    elif path == "vehicle":
        m = body_field(vehicle(rng, n, rate_hz=rate_hz))
    elif path == "sweep":
        m = body_field(sweep(rng, n))
    elif path == "turntable":
        m = body_field(turntable(rng, n))
    elif path == "cap":
        m = cap_field(rng, n, max_angle_deg=float(rng.uniform(60, 70)))
    elif path == "hemisphere":
        m = cap_field(rng, n, max_angle_deg=90.0)
    else:
        raise ValueError(f"unknown path {path!r}")
    sigma = noise * T.radius
    if noise_kind == "white":
        w = white_noise(rng, n, sigma)
    elif noise_kind == "aniso":
        w = white_noise(rng, n, sigma, axes=(1.0, 1.0, 3.0))
    elif noise_kind == "ar1":
        w = ar1_noise(rng, n, sigma, tau_s=1.0, rate_hz=rate_hz)
    else:
        raise ValueError(f"unknown noise_kind {noise_kind!r}")
    X = T.raw(m) + w
    rows = np.zeros(0, dtype=np.int64)
    if corrupt is not None:
        X, rows = corrupt(rng, X, T, **(corrupt_kwargs or {}))
    for f in extra:
        X, _ = f(rng, X, T)
    if quantised:
        X = quantise(X)
    return Log(X=X, truth=T, bad_rows=rows, info={"cells": cells_hit(m), "path": path, "seed": seed})


# ------------------------------------------------------------------ real recordings


def shared_data_dir() -> Path:
    """../shared/data next to the checkout (MAGCAL_SHARED_DATA overrides)."""
    env = os.environ.get("MAGCAL_SHARED_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "shared" / "data"


#: Full tumbles with a 3-axis magnetometer and >= 1000 samples (README of each
#: folder). Left out: bazhin (347 samples, sparse), mxl_estibone_mpu9250 (three
#: circles only), rasteiro_robot_lsm9ds0 (partial, disturbed near the robot).
#: tomisuarez2: the first 3000 rows are a 60 s static phase in one attitude,
#: dropped.
REAL_TUMBLES: Dict[str, int] = {
    "wagonwheel_magcal_example": 0,
    "tomisuarez2_qmc5883l": 3000,
    "broad_trial01_slow_rotation": 0,
    "sunsided_hmc5883l_full_sphere": 0,
    "mxl_ads_icm20948": 0,
    "mxl_ads_rm3100": 0,
    "repoimu_tstick_test11_trial2": 0,
}


def load_recording(name: str, *, max_rows: int = 2000, root: Optional[Path] = None) -> np.ndarray:
    """normalized.csv (mx,my,mz) of a shared recording: leading rows skipped
    (REAL_TUMBLES), consecutive repeated rows dropped (a magnetometer slower
    than the log), all-zero rows dropped, then evenly thinned to max_rows."""
    root = shared_data_dir() if root is None else root
    X = np.loadtxt(root / name / "normalized.csv", delimiter=",", skiprows=1)
    X = X[REAL_TUMBLES.get(name, 0):]
    X = X[np.any(X != 0, axis=1)]
    keep = np.ones(len(X), bool)
    keep[1:] = np.any(X[1:] != X[:-1], axis=1)
    X = X[keep]
    if max_rows and len(X) > max_rows:
        X = X[np.linspace(0, len(X) - 1, max_rows).round().astype(int)]
    return X


def available_recordings(root: Optional[Path] = None) -> List[str]:
    root = shared_data_dir() if root is None else root
    return [n for n in REAL_TUMBLES if (root / n / "normalized.csv").is_file()]


def truth_from_calibration(G: np.ndarray, b: np.ndarray, field: float) -> Truth:
    """The Truth whose body field is G (raw - b): K = G^-1."""
    return Truth(K=np.linalg.inv(np.asarray(G, float)), b=np.asarray(b, float).copy(), field=float(field))


def real_truth(X: np.ndarray) -> Truth:
    """magcal.fit(X) (auto) of the full recording, as the truth of its cuts."""
    import magcal

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal = magcal.fit(X)
    return truth_from_calibration(cal.G, cal.b, cal.field)


CUTS = ("hemisphere", "cap", "circles", "band")


def cut_rows(u: np.ndarray, kind: str, rng: np.random.Generator) -> Tuple[np.ndarray, Dict[str, Any]]:
    """Rows of the unit directions u (calibrated by the full fit) kept by a cut
    around a random direction / frame:
    hemisphere: u.a >= 0; cap: angle(u, a) <= U(60, 70) deg;
    circles: within 4 deg of one of three orthogonal great circles (|u.e_k| <= sin 4);
    band: within 20 deg of one plane (|u.a| <= sin 20, a vehicle tilting +-20)."""
    if kind == "hemisphere":
        a = _unit(rng)[0]
        return np.flatnonzero(u @ a >= 0), {"axis": a.tolist()}
    if kind == "cap":
        a = _unit(rng)[0]
        ang = float(rng.uniform(60, 70))
        return np.flatnonzero(u @ a >= math.cos(math.radians(ang))), {"axis": a.tolist(), "angle": ang}
    if kind == "circles":
        R = rotation(rng)
        near = np.abs(u @ R) <= math.sin(math.radians(4.0))
        return np.flatnonzero(near.any(axis=1)), {"frame": R.tolist()}
    if kind == "band":
        a = _unit(rng)[0]
        return np.flatnonzero(np.abs(u @ a) <= math.sin(math.radians(20.0))), {"normal": a.tolist()}
    raise ValueError(f"unknown cut {kind!r}")


_REAL_CACHE: Dict[str, Tuple[np.ndarray, Truth]] = {}


def real_cut_log(name: str, kind: str, seed: int, *, max_rows: int = 2000, min_rows: int = 150) -> Optional[Log]:
    """A cut of a shared recording (truth: the fit of the whole recording), or
    None when the cut keeps fewer than min_rows rows."""
    if name not in _REAL_CACHE:
        X = load_recording(name, max_rows=max_rows)
        _REAL_CACHE[name] = (X, real_truth(X))
    X, T = _REAL_CACHE[name]
    u = T.body(X)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    rows, info = cut_rows(u, kind, rng)
    if len(rows) < min_rows:
        return None
    info.update(recording=name, cut=kind, seed=seed, kept=len(rows), of=len(X), cells=cells_hit(u[rows]))
    return Log(X=X[rows], truth=T, info=info)


def real_full_log(name: str, *, max_rows: int = 2000) -> Log:
    """A whole recording against the plain fit of itself (auto with
    outliers="none" where that option exists): what robust fitting changes on
    clean real data."""
    import magcal

    X = load_recording(name, max_rows=max_rows)
    opts = {"outliers": "none"} if "outliers" in magcal.fit_options() else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal = magcal.fit(X, **opts)
    T = truth_from_calibration(cal.G, cal.b, cal.field)
    return Log(X=X, truth=T, info={"recording": name, "truth": "auto " + repr(opts), "seed": 0, "n": len(X)})


def real_corrupted_log(name: str, corrupt: Callable[..., Tuple[np.ndarray, np.ndarray]], seed: int,
                       *, max_rows: int = 2000, **kw: Any) -> Log:
    """A whole recording (truth: its fit, real_truth) with a corruption
    injected in log order."""
    if name not in _REAL_CACHE:
        X = load_recording(name, max_rows=max_rows)
        _REAL_CACHE[name] = (X, real_truth(X))
    X, T = _REAL_CACHE[name]
    rng = np.random.default_rng(seed)
    Y, rows = corrupt(rng, X, T, **kw)
    return Log(X=Y, truth=T, bad_rows=rows, info={"recording": name, "seed": seed, "corruption": corrupt.__name__})


# ------------------------------------------------------------------ metrics


def test_attitudes(
    field: float = 1.0, *, dip_deg: float = DIP_DEG, max_tilt_deg: float = 30.0, tilt_steps: int = 3, yaw_steps: int = 36
) -> Tuple[np.ndarray, np.ndarray]:
    """(m_body (n, 3), down_body (n, 3)) over yaw on a full circle x roll and
    pitch on a grid in [-max_tilt, max_tilt]: magcal's HeadingTestSettings
    (quality/uncertainty.hpp, for_each_test_attitude)."""
    T = math.radians(max_tilt_deg)
    tilts = np.linspace(-T, T, tilt_steps) if tilt_steps > 1 else np.zeros(1)
    roll, pitch, yaw = np.meshgrid(tilts, tilts, 2 * np.pi * np.arange(yaw_steps) / yaw_steps, indexing="ij")
    R = ypr(yaw.ravel(), pitch.ravel(), roll.ravel())
    m = np.einsum("nji,j->ni", R, earth_field(field, dip_deg))
    down = R[:, 2, :]  # R^T e_z
    return m, down


def heading_deg(v: np.ndarray, down: np.ndarray) -> np.ndarray:
    """Tilt-compensated heading (docs/heading.md): n = v - (v.d)d, e = d x v,
    atan2(e_x, n_x), degrees."""
    d = down / np.linalg.norm(down, axis=1, keepdims=True)
    n = v - np.sum(v * d, axis=1, keepdims=True) * d
    e = np.cross(d, v)
    return np.degrees(np.arctan2(e[:, 0], n[:, 0]))


def wrap180(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def nearest_rotation(B: np.ndarray) -> np.ndarray:
    """The rotation Q maximising sum a_i . Q b_i for B = sum a_i b_i^T (Kabsch, det +1)."""
    U, _, Vt = np.linalg.svd(B)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    return U @ D @ Vt


def heading_errors(G: np.ndarray, b: np.ndarray, truth: Truth, **attitudes: Any) -> Dict[str, float]:
    """RMS heading error (deg) of the calibration est = G (x - b) when the raw
    sample is x = K m + b_true, over test_attitudes(truth.field).

    unaligned: heading from est and down against heading from m.
    aligned: the rotation Q nearest to aligning est with m removed first
    (magcal's heading_rms_error, which the predicted figure is built from).
    rotation_deg: the angle of that Q."""
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(b))):
        nan = float("nan")
        return {"unaligned": nan, "aligned": nan, "rotation_deg": nan}
    G = np.asarray(G, float)
    b = np.asarray(b, float)
    return heading_errors_of(lambda x: (x - b) @ G.T, truth, **attitudes)


def heading_errors_of(apply: Callable[[np.ndarray], np.ndarray], truth: Truth, **attitudes: Any) -> Dict[str, float]:
    """heading_errors for any calibration function raw -> calibrated, e.g. a
    Calibration's apply (what a user gets)."""
    m, down = test_attitudes(truth.field, **attitudes)
    est = np.asarray(apply(truth.raw(m)), float)
    if not np.all(np.isfinite(est)):
        nan = float("nan")
        return {"unaligned": nan, "aligned": nan, "rotation_deg": nan}
    h0 = heading_deg(m, down)
    un = wrap180(heading_deg(est, down) - h0)
    Q = nearest_rotation(m.T @ est)
    al = wrap180(heading_deg(est @ Q.T, down) - h0)
    ang = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(Q) - 1) / 2))))
    return {
        "unaligned": float(np.sqrt(np.mean(un**2))),
        "aligned": float(np.sqrt(np.mean(al**2))),
        "rotation_deg": ang,
    }


def diag(cal: Any, key: str, default: Any = None) -> Any:
    """cal.diagnostics[key], or default when the key does not exist (yet)."""
    try:
        v = cal.diagnostics[key]
    except (KeyError, AttributeError):
        return default
    return default if v is None else v


#: An injected row counts for the recall only when the corruption put it
#: this far (relative to the radius) off the true ellipsoid: magcal never
#: excludes residuals below OutlierSettings.min_residual (5 %), and an axis
#: zeroed where it was near zero leaves the sample on the ellipsoid, no
#: outlier of the model (and harmless).
DETECTABLE = 0.05


def detectable_rows(log: "Log") -> np.ndarray:
    """The injected rows whose true relative residual |K^-1 (x - b)| / field - 1
    exceeds DETECTABLE."""
    if len(log.bad_rows) == 0:
        return log.bad_rows
    T = log.truth
    y = (log.X[log.bad_rows] - T.b) @ np.linalg.inv(T.K).T
    e = np.abs(np.linalg.norm(y, axis=1) / T.field - 1)
    return log.bad_rows[e > DETECTABLE]


def outlier_recall(cal: Any, bad_rows: np.ndarray) -> float:
    """Fraction of the injected rows reported in diagnostics['outlier_rows'];
    NaN when the key does not exist or nothing was injected."""
    rep = diag(cal, "outlier_rows", None)
    if rep is None or len(bad_rows) == 0:
        return float("nan")
    return float(np.isin(bad_rows, np.asarray(rep, dtype=np.int64)).mean())


def false_outliers(cal: Any, bad_rows: np.ndarray, n: int) -> float:
    """Fraction of the clean rows reported as outliers; NaN without the key."""
    rep = diag(cal, "outlier_rows", None)
    if rep is None:
        return float("nan")
    rep = np.asarray(rep, dtype=np.int64)
    clean = n - len(bad_rows)
    return float(np.count_nonzero(~np.isin(rep, bad_rows)) / clean) if clean else float("nan")


# ------------------------------------------------------------------ features


def fit_options() -> Dict[str, Any]:
    import magcal

    return dict(magcal.fit_options())


def has_option(name: str) -> bool:
    return name in fit_options()


def has_option_like(*fragments: str) -> bool:
    """Whether some fit() option contains one of the fragments."""
    return any(f in o for o in fit_options() for f in fragments)


def has_method(name: str) -> bool:
    import magcal

    return name in magcal.methods()


@functools.lru_cache(maxsize=None)
def diagnostic_keys() -> Tuple[str, ...]:
    """The keys of an auto fit's diagnostics on a small clean tumble."""
    import magcal

    log = synthetic_log(12345, n=300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return tuple(magcal.fit(log.X).diagnostics)


def has_key_like(*fragments: str) -> bool:
    """Whether some diagnostics key contains one of the fragments."""
    keys = diagnostic_keys()
    return any(f in k for k in keys for f in fragments)


@functools.lru_cache(maxsize=None)
def symmetric_frame() -> bool:
    """The frame change of issue 13: auto returns G symmetric (the symmetric
    root of H), or Calibration has the triangular factor under a name
    containing 'triangular'."""
    import magcal

    if any("triangular" in n.lower() for n in dir(magcal.Calibration)):
        return True
    log = synthetic_log(12345, n=300, truth="general")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        G = np.asarray(magcal.fit(log.X).G)
    return bool(np.allclose(G, G.T, rtol=0, atol=1e-9 * np.abs(G).max()) and abs(G[1, 0]) > 1e-6 * np.abs(G).max())


# ------------------------------------------------------------------ one run


@dataclass
class Run:
    case: str
    fit: str
    seed: int
    heading_unaligned: float
    heading_aligned: float
    rotation_deg: float
    verdict: str
    predicted: float
    recall: float
    false_outliers: float
    n_outliers: float
    warned: bool
    seconds: float
    reason: str = ""
    model: str = ""
    error: str = ""
    info: Dict[str, Any] = dc_field(default_factory=dict)

    def as_dict(self) -> Dict[str, Any]:
        d = dict(self.__dict__)
        for k, v in list(d.items()):
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d


def fit_and_score(case: str, label: str, log: Log, method: str = "auto", options: Optional[Dict[str, Any]] = None) -> Run:
    """magcal.fit(log.X, method, **options), timed, scored against log.truth."""
    import magcal

    options = dict(options or {})
    nan = float("nan")
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        try:
            cal = magcal.fit(log.X, method, **options)
        except Exception as e:  # CalibrationError, a refused fit
            dt = time.perf_counter() - t0
            return Run(case, label, int(log.info.get("seed", -1)), nan, nan, nan, "error", nan, nan, nan, nan,
                       False, dt, error=f"{type(e).__name__}: {e}", info=log.info)
    dt = time.perf_counter() - t0
    warned = any(issubclass(x.category, magcal.CalibrationWarning) for x in w)
    h = heading_errors_of(cal.apply, log.truth)  # what cal.apply() gives a user
    n_out = diag(cal, "outliers", None)
    return Run(
        case=case,
        fit=label,
        seed=int(log.info.get("seed", -1)),
        heading_unaligned=h["unaligned"],
        heading_aligned=h["aligned"],
        rotation_deg=h["rotation_deg"],
        verdict=str(diag(cal, "verdict", "none")),
        predicted=float(diag(cal, "heading_rms_deg", nan)),
        recall=outlier_recall(cal, detectable_rows(log)),
        false_outliers=false_outliers(cal, log.bad_rows, len(log.X)),
        n_outliers=float(n_out) if n_out is not None else nan,
        warned=warned,
        seconds=dt,
        reason=str(diag(cal, "reason", "")),
        model=str(diag(cal, "model", "")),
        info=log.info,
    )


# ------------------------------------------------------------------ cases


@dataclass
class Case:
    """A named case: make(seed) -> Log (None to skip), the fits to compare
    ({label: (method, options)}, options may be filtered by availability),
    and the issue's target for it (text)."""

    name: str
    group: str
    make: Callable[[int], Optional[Log]]
    description: str
    target: str = ""
    fits: Dict[str, Tuple[str, Dict[str, Any]]] = dc_field(default_factory=dict)


def _synth(**kw: Any) -> Callable[[int], Log]:
    return lambda seed: synthetic_log(seed, **kw)


def _corrupt(f, **kw) -> Dict[str, Any]:
    return {"corrupt": f, "corrupt_kwargs": kw}


ROBUST_FITS = {"auto": ("auto", {}), "auto outliers=none": ("auto", {"outliers": "none"}), "sphere": ("sphere", {})}
PLAIN_FITS = {"auto": ("auto", {}), "sphere": ("sphere", {})}


def full_fit() -> Tuple[str, Dict[str, Any]]:
    """The full 10-parameter fit: auto with its model choice turned off where
    an option for that exists (choose_parameters=False, AutoSettings'
    name; or an option model / auto_model / fit_model taking "full"); where
    auto chooses its model without such an option, ALS refined geometrically
    (method "als", refine=True); else auto itself (until auto chooses its
    model, auto *is* the full fit)."""
    try:
        import magcal
        from magcal._fit import settings_from_options
    except ImportError:
        return ("auto", {})
    opts = magcal.fit_options()
    for name in ("choose_parameters", "auto_choose_parameters"):
        if name in opts:
            return ("auto", {name: False})
    for name in ("model", "auto_model", "fit_model", "models"):
        if name in opts:
            try:
                settings_from_options(**{name: "full"})
            except (TypeError, ValueError):
                continue
            return ("auto", {name: "full"})
    if "diagonal" in magcal.methods() and "refine" in opts:
        # auto chooses its model but cannot be told not to: the full
        # ellipsoid refined geometrically from the ALS start instead.
        return ("als", {"refine": True})
    return ("auto", {})


#: For the cut-real cases: the hard-iron-only fit and the full ellipsoid.
FULL_FIT: Tuple[str, Dict[str, Any]] = full_fit()
CUT_FITS = {"auto": ("auto", {}), "sphere (hard iron)": ("sphere", {}), "full": FULL_FIT}
PLANAR_FITS = {m: (m, {}) for m in ("auto", "als", "plane", "li-griffiths", "ga")}


def _cases() -> List[Case]:
    c: List[Case] = []
    T1 = "aligned heading <= 0.1 deg median, <= 0.5 worst; no degenerate; recall >= 0.9"
    c.append(Case("clean tumble, symmetric K", "clean", _synth(), "tumble, N=1000, 0.5 % white noise, K = R diag(s) R^T, axis ratio <= 3",
                  "unaligned <= 0.15 deg median, <= 0.3 worst; verdict good (coverage on calibrated directions)", dict(PLAIN_FITS)))
    c.append(Case("clean tumble, general K", "clean", _synth(truth="general"), "as above, K = R1 diag(s) R2 (axes rotated: unaligned error expected)",
                  "aligned within noise", dict(PLAIN_FITS)))
    for p in (1, 5, 10):
        c.append(Case(f"spikes {p} %", "outliers", _synth(**_corrupt(spikes, frac=p / 100)),
                      f"{p} % of rows replaced by b + U(2,10) radii in random directions", T1, dict(ROBUST_FITS)))
    c.append(Case("saturated row", "outliers", _synth(**_corrupt(saturated_row)), "one row (32767, 32767, 32767), counts", T1, dict(ROBUST_FITS)))
    for p in (1, 5, 10):
        c.append(Case(f"axis glitches {p} %", "outliers", _synth(**_corrupt(axis_glitches, frac=p / 100)),
                      f"{p} % of rows: one axis set to 0, to +-32767 or jumped by +-U(2,10) radii", T1, dict(ROBUST_FITS)))
    T4 = "non-good verdict naming it, or aligned heading <= 1 deg"
    c.append(Case("motor disturbance", "disturbance", _synth(**_corrupt(body_disturbance)),
                  "body-fixed field 20 % of the field over a contiguous 30 % of the log",
                  "non-good in >= 9 of 10 runs; aligned heading <= 1 deg median", dict(ROBUST_FITS)))
    c.append(Case("hard-iron shift", "disturbance", _synth(**_corrupt(hard_iron_shift)),
                  "extra hard iron 5-15 % of the radius over a contiguous 10-30 %", T4, dict(ROBUST_FITS)))
    c.append(Case("field step", "disturbance", _synth(**_corrupt(field_step)),
                  "field 3-10 % stronger over a contiguous 30-50 %", T4, dict(ROBUST_FITS)))
    c.append(Case("hard-iron drift", "disturbance", _synth(**_corrupt(drift)), "tumble, hard iron drifting linearly by 2 % of the radius", T4, dict(ROBUST_FITS)))
    c.append(Case("hard-iron drift, ordered sweep", "disturbance", _synth(path="sweep", **_corrupt(drift)),
                  "sweep path (yaw turns while pitch goes -80 to +80 deg: attitude ordered by time), drift 2 % of the radius",
                  T4 + " (drift ordered by attitude, where detectable)", dict(ROBUST_FITS)))
    c.append(Case("clipping", "disturbance", _synth(**_corrupt(clip)), "each axis clipped at 80-95 % of its largest |value|", T4, dict(ROBUST_FITS)))
    c.append(Case("AR(1) noise + drift", "prediction", _synth(noise_kind="ar1", extra=(drift,)),
                  "AR(1) noise 0.5 %, 1 s correlation at 50 Hz, plus 2 % hard-iron drift",
                  "predicted >= 0.5x actual (aligned) heading error in the median", dict(PLAIN_FITS)))
    c.append(Case("turntable, z noise 3x", "planar", _synth(path="turntable", noise_kind="aniso"),
                  "level rotation about z only, noise std 0.5 % on x, y and 1.5 % on z",
                  "degenerate for every method, with the warning", dict(PLANAR_FITS)))
    for path, text in (("vehicle", "mostly yaw, roll and pitch sinusoids of 5-20 deg"), ("cap", "field directions within 60-70 deg of one axis"),
                       ("hemisphere", "field directions in one hemisphere")):
        c.append(Case(f"{path} (synthetic)", "coverage", _synth(path=path), text + ", N=1000, 0.5 % white noise",
                      "auto <= 1.1x the better of sphere and full", dict(CUT_FITS)))
    c.append(Case("real: whole recordings", "real-clean", _real_any(lambda name, seed: real_full_log(name)),
                  "each shared full tumble, whole (<= 2000 rows), against its own plain fit (auto, outliers='none' where it exists)",
                  "nothing changes on clean data (heading ~0, no outliers reported)", dict(ROBUST_FITS)))
    c.append(Case("real + spikes 5 %", "real-corrupt", _real_any(lambda name, seed: real_corrupted_log(name, spikes, seed, frac=0.05)),
                  "shared full tumbles, 5 % of rows replaced by spikes of 2-10 radii", T1, dict(ROBUST_FITS)))
    c.append(Case("real + motor disturbance", "real-corrupt", _real_any(lambda name, seed: real_corrupted_log(name, body_disturbance, seed)),
                  "shared full tumbles, body-fixed field 20 % of the field over a contiguous 30 % in log order",
                  "non-good verdict, or aligned heading <= 1 deg", dict(ROBUST_FITS)))
    c.append(Case("cap, near-spherical sensor", "coverage", _synth(path="cap", max_ratio=1.05, offset=(0.5, 2.0)),
                  "field directions within 60-70 deg of one axis, axis ratio <= 1.05, |b| 0.5-2 radii (a factory-calibrated IMU turned through a few cells)",
                  "auto <= 1.1x the better of sphere and full", dict(CUT_FITS)))
    for kind, text in (("hemisphere", "one hemisphere"), ("cap", "a 60-70 deg cap"), ("circles", "three orthogonal circles (+-4 deg)"),
                       ("band", "+-20 deg vehicle band")):
        c.append(Case(f"real cut: {kind}", "real", _real_maker(kind), f"shared full tumbles cut to {text} of the full fit's calibrated directions",
                      "auto <= 1.1x the better of sphere and full", dict(CUT_FITS)))
    return c


def _real_any(f: Callable[[str, int], Log]) -> Callable[[int], Optional[Log]]:
    def make(seed: int) -> Optional[Log]:
        names = available_recordings()
        if not names:
            return None
        return f(names[seed % len(names)], seed)

    return make


def _real_maker(kind: str) -> Callable[[int], Optional[Log]]:
    def make(seed: int) -> Optional[Log]:
        names = available_recordings()
        if not names:
            return None
        return real_cut_log(names[seed % len(names)], kind, seed)

    return make


CASES: List[Case] = _cases()


def case(name: str) -> Case:
    for c in CASES:
        if c.name == name:
            return c
    raise KeyError(name)


def available_fits(fits: Dict[str, Tuple[str, Dict[str, Any]]]) -> Dict[str, Tuple[str, Dict[str, Any]]]:
    """The fits whose method and options this magcal has."""
    import magcal

    opts = set(magcal.fit_options())
    meths = set(magcal.methods())
    return {k: v for k, v in fits.items() if v[0] in meths and set(v[1]) <= opts}
