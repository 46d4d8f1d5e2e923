"""plane_lambda against an independent 10x10 generalized eigen solve (SciPy)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import magcal
import synth

EIG_FORM = np.array([[0.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # 4AB - C^2


def design(X):
    """Rows m(x) = [x^2, y^2, z^2, xy, yz, xz, x, y, z, 1] (Eq. 16)."""
    x, y, z = X.T
    return np.column_stack([x * x, y * y, z * z, x * y, y * z, x * z, x, y, z, np.ones_like(x)])


def quadric_H(k):
    """H of Eq. 5 from k[0:6] = (a, b, c, d, e, f)."""
    a, b, c, d, e, f = k[:6]
    return np.array([[a, d / 2, f / 2], [d / 2, b, e / 2], [f / 2, e / 2, c]])


def branch(n):
    """Eq. 20: eliminate the coordinate with the largest |coefficient|."""
    return int(np.argmax(np.abs(n)))


def section_map(n):
    """3x6 T with (A, B, C) = T k[0:6]: the conic that the quadric's quadratic
    part induces on the plane, built from the geometry (not from Eq. 10):
    with x_e = p x_u + q x_v + const, A = w_u^T H w_u, B = w_v^T H w_v,
    C = 2 w_u^T H w_v for w_u = e_u + p e_e, w_v = e_v + q e_e."""
    e = branch(n)
    u, v = [i for i in range(3) if i != e]
    p, q = -n[u] / n[e], -n[v] / n[e]
    wu, wv = np.eye(3)[u] + p * np.eye(3)[e], np.eye(3)[v] + q * np.eye(3)[e]
    T = np.empty((3, 6))
    for j in range(6):
        H = quadric_H(np.eye(6)[j])
        T[:, j] = [wu @ H @ wu, wv @ H @ wv, 2 * wu @ H @ wv]
    return T


def constraint_matrix(n):
    """M of Eq. 13: k^T M k = 4AB - C^2 (Eq. 11)."""
    T = section_map(n)
    M = np.zeros((10, 10))
    M[:6, :6] = T.T @ EIG_FORM @ T
    return M


def eq14(a, b):
    """The paper's printed M_11 (Eq. 14) for the plane z = a x + b y + g."""
    return np.array(
        [
            [0, 2, 2 * b * b, 0, 2 * b, 0],
            [2, 0, 2 * a * a, 0, 0, 2 * a],
            [2 * b * b, 2 * a * a, 0, -2 * a * b, 0, 0],
            [0, 0, -2 * a * b, -1, -a, -b],
            [2 * b, 0, 0, -a, -a * a, a * b],
            [0, 2 * a, 0, -b, a * b, -b * b],
        ],
        dtype=float,
    )


def lambda_eig(S, M):
    """The positive finite eigenvalue of S k = lambda M k via scipy.linalg.eig."""
    w = scipy.linalg.eig(S, M, right=False)
    w = w[np.isfinite(w)]
    w = w[np.abs(w.imag) <= 1e-9 * np.abs(w)].real
    pos = w[w > 0]
    assert len(pos) == 1, w
    return float(pos[0])


def lambda_cholesky(S, M):
    """The same through the Cholesky reduction: M k = mu S k, lambda = 1 / max mu."""
    mu = scipy.linalg.eigh(M, S, eigvals_only=True)
    assert mu[-1] > 0 and mu[-2] <= 1e-9 * mu[-1]  # exactly one positive mu
    return float(1.0 / mu[-1])


def normals_for_each_branch(rng, per_branch=6):
    out = []
    for e in range(3):
        for _ in range(per_branch):
            n = rng.uniform(-0.8, 0.8, 3)
            n[e] = rng.choice([-1.0, 1.0]) * rng.uniform(0.9, 1.0)
            out.append(n)
    return np.array(out + [np.eye(3)[0], np.eye(3)[1], np.eye(3)[2], [0.4, -0.2, 1.0]])


@pytest.fixture(scope="module")
def data():
    # Unit scale with an offset and 1 % noise: J^T J is well conditioned in raw units.
    X, _ = synth.make(1500, seed=21, offset=(0.3, -0.4, 0.2), noise=0.01)
    return X, design(X).T @ design(X)


def test_geometric_M_is_eq14_for_the_z_branch():
    rng = np.random.default_rng(2)
    for _ in range(5):
        n = rng.uniform(-0.7, 0.7, 3)
        n[2] = 1.3
        M = constraint_matrix(n)
        np.testing.assert_allclose(M[:6, :6], eq14(-n[0] / n[2], -n[1] / n[2]), atol=1e-12)
        assert np.all(M[6:, :] == 0) and np.all(M[:, 6:] == 0)


def test_against_scipy_generalized_eigensolve(data):
    X, S = data
    N = normals_for_each_branch(np.random.default_rng(5))
    expect_eig = np.array([lambda_eig(S, constraint_matrix(n)) for n in N])
    expect_chol = np.array([lambda_cholesky(S, constraint_matrix(n)) for n in N])
    np.testing.assert_allclose(expect_eig, expect_chol, rtol=1e-8)
    np.testing.assert_allclose(magcal.plane_lambda(X, N), expect_chol, rtol=1e-7)
    np.testing.assert_allclose(magcal.plane_lambda(X, N, path="reference"), expect_chol, rtol=1e-7)
    f32 = magcal.plane_lambda(X, N, dtype="float32")
    np.testing.assert_allclose(f32, expect_chol, rtol=2e-2)


def test_fit_plane_reports_the_same_lambda(data):
    X, S = data
    n = np.array([0.2, -1.0, 0.5])
    cal = magcal.fit(X, "plane", plane=tuple(n))
    assert cal.diagnostics["lambda"] == pytest.approx(lambda_cholesky(S, constraint_matrix(n)), rel=1e-7)


def test_units_translation_and_scale(data):
    X, _ = data
    N = normals_for_each_branch(np.random.default_rng(8), 2)
    lam = magcal.plane_lambda(X, N)
    np.testing.assert_allclose(magcal.plane_lambda(X + [100.0, -50.0, 7.0], N), lam, rtol=1e-6)
    # lambda = ||J k||^2 with 4AB - C^2 = 1 scales as (units)^4.
    np.testing.assert_allclose(magcal.plane_lambda(3.0 * X, N), 81.0 * lam, rtol=1e-9)
    # (a, b, g) and t (a, b, g) are the same plane.
    np.testing.assert_allclose(magcal.plane_lambda(X, -2.5 * N), lam, rtol=1e-12)


def test_shapes_and_invalid_normals(data):
    X, _ = data
    one = magcal.plane_lambda(X, (0.0, 0.0, 1.0))
    assert isinstance(one, float)
    many = magcal.plane_lambda(X, [[0, 0, 1], [0, 0, 0], [np.nan, 1, 0], [1, 0, 0]])
    assert many.shape == (4,) and many.dtype == np.float64
    assert many[0] == one and np.isnan(many[1]) and np.isnan(many[2]) and many[3] > 0
    assert magcal.plane_lambda(X, np.zeros((0, 3))).shape == (0,)
    ints = magcal.plane_lambda(X, np.array([[0, 0, 1], [1, 0, 0]]))
    np.testing.assert_array_equal(ints, magcal.plane_lambda(X, [[0.0, 0, 1], [1, 0, 0]]))
    np.testing.assert_array_equal(
        magcal.plane_lambda(X, np.eye(3, dtype=np.float32)), magcal.plane_lambda(X, np.eye(3))
    )
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        magcal.plane_lambda(X, np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        magcal.plane_lambda(X, [1.0, 2.0])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        magcal.plane_lambda(X[:, :2], (0, 0, 1))
    with pytest.raises(ValueError, match="path"):
        magcal.plane_lambda(X, (0, 0, 1), path="slow")


def test_many_planes_in_one_call(data):
    X, _ = data
    rng = np.random.default_rng(3)
    N = rng.normal(size=(20000, 3))
    lam = magcal.plane_lambda(X, N)
    assert lam.shape == (20000,) and np.all(lam > 0)
    idx = rng.choice(len(N), 5, replace=False)
    np.testing.assert_array_equal(lam[idx], magcal.plane_lambda(X, N[idx]))


def test_strided_normals_read_like_contiguous_ones(data):
    """The batched path reads C-ordered float64 normals in place and copies
    any other layout block by block (blocks of 1024): same values either way."""
    X, _ = data
    rng = np.random.default_rng(9)
    wide = rng.normal(size=(6000, 4))
    views = {
        "every other row": wide[::2, :3],
        "Fortran order": np.asfortranarray(wide[:3000, 1:]),
        "reversed rows": wide[::-1, :3][:3000],
    }
    for name, N in views.items():
        expect = magcal.plane_lambda(X, np.ascontiguousarray(N))
        np.testing.assert_array_equal(magcal.plane_lambda(X, N), expect, err_msg=name)
        assert np.all(expect > 0), name


def test_benchmark_hook_times_the_batched_kernel(data):
    X, _ = data
    N = np.random.default_rng(10).normal(size=(2000, 3))
    seconds = magcal._core._bench_plane_lambda(X, N, repeats=3)
    assert len(seconds) == 3 and all(np.isfinite(t) and t > 0 for t in seconds)
    with pytest.raises(ValueError, match="repeats"):
        magcal._core._bench_plane_lambda(X, N, repeats=0)
