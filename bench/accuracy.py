#!/usr/bin/env python3
"""Accuracy benchmark of every calibration method of magcal.fit().

Runs after ``pip install .[plot]``; every fit goes through
``magcal.fit(X, method=...)``. Two parts:

1. Synthetic data with known truth (raw = K m + b + w, m on the sphere of the
   field): coverage full / hemisphere cap / 70 deg cap / vehicle tilting
   +-20 deg / +-5 deg, noise 0.5 / 1 / 2 % of the field, N = 200 / 1000 /
   5000, several seeds. Per method: heading RMS and max error over a separate
   grid of test attitudes (after removing the constant rotation between the
   calibrated and the true body frame, which a magnetometer cannot observe),
   shape error of G^T G, bias error, failures, median runtime.
2. The real recordings of the shared data folder (README there): spread of
   the calibrated norm per method on every set, and on the sets with a
   reference orientation (BROAD, RepoIMU, Rasteiro) the heading error
   against it.

    python bench/accuracy.py                 # full run (a few minutes on 2 cores)
    python bench/accuracy.py --quick         # smoke run (seconds)
    python bench/accuracy.py --markdown docs/benchmarks.md --plots docs/

``--markdown FILE`` replaces the section "## Accuracy" of FILE (up to the
next "## " heading) with the tables; ``--plots DIR`` writes PNG figures.
The test attitudes per case are in CASES (``test_tilt``) and explained in
docs/benchmarks.md, "Accuracy".
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
import warnings
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

DEG = math.pi / 180.0
DIP_DEG = 60.0  # dip of the synthetic Earth field (vehicle cases and test attitudes)

# ------------------------------------------------------------------ cases


@dataclass(frozen=True)
class Case:
    name: str
    title: str
    kind: str  # "full", "cap", "vehicle"
    cap_deg: float = 0.0  # cap: field directions within cap_deg of the body +z axis
    tilt_deg: float = 0.0  # vehicle: roll and pitch uniform in +-tilt_deg, any yaw
    test_tilt: float = 30.0  # test attitudes: roll, pitch on a grid in +-test_tilt
    partial: bool = True


#: Test attitudes are those the calibration data cover: a calibration is
#: scored where it is meant to be used, not extrapolated. With a 60 deg dip
#: the field lies 30 deg from the body z axis when level; roll and pitch up to
#: T put it up to about 30 + T*sqrt(2) deg from body z (corners of the grid).
#:  - full: any attitude; +-60 deg (pitch beyond that nears the heading's singularity);
#:  - cap90 (hemisphere about body +z): +-40 deg keeps the field within ~87 deg;
#:  - cap70: +-28 deg keeps it within ~70 deg;
#:  - vehicles: the tilt range they were calibrated in (+-20, +-5 deg).
CASES: Tuple[Case, ...] = (
    Case("full", "full sphere", "full", test_tilt=60.0, partial=False),
    Case("cap90", "hemisphere cap", "cap", cap_deg=90.0, test_tilt=40.0),
    Case("cap70", "70 deg cap", "cap", cap_deg=70.0, test_tilt=28.0),
    Case("tilt20", "vehicle +-20 deg", "vehicle", tilt_deg=20.0, test_tilt=20.0),
    Case("tilt5", "vehicle +-5 deg", "vehicle", tilt_deg=5.0, test_tilt=5.0),
)

#: (label, method, options). "ga" is the paper's method with Table 1 settings.
#: The fit_method methods refuse single-plane samples by default
#: (refuse_planar); here they fit them, so that every method is scored on
#: every run (plane, ga and auto fit them by default and flag them).
METHODS: Tuple[Tuple[str, str, Dict], ...] = (
    ("minmax", "minmax", {"refuse_planar": False}),
    ("sphere", "sphere", {"refuse_planar": False}),
    ("plane", "plane", {}),  # the paper's Eq. 21 on the fixed plane (0, 0, 1)
    ("li-griffiths", "li-griffiths", {"refuse_planar": False}),
    ("als", "als", {"refuse_planar": False}),
    ("ga", "ga", {}),
    ("ga-scale-free", "ga-scale-free", {"refuse_planar": False}),
    ("auto", "auto", {}),
)
QUICK_METHODS = METHODS


def default_K() -> np.ndarray:
    """The distortion of tests/cpp/synthetic.hpp: scales 0.85-1.2, skew."""
    return np.array([[1.20, 0.08, -0.05], [0.03, 0.85, 0.07], [-0.04, 0.02, 1.05]])


DEFAULT_B = np.array([0.4, -0.25, 0.6])  # hard iron, in units of the field


def rot_ypr(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Body (FRD) to NED rotations, z-y-x sequence, shape (n, 3, 3)."""
    cy, sy, cp, sp, cr, sr = (np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll))
    R = np.empty(yaw.shape + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def field_ned() -> np.ndarray:
    return np.array([math.cos(DIP_DEG * DEG), 0.0, math.sin(DIP_DEG * DEG)])


def make_samples(case: Case, n: int, noise: float, seed: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(raw samples (n, 3), K, b) with raw = K m + b + noise * w, |m| = 1."""
    rng = np.random.default_rng([seed, n, int(round(noise * 1e4)), zlib.crc32(case.name.encode()) & 0xFFFF])
    K, b = default_K(), DEFAULT_B.copy()
    if case.kind == "full":
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
    elif case.kind == "cap":
        cmin = math.cos(case.cap_deg * DEG)
        z = cmin + (1.0 - cmin) * rng.random(n)
        phi = 2 * math.pi * rng.random(n)
        r = np.sqrt(np.maximum(0.0, 1 - z * z))
        u = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    else:
        t = case.tilt_deg * DEG
        R = rot_ypr(2 * math.pi * rng.random(n), t * (2 * rng.random(n) - 1), t * (2 * rng.random(n) - 1))
        u = np.einsum("nji,j->ni", R, field_ned())  # R^T f
    X = u @ K.T + b + noise * rng.normal(size=(n, 3))
    return X, K, b


def test_attitudes(tilt_deg: float, yaw_steps: int = 36, tilt_steps: int = 5) -> np.ndarray:
    """Body-to-NED rotations: yaw every 10 deg x roll x pitch on a grid in +-tilt."""
    tilts = np.linspace(-tilt_deg, tilt_deg, tilt_steps) * DEG if tilt_deg > 0 else np.zeros(1)
    yaw = np.arange(yaw_steps) * 2 * math.pi / yaw_steps
    Y, P, Rl = np.meshgrid(yaw, tilts, tilts, indexing="ij")
    return rot_ypr(Y.ravel(), P.ravel(), Rl.ravel())


def headings(m: np.ndarray, down: np.ndarray) -> np.ndarray:
    """Tilt-compensated heading (deg) of the body x axis, FRD body, NED world."""
    east = np.cross(down, m)
    north = np.cross(east, down)
    return np.degrees(np.arctan2(east[:, 0] / np.linalg.norm(east, axis=1), north[:, 0] / np.linalg.norm(north, axis=1)))


def nearest_rotation(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Q (det +1) minimising sum |a_i - Q b_i|^2 (Kabsch); rows of A, B."""
    U, _, Vt = np.linalg.svd(A.T @ B)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def wrap180(d: np.ndarray) -> np.ndarray:
    return (d + 180.0) % 360.0 - 180.0


def heading_errors(
    G: np.ndarray, b: np.ndarray, K: np.ndarray, b_true: np.ndarray, R: np.ndarray, align: bool = True
) -> np.ndarray:
    """Heading errors (deg) of calibration (G, b) at attitudes R (n, 3, 3).

    align: remove the best rotation between the calibrated and the true
    vectors first (what a magnetometer cannot observe); False scores
    G (x - b) as it is, against the frame of K."""
    m = np.einsum("nji,j->ni", R, field_ned())  # true body field, |m| = 1
    down = R[:, 2, :]  # R^T e_z: NED down in body axes
    x = m @ K.T + b_true
    c = (x - b) @ G.T
    if align:
        Q = nearest_rotation(m, c)
        c = c @ Q.T
    return wrap180(headings(c, down) - headings(m, down))


# ------------------------------------------------------------------ runs


def _fit(X: np.ndarray, method: str, opts: Dict):
    import magcal

    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cal = magcal.fit(X, method=method, **opts)
    except magcal.CalibrationError as e:
        return None, time.perf_counter() - t0, e.code
    return cal, time.perf_counter() - t0, ""


def run_config(args: Tuple[Case, float, int, int, Sequence[Tuple[str, str, Dict]]]) -> List[Dict]:
    """All methods on one synthetic configuration (case, noise, n, seed)."""
    case, noise, n, seed, methods = args
    X, K, b = make_samples(case, n, noise, seed)
    H_true = np.linalg.inv(K).T @ np.linalg.inv(K)
    R = test_attitudes(case.test_tilt)
    rows = []
    for label, method, opts in methods:
        cal, dt, err = _fit(X, method, opts)
        row = {"case": case.name, "noise": noise, "n": n, "seed": seed, "method": label, "time": dt, "error": err}
        if cal is not None:
            G, bb = np.asarray(cal.G), np.asarray(cal.b)
            e = heading_errors(G, bb, K, b, R)
            row["heading_rms"] = float(np.sqrt(np.mean(e**2)))
            row["heading_max"] = float(np.max(np.abs(e)))
            row["shape"] = float(np.linalg.norm(G.T @ G - H_true) / np.linalg.norm(H_true))
            row["bias"] = float(np.linalg.norm(bb - b))
            row["verdict"] = cal.diagnostics.get("verdict", "")
            row["noise_frame"] = cal.diagnostics.get("noise_frame") or ""
        rows.append(row)
    return rows


# ------------------------------------------------------------------ real data

#: (name, folder, file, remap or None, reference file or None, world up axis).
REAL_SETS = (
    ("wagonwheel", "wagonwheel_magcal_example", "normalized.csv"),
    ("bazhin", "bazhin_ellipsoid_fit_sample", "normalized.csv"),
    ("tomisuarez2", "tomisuarez2_qmc5883l", "normalized.csv"),
    ("tomisuarez2-noisy", "tomisuarez2_qmc5883l", "normalized_noisy.csv"),
    ("broad", "broad_trial01_slow_rotation", "normalized.csv"),
    ("sunsided", "sunsided_hmc5883l_full_sphere", "normalized.csv"),
    ("icm20948", "mxl_ads_icm20948", "normalized.csv"),
    ("rm3100", "mxl_ads_rm3100", "normalized.csv"),
    ("mpu9250", "mxl_estibone_mpu9250", "normalized.csv"),
    ("mpu9250-rm3100", "mxl_estibone_mpu9250", "normalized_rm3100.csv"),
    ("rasteiro", "rasteiro_robot_lsm9ds0", "normalized.csv"),
    ("repoimu", "repoimu_tstick_test11_trial2", "normalized.csv"),
)
QUICK_REAL = ("wagonwheel", "repoimu")


def find_data(given: Optional[str]) -> Optional[Path]:
    cands = [given] if given else []
    cands += [os.environ.get("MAGCAL_SHARED_DATA", "")]
    root = Path(__file__).resolve().parent.parent
    cands += [str(root.parent / "shared" / "data"), str(root.parent.parent / "shared" / "data")]
    for c in cands:
        if c and (Path(c) / "README.md").is_file():
            return Path(c)
    return None


def quat_to_R(q: np.ndarray) -> np.ndarray:
    """Hamilton (w, x, y, z) quaternions to rotation matrices (n, 3, 3), sensor to world."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def load_real(data: Path, name: str, folder: str, file: str):
    """(samples, rotations sensor->world z-up or None) with invalid rows removed."""
    X = np.loadtxt(data / folder / file, delimiter=",", skiprows=1)
    R = None
    ref = data / folder / "reference.csv"
    if name == "broad":
        q = np.loadtxt(ref, delimiter=",", skiprows=1, usecols=(1, 2, 3, 4))
        R = quat_to_R(np.where(np.isfinite(q), q, 1.0))
        R[~np.all(np.isfinite(q), axis=1)] = np.nan  # rows without reference
    elif name == "rasteiro":
        # Axis remap of the README (TestScript.m): m_abb = (-my, mx, -mz); row 0 is all zeros.
        X = np.stack([-X[:, 1], X[:, 0], -X[:, 2]], axis=1)
        # The README's check: m_abb = R(q) m_world + b and R(q)^T acc_abb = g up,
        # so R(q) maps world to sensor: sensor to world is R(q)^T.
        q = np.loadtxt(ref, delimiter=",", skiprows=1, usecols=(1, 2, 3, 4))
        R = quat_to_R(q).transpose(0, 2, 1)
        keep = np.any(X != 0, axis=1)
        X, R = X[keep], R[keep]
    elif name == "repoimu":
        raw = data / folder / "TStick_Test11_Trial2.csv"
        rows = []
        with open(raw) as f:
            for i, line in enumerate(f):
                parts = line.split(";")
                if i < 2 or len(parts) < 14 or not all(p.strip() for p in parts[11:14]):
                    continue
                rows.append([float(p) for p in parts[1:5]])
        q = np.asarray(rows)
        R = quat_to_R(q) if len(q) == len(X) else None
    return X, R


def heading_vs_reference(c: np.ndarray, R: np.ndarray) -> Tuple[float, float]:
    """RMS and 95th percentile heading error (deg) of calibrated vectors c
    (sensor axes) against reference rotations R (sensor to a z-up world).

    Removes what a magnetometer cannot know: a constant rotation Q from the
    magnetometer's to the reference body frame and the field direction in the
    world (its azimuth is the reference; no declination). Alternates the
    world field f = mean(R Q c) and Q = argmin sum |R^T f - Q c|^2 (Kabsch)."""
    ok = np.all(np.isfinite(R.reshape(len(R), -1)), axis=1)
    c, R = c[ok], R[ok]
    u = c / np.linalg.norm(c, axis=1, keepdims=True)
    Q = np.eye(3)
    for _ in range(20):
        w = np.einsum("nij,nj->ni", R, u @ Q.T)
        f = w.mean(axis=0)
        f /= np.linalg.norm(f)
        target = np.einsum("nji,j->ni", R, f)  # R^T f
        Q = nearest_rotation(target, u)
    w = np.einsum("nij,nj->ni", R, u @ Q.T)
    az = np.degrees(np.arctan2(w[:, 1], w[:, 0]))
    e = wrap180(az - math.degrees(math.atan2(f[1], f[0])))
    return float(np.sqrt(np.mean(e**2))), float(np.percentile(np.abs(e), 95))


def run_real(args: Tuple[Path, str, str, str, Sequence[Tuple[str, str, Dict]]]) -> List[Dict]:
    data, name, folder, file, methods = args
    X, R = load_real(data, name, folder, file)
    rows = []
    for label, method, opts in methods:
        cal, dt, err = _fit(X, method, opts)
        row = {"set": name, "n": len(X), "method": label, "time": dt, "error": err}
        if cal is not None:
            c = cal.apply(X)
            nrm = np.linalg.norm(c, axis=1)
            row["spread"] = float(np.std(nrm) / np.mean(nrm))
            row["verdict"] = cal.diagnostics.get("verdict", "")
            row["noise_frame"] = cal.diagnostics.get("noise_frame") or ""
            if R is not None:
                row["heading_rms"], row["heading_p95"] = heading_vs_reference(c, R)
        rows.append(row)
    raw = np.linalg.norm(X, axis=1)
    rows.append({"set": name, "n": len(X), "method": "raw", "spread": float(np.std(raw) / np.mean(raw)), "error": "", "time": 0.0})
    return rows


# ------------------------------------------------------------------ report


def med(v: Sequence[float]) -> float:
    return float(np.median(v)) if len(v) else float("nan")


def fmt(x: float, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if x == 0:
        return "0"
    if abs(x) >= 100:
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


@dataclass
class Summary:
    lines: List[str] = dc_field(default_factory=list)
    checks: List[Tuple[str, bool, str]] = dc_field(default_factory=list)


def rms_pool(rows: Sequence[Dict]) -> float:
    """RMS heading error over the test attitudes of all successful runs (each
    run's heading_rms is the RMS over the same attitude grid)."""
    v = [r["heading_rms"] ** 2 for r in rows if "heading_rms" in r]
    return math.sqrt(sum(v) / len(v)) if v else math.nan


def geo_mean(v: Sequence[float]) -> float:
    v = [x for x in v if math.isfinite(x) and x > 0]
    return math.exp(sum(math.log(x) for x in v) / len(v)) if v else math.nan


def ratio_ci(a: Dict[int, float], b: Dict[int, float], reps: int = 2000) -> Tuple[float, float]:
    """95 % paired bootstrap interval (over seeds) of rms(a) / rms(b), with
    a, b = {seed: run heading RMS} on the seeds where both succeeded."""
    seeds = sorted(set(a) & set(b))
    if len(seeds) < 2:
        return math.nan, math.nan
    x = np.array([a[k] for k in seeds]) ** 2
    y = np.array([b[k] for k in seeds]) ** 2
    rng = np.random.default_rng(12345)
    idx = rng.integers(0, len(seeds), size=(reps, len(seeds)))
    r = np.sqrt(x[idx].mean(axis=1) / y[idx].mean(axis=1))
    lo, hi = np.percentile(r, [2.5, 97.5])
    return float(lo), float(hi)


def summarise(syn: List[Dict], real: List[Dict], labels: Sequence[str], meta: str) -> Summary:
    S = Summary()
    out = S.lines
    cases = [c for c in CASES if any(r["case"] == c.name for r in syn)]
    out.append(meta)
    out.append("")

    def configs(rows: Sequence[Dict]) -> List[Tuple[float, int, List[Dict]]]:
        got = []
        for noise in sorted({r["noise"] for r in rows}):
            for n in sorted({r["n"] for r in rows}):
                cfg = [r for r in rows if r["noise"] == noise and r["n"] == n]
                if cfg:
                    got.append((noise, n, cfg))
        return got

    # Per configuration: the RMS heading error over attitudes and seeds.
    per_cfg: Dict[str, List[Dict[str, float]]] = {}
    for c in cases:
        rows = [r for r in syn if r["case"] == c.name]
        per_cfg[c.name] = [
            {m: rms_pool([r for r in cfg if r["method"] == m]) for m in labels} for _, _, cfg in configs(rows)
        ]
    out.append("### Synthetic data: per case")
    out.append("")
    out.append("`heading` is the case's RMS heading error: per configuration (noise, N) the RMS over the test")
    out.append("attitudes of all seeds, then the geometric mean over the configurations; `median` is the median")
    out.append("over all runs of a run's RMS (a failed run counts as infinite). `max`, `bias` = |b - b_true| / field")
    out.append("and `shape` = |G^T G - H|_F / |H|_F are medians over the successful runs; `fails` = runs without a")
    out.append("calibration (the core refused), left out of `heading`; `ms` = median wall time of one `magcal.fit`.")
    out.append("")
    out.append("| case (test tilt) | method | heading deg | median deg | max deg | bias | shape | fails | ms |")
    out.append("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    case_heading: Dict[str, Dict[str, float]] = {}
    for c in cases:
        rows = [r for r in syn if r["case"] == c.name]
        nrun = len({(r["noise"], r["n"], r["seed"]) for r in rows})
        gm = {m: geo_mean([v[m] for v in per_cfg[c.name]]) for m in labels}
        case_heading[c.name] = gm
        best = min(v for v in gm.values() if math.isfinite(v))
        for m in labels:
            rr = [r for r in rows if r["method"] == m]
            ok = [r for r in rr if "heading_rms" in r]
            name = f"**{m}**" if m == "auto" else m
            hs = fmt(gm[m])
            if math.isfinite(gm[m]) and gm[m] == best:
                hs = f"**{hs}**"
            out.append(
                f"| {c.name} (+-{c.test_tilt:.0f}) | {name} | {hs} | {fmt(med([r.get('heading_rms', math.inf) for r in rr]))} | "
                f"{fmt(med([r['heading_max'] for r in ok]))} | "
                f"{fmt(med([r['bias'] for r in ok]), 2)} | {fmt(med([r['shape'] for r in ok]), 2)} | "
                f"{len(rr) - len(ok)}/{nrun} | {fmt(1e3 * med([r['time'] for r in rr]), 2)} |"
            )
    out.append("")
    frames = []
    for c in cases:
        ar = [r for r in syn if r["case"] == c.name and r["method"] == "auto" and "heading_rms" in r]
        frames.append(f"{c.name} {sum(r.get('noise_frame') == 'field' for r in ar)}/{len(ar)}")
    out.append("auto chose the field-noise model (docs/methods.md, \"Noise frame\"; the data have sensor noise) in")
    out.append(", ".join(frames) + " runs.")
    out.append("")
    out.append("### Synthetic data: heading RMS (deg) per configuration")
    out.append("")
    out.append("RMS over the test attitudes of all seeds. `*`: some runs failed, RMS over the others; `-`: most")
    out.append("runs failed. `auto / best`: auto over the lowest of the other methods, with a 95 % paired")
    out.append("bootstrap interval over seeds; `median`: the same ratio of medians over seeds.")
    out.append("")
    out.append("| case | noise | N | " + " | ".join(labels) + " | auto / best | 95 % interval | median |")
    out.append("|---|---:|---:|" + "---:|" * len(labels) + "---:|---:|---:|")
    worst_ratio: Dict[str, float] = {}
    median_ok: Dict[str, Tuple[int, int]] = {}
    for c in cases:
        rows = [r for r in syn if r["case"] == c.name]
        for (noise, n, cfg), vals in zip(configs(rows), per_cfg[c.name]):
            others = {m: v for m, v in vals.items() if m != "auto" and math.isfinite(v)}
            bm = min(others, key=lambda m: others[m]) if others else None
            ratio = vals["auto"] / others[bm] if bm else math.nan
            worst_ratio[c.name] = max(worst_ratio.get(c.name, 0.0), ratio if math.isfinite(ratio) else math.inf)
            by_seed = {
                m: {r["seed"]: r["heading_rms"] for r in cfg if r["method"] == m and "heading_rms" in r} for m in labels
            }
            lo, hi = ratio_ci(by_seed["auto"], by_seed[bm]) if bm else (math.nan, math.nan)
            meds = {m: med([r.get("heading_rms", math.inf) for r in cfg if r["method"] == m]) for m in labels}
            mo = min(v for m, v in meds.items() if m != "auto")
            mratio = meds["auto"] / mo if mo > 0 else math.nan
            k, t = median_ok.get(c.name, (0, 0))
            median_ok[c.name] = (k + (mratio <= 1.02), t + 1)
            best = min([vals["auto"]] + list(others.values()))
            cells = []
            for m in labels:
                mr = [r for r in cfg if r["method"] == m]
                nfail = sum("heading_rms" not in r for r in mr)
                sv = "-" if nfail * 2 > len(mr) else fmt(vals[m]) + ("*" if nfail else "")
                if sv != "-" and vals[m] == best:
                    sv = f"**{sv}**"
                cells.append(sv)
            out.append(
                f"| {c.name} | {100 * noise:g} % | {n} | " + " | ".join(cells)
                + f" | {fmt(ratio, 3)} | {fmt(lo, 3)}-{fmt(hi, 3)} | {fmt(mratio, 3)} |"
            )
    for c in cases:
        gm = case_heading[c.name]
        bo = min(v for m, v in gm.items() if m != "auto" and math.isfinite(v))
        ratio = gm["auto"] / bo
        S.checks.append(
            (f"{c.name}: auto's heading error the lowest within 2 %", ratio <= 1.02,
             f"auto {fmt(gm['auto'])} deg, best other {fmt(bo)} deg (ratio {fmt(ratio, 3)})")
        )
        r = worst_ratio.get(c.name, math.nan)
        k, t = median_ok.get(c.name, (0, 0))
        S.checks.append(
            (f"{c.name}: ... in every configuration (noise, N)", r <= 1.02,
             f"worst auto / best {fmt(r, 3)}; with medians over seeds instead: {k}/{t} within 2 %")
        )
    # Scale-free GA vs paper GA on partial coverage.
    for c in cases:
        if not c.partial:
            continue
        vals = per_cfg[c.name]
        wins = sum(v["ga-scale-free"] < v["ga"] for v in vals)
        worst = max(v["ga-scale-free"] / v["ga"] for v in vals)
        a, p = case_heading[c.name]["ga-scale-free"], case_heading[c.name]["ga"]
        S.checks.append(
            (f"{c.name}: ga-scale-free's heading error below ga's", a < p, f"{fmt(a)} vs {fmt(p)} deg")
        )
        S.checks.append(
            (f"{c.name}: ... in every configuration", wins == len(vals),
             f"{wins}/{len(vals)} configurations, worst ratio {fmt(worst, 3)}")
        )
    if real:
        sets = list(dict.fromkeys(r["set"] for r in real))
        out.append("")
        out.append("### Real recordings: spread of the calibrated norm (std / mean, %)")
        out.append("")
        out.append("Each method calibrates the whole recording; `raw` is the spread of |raw|. `auto / best` is")
        out.append("auto's spread over the lowest of all methods (the target: <= 1.005). `auto noise`: the noise")
        out.append("model auto's likelihood comparison chose (`sensor` or `field`, docs/methods.md, \"Noise frame\").")
        out.append("")
        out.append("| set | N | raw | " + " | ".join(labels) + " | auto / best | auto verdict | auto noise |")
        out.append("|---|---:|---:|" + "---:|" * len(labels) + "---:|---|---|")
        for s in sets:
            rows = {r["method"]: r for r in real if r["set"] == s}
            vals = {m: 100 * rows[m]["spread"] if "spread" in rows.get(m, {}) else math.nan for m in labels}
            finite = [v for v in vals.values() if math.isfinite(v)]
            best = min(finite) if finite else math.nan
            ratio = vals.get("auto", math.nan) / best if best else math.nan
            cells = []
            for m in labels:
                t = fmt(vals[m]) if math.isfinite(vals[m]) else f"fail ({rows.get(m, {}).get('error', '')})"
                if math.isfinite(vals[m]) and vals[m] == best:
                    t = f"**{t}**"
                cells.append(t)
            verdict = rows.get("auto", {}).get("verdict", "")
            out.append(
                f"| {s} | {rows[labels[0]]['n']} | {fmt(100 * rows['raw']['spread'])} | "
                + " | ".join(cells)
                + f" | {fmt(ratio, 4)} | {verdict} | {rows.get('auto', {}).get('noise_frame', '')} |"
            )
            S.checks.append(
                (f"{s}: auto's calibrated-norm spread the lowest within 0.5 % (relative)", ratio <= 1.005,
                 f"auto {fmt(vals.get('auto', math.nan), 4)} %, best {fmt(best, 4)} %, ratio {fmt(ratio, 4)}")
            )
        ref_sets = [s for s in sets if any("heading_rms" in r for r in real if r["set"] == s)]
        if ref_sets:
            out.append("")
            out.append("### Real recordings: heading error against the reference orientation (deg, RMS / 95th percentile)")
            out.append("")
            out.append("| set | " + " | ".join(labels) + " |")
            out.append("|---|" + "---:|" * len(labels))
            for s in ref_sets:
                rows = {r["method"]: r for r in real if r["set"] == s}
                cells = []
                for m in labels:
                    r = rows.get(m, {})
                    cells.append(f"{fmt(r['heading_rms'])} / {fmt(r['heading_p95'])}" if "heading_rms" in r else "fail")
                out.append(f"| {s} | " + " | ".join(cells) + " |")
    out.append("")
    out.append("### Targets (issue 4, item 5)")
    out.append("")
    out.append("| target | met | measured |")
    out.append("|---|---|---|")
    for name, ok, what in S.checks:
        out.append(f"| {name} | {'yes' if ok else '**no**'} | {what} |")
    return S


def plots(syn: List[Dict], real: List[Dict], labels: Sequence[str], outdir: Path) -> List[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    cases = [c for c in CASES if any(r["case"] == c.name for r in syn)]
    if cases:
        fig, axes = plt.subplots(1, len(cases), figsize=(3.2 * len(cases), 3.6), sharey=True)
        axes = np.atleast_1d(axes)
        for ax, c in zip(axes, cases):
            rows = [r for r in syn if r["case"] == c.name]
            data = [[r.get("heading_rms", np.inf) for r in rows if r["method"] == m] for m in labels]
            data = [np.clip(np.asarray(d, dtype=float), 1e-3, 1e3) for d in data]
            ax.boxplot(data, whis=(5, 95), showfliers=False)
            ax.set_yscale("log")
            ax.set_xticks(range(1, len(labels) + 1))
            ax.set_xticklabels(labels, rotation=70, fontsize=7)
            ax.set_title(f"{c.title}\n(test tilt +-{c.test_tilt:.0f} deg)", fontsize=8)
            ax.grid(True, axis="y", alpha=0.3)
        axes[0].set_ylabel("heading RMS error (deg); fails at 1e3")
        fig.suptitle("magcal: heading error per method (all noise levels, N, seeds; box 25-75 %, whiskers 5-95 %)", fontsize=9)
        fig.tight_layout()
        p = outdir / "accuracy_heading.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
        # auto vs N per case at 1 % noise.
        fig, axes = plt.subplots(1, len(cases), figsize=(3.2 * len(cases), 3.2), sharey=True)
        axes = np.atleast_1d(axes)
        for ax, c in zip(axes, cases):
            rows = [r for r in syn if r["case"] == c.name]
            noises = sorted({r["noise"] for r in rows})
            nz = 0.01 if 0.01 in noises else noises[len(noises) // 2]
            ns = sorted({r["n"] for r in rows})
            for m in labels:
                if m in ("minmax", "sphere"):
                    continue
                y = [rms_pool([r for r in rows if r["method"] == m and r["n"] == n and r["noise"] == nz]) for n in ns]
                ax.plot(ns, np.clip(y, 1e-3, 1e3), marker="o", lw=2.5 if m == "auto" else 1, label=m)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(f"{c.title}, {100 * nz:g} % noise", fontsize=8)
            ax.set_xlabel("N")
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel("heading RMS (deg) over attitudes and seeds")
        axes[-1].legend(fontsize=6)
        fig.tight_layout()
        p = outdir / "accuracy_vs_n.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    if real:
        sets = list(dict.fromkeys(r["set"] for r in real))
        fig, ax = plt.subplots(figsize=(10, 3.6))
        width = 0.8 / len(labels)
        for i, m in enumerate(labels):
            y = []
            for s in sets:
                r = next((r for r in real if r["set"] == s and r["method"] == m), {})
                y.append(100 * r["spread"] if "spread" in r else np.nan)
            ax.bar(np.arange(len(sets)) + (i - len(labels) / 2 + 0.5) * width, y, width, label=m)
        ax.set_yscale("log")
        ax.set_xticks(range(len(sets)))
        ax.set_xticklabels(sets, rotation=30, fontsize=7, ha="right")
        ax.set_ylabel("calibrated norm std / mean (%)")
        ax.set_title("magcal: spread of the calibrated norm on real recordings", fontsize=9)
        ax.legend(fontsize=6, ncol=4)
        ax.grid(True, axis="y", alpha=0.3)
        fig.tight_layout()
        p = outdir / "accuracy_real.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written


def replace_section(path: Path, body: str, title: str = "## Accuracy") -> None:
    text = path.read_text() if path.exists() else ""
    lines = text.splitlines()
    start = next((i for i, l in enumerate(lines) if l.strip() == title), None)
    if start is None:
        new = text.rstrip("\n") + "\n\n" + title + "\n\n" + body.rstrip("\n") + "\n"
    else:
        end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
        head = "\n".join(lines[:start])
        tail = "\n".join(lines[end:])
        new = head.rstrip("\n") + "\n\n" + title + "\n\n" + body.rstrip("\n") + "\n" + ("\n" + tail + "\n" if tail else "")
    path.write_text(new)


#: Markers between which --markdown writes the generated tables inside the
#: Accuracy section; prose outside them is kept.
BEGIN, END = "<!-- accuracy.py: begin -->", "<!-- accuracy.py: end -->"


def write_markdown(path: Path, body: str) -> None:
    text = path.read_text() if path.exists() else ""
    if BEGIN in text and END in text:
        a, rest = text.split(BEGIN, 1)
        _, b = rest.split(END, 1)
        path.write_text(a + BEGIN + "\n" + body.rstrip("\n") + "\n" + END + b)
    else:
        replace_section(path, BEGIN + "\n" + body.rstrip("\n") + "\n" + END)


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: one seed, N = 200, 1 %% noise, two real sets")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per configuration (default 100, quick 1)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--cases", default=None, help="comma-separated subset of " + ",".join(c.name for c in CASES))
    ap.add_argument("--data", default=None, help="the shared data folder (default: found next to the repository)")
    ap.add_argument("--no-real", action="store_true", help="skip the real recordings")
    ap.add_argument("--markdown", default=None, help="write the tables into this file's '## Accuracy' section")
    ap.add_argument("--plots", default=None, help="write PNG plots into this folder")
    ap.add_argument("--csv", default=None, help="write every synthetic run as CSV")
    a = ap.parse_args(argv)

    import magcal

    seeds = a.seeds if a.seeds is not None else (1 if a.quick else 100)
    noises = (0.01,) if a.quick else (0.005, 0.01, 0.02)
    sizes = (200,) if a.quick else (200, 1000, 5000)
    cases = CASES
    if a.cases:
        want = a.cases.split(",")
        cases = tuple(c for c in CASES if c.name in want)
    methods = QUICK_METHODS if a.quick else METHODS
    labels = [m[0] for m in methods]
    jobs = [(c, nz, n, 1000 + s, methods) for c in cases for nz in noises for n in sizes for s in range(seeds)]
    syn: List[Dict] = []
    real: List[Dict] = []
    data = None if a.no_real else find_data(a.data)
    real_jobs = []
    if data is not None:
        for name, folder, file in REAL_SETS:
            if a.quick and name not in QUICK_REAL:
                continue
            if (data / folder / file).is_file():
                real_jobs.append((data, name, folder, file, methods))
    elif not a.no_real:
        print("shared data folder not found (use --data or MAGCAL_SHARED_DATA): real recordings skipped", file=sys.stderr)
    if a.jobs > 1:
        with ProcessPoolExecutor(max_workers=a.jobs) as ex:
            fr = [ex.submit(run_real, j) for j in real_jobs]
            for rows in ex.map(run_config, jobs, chunksize=4):
                syn.extend(rows)
            for f in fr:
                real.extend(f.result())
    else:
        for j in jobs:
            syn.extend(run_config(j))
        for j in real_jobs:
            real.extend(run_real(j))
    meta = (
        f"Generated by `python bench/accuracy.py{' --quick' if a.quick else ''}` (magcal {magcal.__version__}, "
        f"{len(jobs) // max(seeds, 1)} synthetic configurations x {seeds} seed(s) x {len(labels)} methods, "
        f"{len(real_jobs)} real sets; Python {platform.python_version()})."
    )
    S = summarise(syn, real, labels, meta)
    text = "\n".join(S.lines)
    print(text)
    if a.csv:
        keys = ["case", "noise", "n", "seed", "method", "heading_rms", "heading_max", "bias", "shape", "time", "error", "verdict", "noise_frame"]
        with open(a.csv, "w") as f:
            f.write(",".join(keys) + "\n")
            for r in syn:
                f.write(",".join(str(r.get(k, "")) for k in keys) + "\n")
    if a.markdown:
        write_markdown(Path(a.markdown), text)
    if a.plots:
        for p in plots(syn, real, labels, Path(a.plots)):
            print(f"wrote {p}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
