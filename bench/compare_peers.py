#!/usr/bin/env python3
"""magcal against the ways Python users calibrate a magnetometer today.

Run after ``pip install '.[plot]'`` (SciPy is needed for the peers)::

    python bench/compare_peers.py            # a few minutes on 2 cores
    python bench/compare_peers.py --quick    # seconds: the smallest configuration

On the same data in the same run it fits, times and scores:

- magcal: ``magcal.fit`` with the paper's GA (Table 1 preset, 240 000 plane
  evaluations), the fast GA preset, one fixed plane, Li-Griffiths and auto;
- (a) "scipy-eigh plane": the paper's plane-constrained fit (Eq. 21) on one
  plane, written here from docs/math.md with NumPy and SciPy's generalized
  symmetric eigen solver ``scipy.linalg.eigh(M, S)`` (M the constraint
  matrix, S = J^T J); its time per plane evaluation, extrapolated to the
  paper's 240 000 evaluations, is what a SciPy GA of the paper would cost;
- (b) "numpy Li-Griffiths": Li & Griffiths (2004), constraint 4J - I^2 = 1,
  with ``numpy.linalg.eig``;
- (c) "scipy least_squares": a geometric fit of ``|G (x - b)| = 1`` over b
  and an upper-triangular G with ``scipy.optimize.least_squares``;
- (d) "scipy DE planes": ``scipy.optimize.differential_evolution`` searching
  the plane normal with (a)'s fitness, on a capped budget (printed).

A second set of synthetic data sets covers only a cap of field directions
(partial coverage, ``--cap``), scored the same way but not timed.

Data: a synthetic tumble with known truth (symmetric soft-iron K, offset,
noise), scored by the bias error, the shape error of H = G^T G and the RMS
heading error on a separate tilted test set; and the bundled real recording
wagonwheel.csv, scored by the spread of the calibrated norm. The table is
printed as markdown and plotted to docs/peer_comparison.png.

The SciPy code below is written from the mathematics (docs/math.md,
Li & Griffiths 2004), not from magcal's C++.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

import magcal

try:
    import scipy
    import scipy.linalg
    import scipy.optimize
except ImportError:  # pragma: no cover - reported, not hidden
    scipy = None

PAPER_EVALUATIONS = 400 * 600  # Table 1: generations x population
ROOT = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------- data


@dataclass
class Truth:
    K: np.ndarray  # raw = K m + b + w, |m| = 1
    b: np.ndarray
    radius: float  # mean semi-axis, raw units
    noise: float  # std of w, raw units

    @property
    def H(self) -> np.ndarray:
        Ki = np.linalg.inv(self.K)
        return Ki.T @ Ki


def rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def make_truth(rng: np.random.Generator, scale: float = 300.0, noise: float = 0.01) -> Truth:
    """Symmetric K = R diag(s) R^T (soft iron, no rotation of the frame), so
    that the symmetric square root of H is exactly K^-1 and headings can be
    compared without the unobservable rotation (docs/heading.md)."""
    R = rotation(rng)
    s = np.array([1.15, 0.95, 0.85])
    K = scale * R @ np.diag(s) @ R.T
    b = scale * np.array([0.4, -0.25, 0.3])
    return Truth(K=K, b=b, radius=scale * float(np.mean(s)), noise=noise * scale)


def tumble(rng: np.random.Generator, truth: Truth, n: int, cap_deg: float = 180.0) -> np.ndarray:
    """n samples with field directions uniform on the sphere, or on the cap
    within cap_deg of +z (partial coverage)."""
    m = unit_vectors(rng, n)
    if cap_deg < 180.0:
        cos_cap = np.cos(np.radians(cap_deg))
        while np.any(m[:, 2] < cos_cap):
            bad = m[:, 2] < cos_cap
            m[bad] = unit_vectors(rng, int(bad.sum()))
    return m @ truth.K.T + truth.b + truth.noise * rng.normal(size=(n, 3))


def rot_zyx(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Body-to-NED rotations C_nb = Rz(yaw) Ry(pitch) Rx(roll), shape (n, 3, 3)."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    C = np.empty((len(yaw), 3, 3))
    C[:, 0] = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=1)
    C[:, 1] = np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=1)
    C[:, 2] = np.stack([-sp, cp * sr, cp * cr], axis=1)
    return C


def tilted_test_set(rng: np.random.Generator, truth: Truth, n: int, tilt_deg: float = 30.0,
                    inclination_deg: float = 60.0):
    """Raw samples, accelerometer (specific force) and true heading in
    degrees for n random attitudes: heading uniform, roll and pitch uniform in
    +-tilt_deg; unit field with the given inclination."""
    yaw = rng.uniform(0, 2 * np.pi, n)
    pitch = np.radians(rng.uniform(-tilt_deg, tilt_deg, n))
    roll = np.radians(rng.uniform(-tilt_deg, tilt_deg, n))
    C = rot_zyx(yaw, pitch, roll)
    inc = np.radians(inclination_deg)
    f_ned = np.array([np.cos(inc), 0.0, np.sin(inc)])
    m_body = np.einsum("nji,j->ni", C, f_ned)  # C^T f
    accel = np.einsum("nji,j->ni", C, np.array([0.0, 0.0, -1.0]))
    raw = m_body @ truth.K.T + truth.b + truth.noise * rng.normal(size=(n, 3))
    return raw, accel, np.degrees(yaw) % 360.0, m_body


def load_wagonwheel() -> np.ndarray:
    path = Path(magcal.__file__).parent / "data" / "wagonwheel.csv"
    return np.loadtxt(path, delimiter=",", skiprows=1)


# ----------------------------------------------------------- scoring


def sym_sqrt(H: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh((H + H.T) / 2)
    return (V * np.sqrt(np.maximum(w, 0))) @ V.T


@dataclass
class Cal:
    G: np.ndarray
    b: np.ndarray

    @property
    def H(self) -> np.ndarray:
        return self.G.T @ self.G

    def apply(self, x: np.ndarray) -> np.ndarray:
        return (x - self.b) @ self.G.T


def heading_rms(cal: Cal, test) -> float:
    raw, accel, true_heading, _ = test
    # Symmetric square root of H: the calibration without an extra rotation;
    # it equals K^-1 for the symmetric truth K.
    mag = (raw - cal.b) @ sym_sqrt(cal.H).T
    h = magcal.heading(mag, accel)
    d = (h - true_heading + 180.0) % 360.0 - 180.0
    return float(np.sqrt(np.mean(d**2)))


def norm_spread(cal: Cal, x: np.ndarray) -> float:
    r = np.linalg.norm(cal.apply(x), axis=1)
    return float(np.std(r) / np.mean(r))


# ------------------------------------------- quadric algebra (docs/math.md)


def design(xc: np.ndarray) -> np.ndarray:
    """Rows m(x) = (x^2, y^2, z^2, xy, yz, xz, x, y, z, 1) (Eq. 16)."""
    x, y, z = xc.T
    return np.column_stack([x * x, y * y, z * z, x * y, y * z, x * z, x, y, z, np.ones_like(x)])


def condition(x: np.ndarray) -> Tuple[np.ndarray, np.ndarray, float]:
    """x_c = (x - c) / s with c the mean and s the RMS distance from it."""
    c = x.mean(axis=0)
    s = float(np.sqrt(np.mean(np.sum((x - c) ** 2, axis=1))))
    return (x - c) / s, c, s


def quadric_to_cal(k: np.ndarray, c: np.ndarray, s: float) -> Optional[Cal]:
    """k = (a, b, c, d, e, f, h, i, j, l) in conditioned coordinates -> G, b in
    raw units with |G (x - b)| = 1 on the surface; None if not an ellipsoid."""
    k = np.asarray(k, dtype=float)
    H = np.array([[k[0], k[3] / 2, k[5] / 2], [k[3] / 2, k[1], k[4] / 2], [k[5] / 2, k[4] / 2, k[2]]])
    if np.trace(H) < 0:
        H, k = -H, -k
    g = k[6:9]
    try:
        bc = -0.5 * np.linalg.solve(H, g)
    except np.linalg.LinAlgError:
        return None
    r2 = float(bc @ H @ bc - k[9])
    if not (r2 > 0) or np.min(np.linalg.eigvalsh(H)) <= 0:
        return None
    Gc = np.linalg.cholesky(H / r2).T  # upper triangular
    return Cal(G=Gc / s, b=c + s * bc)


def constraint_matrix(n: np.ndarray) -> np.ndarray:
    """M of Eq. 13 for the plane with normal n = (a, b, g) (Eq. 18), for the
    branch of Eq. 20 (largest |component| eliminated; ties prefer z, then y).

    The section conic's quadratic part along in-plane directions u1, u2 is
    A = u1^T H u1, B = u2^T H u2, C = 2 u1^T H u2, each linear in
    (a, b, c, d, e, f); k^T M k = 4AB - C^2 (Eq. 11)."""
    ax = np.abs(n)
    if ax[2] >= ax[0] and ax[2] >= ax[1]:
        p, q = -n[0] / n[2], -n[1] / n[2]
        u1, u2 = np.array([1.0, 0.0, p]), np.array([0.0, 1.0, q])
    elif ax[1] >= ax[0]:
        p, q = -n[0] / n[1], -n[2] / n[1]  # y = p x + q z
        u1, u2 = np.array([1.0, p, 0.0]), np.array([0.0, q, 1.0])
    else:
        p, q = -n[1] / n[0], -n[2] / n[0]  # x = p y + q z
        u1, u2 = np.array([p, 1.0, 0.0]), np.array([q, 0.0, 1.0])

    def row(u, v):  # coefficients of u^T H v in (a, b, c, d, e, f)
        return np.array([u[0] * v[0], u[1] * v[1], u[2] * v[2], (u[0] * v[1] + u[1] * v[0]) / 2,
                         (u[1] * v[2] + u[2] * v[1]) / 2, (u[0] * v[2] + u[2] * v[0]) / 2])

    T = np.vstack([row(u1, u1), row(u2, u2), 2 * row(u1, u2)])
    D = np.array([[0.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    M = np.zeros((10, 10))
    M[:6, :6] = T.T @ D @ T
    return M


class ScipyPlaneFit:
    """(a): Eq. 21 on one plane, S k = lambda M k, with scipy.linalg.eigh(M, S)."""

    def __init__(self, x: np.ndarray):
        self.xc, self.c, self.s = condition(x)
        J = design(self.xc)
        self.S = J.T @ J
        self.N = len(x)

    def solve(self, n) -> Tuple[float, Optional[np.ndarray]]:
        """(lambda in conditioned units, k) or (nan, None)."""
        n = np.asarray(n, dtype=float)
        if not np.all(np.isfinite(n)) or np.max(np.abs(n)) < 1e-12:
            return float("nan"), None
        M = constraint_matrix(n)
        mu, V = scipy.linalg.eigh(M, self.S)  # M v = mu S v, v^T S v = 1
        if not mu[-1] > 0:
            return float("nan"), None
        k = V[:, -1] / np.sqrt(mu[-1])  # k^T M k = 1
        return 1.0 / mu[-1], k

    def lambda_input_units(self, n) -> float:
        return self.solve(n)[0] * self.s**4

    def fitness(self, n) -> float:
        """The paper's fitness as docs/math.md reads Eq. 22-23: N / lambda
        (rho = 1 here), -500 when the solution is not a real ellipsoid."""
        lam, k = self.solve(n)
        if k is None or quadric_to_cal(k, self.c, self.s) is None:
            return -500.0
        return self.N / lam

    def calibration(self, n) -> Optional[Cal]:
        lam, k = self.solve(n)
        return None if k is None else quadric_to_cal(k, self.c, self.s)


def li_griffiths_numpy(x: np.ndarray) -> Optional[Cal]:
    """(b): Li & Griffiths (2004): quadric a x^2 + b y^2 + c z^2 + 2f yz + 2g xz
    + 2h xy + 2p x + 2q y + 2r z + d = 0 under 4J - I^2 = 1 (I = a + b + c,
    J = ab + bc + ca - f^2 - g^2 - h^2), on conditioned samples."""
    xc, c, s = condition(x)
    X, Y, Z = xc.T
    D = np.vstack([X * X, Y * Y, Z * Z, 2 * Y * Z, 2 * X * Z, 2 * X * Y, 2 * X, 2 * Y, 2 * Z, np.ones_like(X)])
    S = D @ D.T
    S11, S12, S22 = S[:6, :6], S[:6, 6:], S[6:, 6:]
    C1 = np.zeros((6, 6))
    C1[:3, :3] = np.array([[-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]])
    C1[3:, 3:] = -4.0 * np.eye(3)
    Sr = S11 - S12 @ np.linalg.solve(S22, S12.T)
    w, V = np.linalg.eig(np.linalg.solve(C1, Sr))
    w = np.real(w)
    if not np.any(w > 0):
        return None
    v1 = np.real(V[:, int(np.argmax(w))])
    v2 = -np.linalg.solve(S22, S12.T @ v1)
    a, b, cc, f, g, h = v1
    p, q, r, d = v2
    k = np.array([a, b, cc, 2 * h, 2 * f, 2 * g, 2 * p, 2 * q, 2 * r, d])  # -> (a..f, h, i, j, l)
    return quadric_to_cal(k, c, s)


def least_squares_geometric(x: np.ndarray) -> Tuple[Optional[Cal], int, int]:
    """(c): minimise sum (|G (x - b)| - 1)^2 over b and upper-triangular G,
    started from the centroid and the RMS radius (finite-difference Jacobian,
    the default of scipy.optimize.least_squares)."""
    iu = np.triu_indices(3)
    c = x.mean(axis=0)
    r = float(np.sqrt(np.mean(np.sum((x - c) ** 2, axis=1))))
    p0 = np.concatenate([c, (np.eye(3) / r)[iu]])

    def unpack(p):
        G = np.zeros((3, 3))
        G[iu] = p[3:]
        return G, p[:3]

    def resid(p):
        G, b = unpack(p)
        return np.linalg.norm((x - b) @ G.T, axis=1) - 1.0

    res = scipy.optimize.least_squares(resid, p0)
    G, b = unpack(res.x)
    if np.linalg.det(G) < 0:  # sign of a row is free; keep a positive diagonal
        G = np.diag(np.sign(np.diag(G))) @ G
    return Cal(G=G, b=b), int(res.nfev), int(res.njev)


def de_plane_search(fit: ScipyPlaneFit, maxiter: int, popsize: int, seed: int):
    """(d): differential evolution over the Eq. 18 box [-1, 1]^3 of normals,
    maximising (a)'s fitness; no polishing, budget capped by maxiter."""
    res = scipy.optimize.differential_evolution(
        lambda n: -fit.fitness(n), bounds=[(-1.0, 1.0)] * 3, maxiter=maxiter, popsize=popsize,
        seed=seed, polish=False, tol=0.0, init="latinhypercube")
    return fit.calibration(res.x), int(res.nfev), res.x / np.linalg.norm(res.x)


# ----------------------------------------------------------------- runs


@dataclass
class Method:
    name: str
    kind: str  # "magcal" or "peer"
    run: Callable[[np.ndarray], Tuple[Optional[Cal], Dict[str, float]]]
    timed_once: bool = False  # slow searches: one run per data set


@dataclass
class Row:
    name: str
    kind: str
    seconds: List[float] = field(default_factory=list)
    bias: List[float] = field(default_factory=list)  # |b - b_true| / radius, %
    shape: List[float] = field(default_factory=list)  # ||H - H_true|| / ||H_true||, %
    heading: List[float] = field(default_factory=list)  # RMS degrees, noise-free test set
    heading_noisy: List[float] = field(default_factory=list)  # RMS degrees, noisy test set
    failures: int = 0
    seconds_real: float = float("nan")
    spread_real: float = float("nan")  # std/mean of |calibrated|, real data, %
    info: Dict[str, float] = field(default_factory=dict)


def timed(f: Callable, repeats: int):
    """(result of the last call, median seconds)."""
    ts = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t0)
    return out, statistics.median(ts)


def magcal_cal(c: magcal.Calibration) -> Cal:
    F = float(c.field)  # magcal.fit calibrates to field 1 unless asked otherwise
    return Cal(G=np.asarray(c.G) / F, b=np.asarray(c.b))


def fmt(v: float, digits: int = 3) -> str:
    if v != v:
        return "-"
    if v == 0:
        return "0"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    return f"{v:.{digits}g}"


def fmt_time(s: float) -> str:
    if s != s:
        return "-"
    if s >= 1:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.3g} ms"
    return f"{s * 1e6:.3g} us"


def load() -> str:
    try:
        return "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:  # pragma: no cover
        return "load average unavailable"


def mean(v: List[float]) -> float:
    return float(np.mean(v)) if v else float("nan")


def median(v: List[float]) -> float:
    return float(np.median(v)) if v else float("nan")


def methods(de_maxiter: int, de_popsize: int, seed: int) -> List[Method]:
    def mc(method: str, **opts):
        # The fit alone, like the peers, which do not judge theirs: magcal's
        # default diagnostics (verdict, predicted heading error) cost ~12 ms
        # more per fit (docs/benchmarks.md, "End-to-end fits").
        opts.setdefault("diagnose", False)

        def run(x):
            c = magcal.fit(x, method, **opts)
            return magcal_cal(c), {"evaluations": float(c.diagnostics.get("ga_evaluations", 0))}
        return run

    def plane_a(x):
        return ScipyPlaneFit(x).calibration(np.array([0.0, 0.0, 1.0])), {}

    def lg(x):
        return li_griffiths_numpy(x), {}

    def ls(x):
        cal, nfev, njev = least_squares_geometric(x)
        return cal, {"nfev": float(nfev), "njev": float(njev)}

    def de(x):
        cal, nfev, best = de_plane_search(ScipyPlaneFit(x), de_maxiter, de_popsize, seed)
        return cal, {"evaluations": float(nfev), "diagonal": float(np.max(np.abs(best)) < 0.58)}

    return [
        Method("magcal ga (paper preset)", "magcal", mc("ga", ga=magcal.GaSettings.paper())),
        Method("magcal ga (fast preset)", "magcal", mc("ga", ga=magcal.GaSettings.fast())),
        Method("magcal plane (z)", "magcal", mc("plane")),
        Method("magcal li-griffiths", "magcal", mc("li-griffiths")),
        Method("magcal auto", "magcal", mc("auto")),
        Method("(a) scipy eigh, plane z", "peer", plane_a),
        Method("(b) numpy Li-Griffiths", "peer", lg),
        Method("(c) scipy least_squares", "peer", ls),
        Method("(d) scipy DE over planes", "peer", de, timed_once=True),
    ]


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smallest configuration (seconds), for the test")
    ap.add_argument("--samples", type=int, default=None, help="synthetic tumble size (default 1000, quick 300)")
    ap.add_argument("--datasets", type=int, default=None, help="synthetic data sets (default 8, quick 1)")
    ap.add_argument("--de-maxiter", type=int, default=None, help="DE generations (default 100, quick 2)")
    ap.add_argument("--de-popsize", type=int, default=15, help="DE population multiplier (x 3 dimensions)")
    ap.add_argument("--repeats", type=int, default=None, help="timing repeats (median; default 3, quick 1)")
    ap.add_argument("--plot", default=str(ROOT / "docs" / "peer_comparison.png"),
                    help="PNG to write ('' for none)")
    ap.add_argument("--cap", type=float, default=90.0,
                    help="partial-coverage scenario: half-angle in degrees of the cap of field directions "
                         "(180: skip it)")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    if scipy is None:
        print("compare_peers.py needs SciPy: pip install scipy", file=sys.stderr)
        return 2
    quick = args.quick
    n = args.samples or (300 if quick else 1000)
    n_sets = args.datasets or (1 if quick else 8)
    de_maxiter = args.de_maxiter if args.de_maxiter is not None else (2 if quick else 100)
    repeats = args.repeats or (1 if quick else 3)
    n_test = 200 if quick else 2000
    n_planes_timing = 20 if quick else 300

    real = load_wagonwheel()
    load_start = load()
    print(f"# Peer comparison: magcal {magcal.__version__}, NumPy {np.__version__}, SciPy {scipy.__version__}\n")
    print(f"- synthetic: {n_sets} data set(s) of {n} samples, full tumble, symmetric soft iron (scales "
          f"1.15/0.95/0.85 in a random frame), offset, field radius ~295 counts, noise 1 % of the radius; "
          f"scores are means over the data sets, times medians")
    print(f"- heading: {n_test} attitudes per data set, heading uniform, roll and pitch uniform in +-30 deg, "
          f"inclination 60 deg, noise-free raw samples (so the error is the calibration's alone)")
    print(f"- real: wagonwheel.csv ({len(real)} samples), calibrated-norm spread std/mean on the fitted samples")
    print(f"- {load_start} at start; {repeats} timing repeat(s) per fit (median)\n")

    ms = methods(de_maxiter, args.de_popsize, args.seed)
    rows = [Row(m.name, m.kind) for m in ms]
    rows_cap = [Row(m.name, m.kind) for m in ms]
    h_truth_noisy = []
    per_eval_a: List[float] = []
    lam_agree = 0.0
    for d in range(n_sets):
        rng = np.random.default_rng([args.seed, d])
        truth = make_truth(rng)
        x = tumble(rng, truth, n)
        raw, accel, true_heading, m_body = tilted_test_set(rng, truth, n_test)
        exact = (m_body @ truth.K.T + truth.b, accel, true_heading, m_body)
        noisy = (raw, accel, true_heading, m_body)
        truth_cal = Cal(G=np.linalg.inv(truth.K), b=truth.b)
        assert heading_rms(truth_cal, exact) < 1e-6, "heading convention mismatch"
        h_truth_noisy.append(heading_rms(truth_cal, noisy))
        for m, row in zip(ms, rows):
            (cal, info), t = timed(lambda: m.run(x), 1 if m.timed_once else repeats)
            row.seconds.append(t)
            for key, v in info.items():
                row.info[key] = row.info.get(key, 0.0) + v / n_sets
            if cal is None:
                row.failures += 1
                continue
            row.bias.append(100 * float(np.linalg.norm(cal.b - truth.b)) / truth.radius)
            row.shape.append(100 * float(np.linalg.norm(cal.H - truth.H) / np.linalg.norm(truth.H)))
            row.heading.append(heading_rms(cal, exact))
            row.heading_noisy.append(heading_rms(cal, noisy))
        # (a)'s cost per plane evaluation (the fitness of Eq. 22-23 with the
        # ellipsoid test), and a cross-check of its lambda against magcal's.
        fit = ScipyPlaneFit(x)
        normals = unit_vectors(np.random.default_rng([11, d]), n_planes_timing)
        t0 = time.perf_counter()
        for v in normals:
            fit.fitness(v)
        per_eval_a.append((time.perf_counter() - t0) / len(normals))
        lam_scipy = np.array([fit.lambda_input_units(v) for v in normals])
        lam_magcal = magcal.plane_lambda(x, normals)
        lam_agree = max(lam_agree, float(np.max(np.abs(lam_scipy - lam_magcal) / lam_magcal)))

    # Partial coverage: the same fits on samples whose field directions lie
    # within args.cap degrees of +z (scores only; the heading test set is
    # still the full tilted one).
    for d in range(n_sets if args.cap < 180 else 0):
        rng = np.random.default_rng([args.seed, 1000 + d])
        truth = make_truth(rng)
        x = tumble(rng, truth, n, cap_deg=args.cap)
        raw, accel, true_heading, m_body = tilted_test_set(rng, truth, n_test)
        exact = (m_body @ truth.K.T + truth.b, accel, true_heading, m_body)
        for m, row in zip(ms, rows_cap):
            try:
                cal, _ = m.run(x)
            except magcal.CalibrationError:
                cal = None
            if cal is None:
                row.failures += 1
                continue
            row.bias.append(100 * float(np.linalg.norm(cal.b - truth.b)) / truth.radius)
            row.shape.append(100 * float(np.linalg.norm(cal.H - truth.H) / np.linalg.norm(truth.H)))
            row.heading.append(heading_rms(cal, exact))

    for m, row in zip(ms, rows):
        (cal, info), row.seconds_real = timed(lambda: m.run(real), 1 if m.timed_once else repeats)
        if cal is not None:
            row.spread_real = 100 * norm_spread(cal, real)
        if m.name.startswith("(c)"):
            row.info["nfev_real"], row.info["njev_real"] = info["nfev"], info["njev"]

    x = tumble(np.random.default_rng(3), make_truth(np.random.default_rng(3)), n)
    big = unit_vectors(np.random.default_rng(12), 100_000)
    _, t_magcal = timed(lambda: magcal.plane_lambda(x, big), max(repeats, 3))
    per_eval_magcal = t_magcal / len(big)
    load_end = load()

    print("| method | time, synthetic | bias error (% of radius) | shape error of H (%) "
          "| heading RMS error (deg) | time, real | norm spread, real (%) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        fail = f" ({r.failures} failed)" if r.failures else ""
        print(f"| {r.name} | {fmt_time(median(r.seconds))} | {fmt(mean(r.bias))}{fail} | {fmt(mean(r.shape))} "
              f"| {fmt(mean(r.heading))} | {fmt_time(r.seconds_real)} | {fmt(r.spread_real)} |")
    print()
    if args.cap < 180:
        print(f"Partial coverage: field directions within {args.cap:g} deg of +z (same sizes, "
              f"{n_sets} other data sets; no timing):\n")
        print("| method | bias error (% of radius) | shape error of H (%) | heading RMS error (deg) |")
        print("|---|---|---|---|")
        for r in rows_cap:
            fail = f" ({r.failures} of {n_sets} failed)" if r.failures else ""
            print(f"| {r.name} | {fmt(mean(r.bias))}{fail} | {fmt(mean(r.shape))} | {fmt(mean(r.heading))} |")
        print()
    ga = rows_by(rows, "magcal ga (paper")
    fast = rows_by(rows, "magcal ga (fast")
    de = rows_by(rows, "(d)")
    ls = rows_by(rows, "(c)")
    pe = median(per_eval_a)
    print(f"- magcal ga: {ga.info['evaluations']:,.0f} (paper preset) and {fast.info['evaluations']:,.0f} "
          f"(fast preset) plane evaluations per fit")
    print(f"- (a) SciPy: {pe * 1e6:.0f} us per plane evaluation (eigh of the 10x10 pencil plus the ellipsoid "
          f"test) -> {pe * PAPER_EVALUATIONS:.0f} s for the paper's {PAPER_EVALUATIONS:,} evaluations; "
          f"magcal.plane_lambda: {per_eval_magcal * 1e9:.0f} ns per plane (100 000 per call) -> "
          f"{per_eval_magcal * PAPER_EVALUATIONS * 1e3:.1f} ms; ratio {pe / per_eval_magcal:,.0f}x")
    de_per = median(de.seconds) / de.info["evaluations"]
    print(f"- (d) DE budget capped at maxiter {de_maxiter}, popsize {args.de_popsize} x 3: "
          f"{de.info['evaluations']:,.0f} evaluations per fit, {de_per * 1e6:.0f} us each -> "
          f"{de_per * PAPER_EVALUATIONS:.0f} s extrapolated to {PAPER_EVALUATIONS:,}; "
          f"it ended on a diagonal plane (|n_i| = 1/sqrt 3) in {de.info['diagonal'] * n_sets:.0f} of {n_sets} "
          f"data sets")
    print(f"- (c) least_squares (trf, 2-point Jacobian): {ls.info['nfev']:.1f} residual and {ls.info['njev']:.1f} "
          f"Jacobian evaluations per synthetic fit, {ls.info['nfev_real']:.0f} and {ls.info['njev_real']:.0f} "
          f"on the real data")
    print(f"- heading with 1 % noise on the test samples as well: true calibration {mean(h_truth_noisy):.3f} deg, "
          f"methods {min(mean(r.heading_noisy) for r in rows):.3f}-{max(mean(r.heading_noisy) for r in rows):.3f} deg")
    print("- headings use the symmetric square root of each H (no frame rotation; the truth K is symmetric)")
    print(f"- cross-check: lambda of (a) vs magcal.plane_lambda on {n_planes_timing} random planes per data set: "
          f"max relative difference {lam_agree:.1e}")
    print(f"- {load_end} at end")
    if lam_agree > 1e-6:
        print("WARNING: SciPy and magcal lambda disagree", file=sys.stderr)
        return 1

    if args.plot:
        plot(rows, rows_cap if args.cap < 180 else None, args.cap, args.plot,
             f"{n_sets} x {n} samples, 1 % noise; {load_end}")
        print(f"\nplot: {args.plot}")
    return 0


def rows_by(rows: List[Row], prefix: str) -> Row:
    return next(r for r in rows if r.name.startswith(prefix))


def plot(rows: List[Row], rows_cap: Optional[List[Row]], cap: float, path: str, subtitle: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r.name for r in rows]
    colors = ["tab:blue" if r.kind == "magcal" else "tab:orange" for r in rows]
    y = np.arange(len(rows))
    panels = [
        ("time, synthetic fit (s, log)", [median(r.seconds) for r in rows], True),
        ("heading RMS error (deg)", [mean(r.heading) for r in rows], False),
        ("shape error of H (%)", [mean(r.shape) for r in rows], False),
        ("norm spread, real data (%)", [r.spread_real for r in rows], False),
    ]
    if rows_cap is not None:
        panels.append((f"shape error of H (%),\n{cap:g} deg cap coverage", [mean(r.shape) for r in rows_cap], False))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels) + 2, 0.45 * len(rows) + 2), sharey=True)
    for ax, (title, vals, log) in zip(axes, panels):
        v = np.array(vals, dtype=float)
        ax.barh(y, np.nan_to_num(v, nan=0.0), color=colors)
        if log:
            ax.set_xscale("log")
        ax.set_title(title, fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y)
    axes[0].set_yticklabels(names, fontsize=9)
    axes[0].invert_yaxis()
    fig.suptitle(f"magcal (blue) against NumPy/SciPy peers (orange): {subtitle}", fontsize=10)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
