"""Calibration: JSON round trip, validation, repr, pickling."""

from __future__ import annotations

import copy
import json
import math
import pickle

import numpy as np
import pytest

import magcal
from magcal import Calibration


@pytest.fixture(scope="module")
def cal(noisy):
    return magcal.fit(noisy[0], "ga", ga=magcal.GaSettings.fast(), field=48.5)


def test_json_round_trip_is_exact(cal):
    text = json.dumps(cal.to_dict(), allow_nan=False)
    back = Calibration.from_dict(json.loads(text))
    assert back == cal
    assert np.array_equal(back.G, cal.G) and np.array_equal(back.b, cal.b)
    assert back.G.tobytes() == cal.G.tobytes() and back.b.tobytes() == cal.b.tobytes()
    assert back.diagnostics == cal.diagnostics
    assert back.diagnostics["fitness_history"] == cal.diagnostics["fitness_history"]
    assert json.dumps(back.to_dict()) == text


def test_plane_calibration_round_trip(noisy):
    c = magcal.fit(noisy[0], "plane")
    assert Calibration.from_dict(json.loads(json.dumps(c.to_dict()))) == c


def test_to_dict_layout(cal):
    d = cal.to_dict()
    assert {"G", "b", "field", "method", "diagnostics"} <= set(d)
    assert d["format"] == "magcal.calibration" and d["version"] == 2
    assert isinstance(d["G"], list) and len(d["G"]) == 3 and all(len(r) == 3 for r in d["G"])
    assert all(type(v) is float for r in d["G"] for v in r)
    assert d["method"] == "ga" and d["field"] == 48.5
    d["diagnostics"]["n_samples"] = -1  # a copy: the calibration is unchanged
    assert cal.diagnostics["n_samples"] != -1


def minimal(cal):
    return {"G": cal.G.tolist(), "b": cal.b.tolist(), "field": cal.field, "method": cal.method}


def test_from_dict_minimal(cal):
    c = Calibration.from_dict(minimal(cal))
    assert np.array_equal(c.G, cal.G) and c.diagnostics == {}


def test_version_1_file_is_applied_as_given(cal):
    """Version 1 files hold the upper-triangular G; they still load, and apply
    with that G (the output rotated as it was); symmetric() brings them into
    the sensor's axes, the form version 2 files hold."""
    U = cal.G_triangular
    assert np.all(np.tril(U, -1) == 0) and np.all(np.diag(U) > 0)
    d = dict(minimal(cal), G=U.tolist(), version=1)
    old = Calibration.from_dict(json.loads(json.dumps(d)))
    assert np.array_equal(old.G, U)
    x = np.array([[30.0, -12.0, 51.0], [-44.0, 20.0, 3.0]])
    assert np.allclose(old.apply(x), (x - cal.b) @ U.T, rtol=0, atol=1e-12)
    assert not np.allclose(old.apply(x), cal.apply(x), atol=1e-3)  # a different frame
    assert np.allclose(np.linalg.norm(old.apply(x), axis=1), np.linalg.norm(cal.apply(x), axis=1), rtol=1e-12)
    assert np.allclose(old.symmetric().G, cal.G, rtol=0, atol=1e-12 * np.abs(cal.G).max())
    assert cal.to_dict()["version"] == 2


def test_symmetric_and_triangular_forms(cal):
    assert np.array_equal(cal.G, cal.G.T)  # what the fits return
    assert np.all(np.linalg.eigvalsh(cal.G) > 0)
    t = cal.triangular()
    assert np.array_equal(t.G, cal.G_triangular) and np.array_equal(t.b, cal.b)
    assert t.field == cal.field and t.method == cal.method and t.diagnostics == cal.diagnostics
    assert np.allclose(t.H, cal.H, rtol=1e-13, atol=0)
    assert np.allclose(t.symmetric().G, cal.G, rtol=0, atol=1e-13 * np.abs(cal.G).max())
    with pytest.raises(ValueError, match="not positive definite"):
        Calibration(np.diag([1.0, 1.0, 0.0]), np.zeros(3)).triangular()


@pytest.mark.parametrize("missing", ["G", "b", "field", "method"])
def test_from_dict_missing_field(cal, missing):
    d = minimal(cal)
    del d[missing]
    with pytest.raises(ValueError, match=f"missing field.*'{missing}'"):
        Calibration.from_dict(d)


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("G", [[1, 0, 0], [0, float("nan"), 0], [0, 0, 1]], "non-finite"),
        ("G", [[1, 0, 0], [0, 1, 0]], "shape (3, 3)"),
        ("G", "identity", "'G'"),
        ("b", [0.0, float("inf"), 0.0], "non-finite"),
        ("b", [0.0, 1.0], "shape (3,)"),
        ("b", None, "'b'"),
        ("field", float("nan"), "positive finite"),
        ("field", float("inf"), "positive finite"),
        ("field", 0.0, "positive finite"),
        ("field", "1", "positive finite"),
        ("field", True, "positive finite"),
        ("method", "", "'method'"),
        ("method", 3, "'method'"),
        ("diagnostics", [1, 2], "'diagnostics' must be a mapping"),
        ("diagnostics", {"lambda": float("nan")}, "diagnostics 'lambda' is not finite"),
        ("diagnostics", {"h": [1.0, float("-inf")]}, "'h'[1] is not finite"),
        ("diagnostics", {"x": object()}, "not a number"),
        ("format", "other", "not a magcal calibration"),
        ("version", 99, "unsupported calibration version"),
    ],
)
def test_from_dict_rejects(cal, key, value, words):
    d = cal.to_dict()
    d[key] = value
    with pytest.raises(ValueError) as info:
        Calibration.from_dict(d)
    assert words in str(info.value)


def test_from_dict_rejects_non_mapping():
    with pytest.raises(ValueError, match="mapping"):
        Calibration.from_dict([1, 2, 3])  # type: ignore[arg-type]


def test_values_are_read_only(cal):
    with pytest.raises(ValueError):
        cal.G[0, 0] = 1.0
    with pytest.raises(ValueError):
        cal.b[0] = 1.0
    with pytest.raises(TypeError):
        cal.diagnostics["n_samples"] = 1  # type: ignore[index]
    with pytest.raises(AttributeError):
        cal.field = 2.0  # type: ignore[misc]


def test_repr(cal):
    r = repr(cal)
    assert r.startswith("Calibration(method='ga', field=48.5, n_samples=2000, norm_spread=")
    assert "b=[" in r and "G=[[" in r
    assert f"{cal.G[0, 0]:.7g}" in r


def test_pickle_copy_and_equality(cal):
    assert pickle.loads(pickle.dumps(cal)) == cal
    assert copy.deepcopy(cal) == cal
    other = Calibration(cal.G, cal.b + 1e-12, cal.field, cal.method, cal.diagnostics)
    assert other != cal
    assert (cal == "x") is False
    with pytest.raises(TypeError):
        hash(cal)


def test_manual_calibration_and_H():
    G = np.array([[2.0, 0.1, 0.0], [0.0, 1.5, 0.2], [0.0, 0.0, 1.0]])
    c = Calibration(G, [1.0, 2.0, 3.0])
    assert c.method == "custom" and c.field == 1.0
    np.testing.assert_array_equal(c.H, G.T @ G)
    np.testing.assert_allclose(c.apply([1.0, 2.0, 4.0]), [0.0, 0.2, 1.0])
    assert math.isclose(float(np.linalg.norm(c.apply([2.0, 2.0, 3.0]))), 2.0)
