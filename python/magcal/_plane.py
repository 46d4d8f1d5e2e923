"""lambda of Eq. 21 for many planes (vectorised in C++)."""

from __future__ import annotations

from typing import Any, Union

import numpy as np

from . import _core
from ._arrays import rows_or_vector
from ._fit import dtype_name


def plane_lambda(
    samples: Any, normals: Any, *, path: str = "fast", dtype: Any = "float64"
) -> Union[np.ndarray, float]:
    """lambda of Eq. 21 for each plane, in the units of the samples.

    For a plane (a, b, g) of Eq. 18, the ellipsoid fit under the ellipse
    constraint of that plane's section solves ``J^T J k = lambda M k`` with
    ``k^T M k = 1`` (Eq. 21); M is built for the branch Eq. 20 picks (the
    coordinate with the largest ``|coefficient|`` is eliminated). lambda, the
    positive eigenvalue, is the fit's residual ``||J k||^2``: the smaller, the
    better the plane. The GA minimises it; this function evaluates it for
    many planes in one call (one conditioning of the samples, then the batched
    C++ kernel, planes grouped by branch and evaluated 8 at a time across SIMD
    lanes, without the GIL; a float64 ``normals`` array is read without a
    conversion, in blocks of 1024 planes).

    Parameters
    ----------
    samples : array_like, shape (N, 3)
        Raw magnetometer samples, N >= 10.
    normals : array_like, shape (M, 3) or (3,)
        Plane coefficients (a, b, g), one plane per row.
    path : {"fast", "reference"}
        The reduced 3x3 solver (default) or the 10x10 generalized eigen solve.
    dtype : {"float64", "float32"}
        Floating-point type of the C++ computation.

    Returns
    -------
    numpy.ndarray of shape (M,), or float for a single normal
        lambda in (units of the samples)^4; NaN for a zero or non-finite
        normal or a plane with no positive eigenvalue.

    Raises
    ------
    CalibrationError
        When the samples cannot be fitted at all (too few, NaN, degenerate).
    """
    planes, single = rows_or_vector(normals, "normals", "M")
    out = _core.plane_lambda(samples, planes, path=path, dtype=dtype_name(dtype))
    return float(out[0]) if single else out
