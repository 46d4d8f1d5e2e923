"""Generic protocol of the bound C++ structs (settings and results).

The binding (python/src/bindings.hpp, struct_protocol) gives every bound
struct ``__repr__`` and ``__eq__`` from these functions, which read the
struct's properties (one ``def_readwrite`` / ``def_readonly`` line each in
python/src/*.cpp): a new C++ field needs no edit here.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Iterator, Tuple

import numpy as np


def field_names(obj: Any) -> Tuple[str, ...]:
    """The properties of a bound struct, in binding order (C++ member order)."""
    names = []
    for klass in reversed(type(obj).__mro__):
        for name, value in vars(klass).items():
            if isinstance(value, property) and not name.startswith("_") and name not in names:
                names.append(name)
    return tuple(names)


def is_struct(value: Any) -> bool:
    """A bound magcal struct (has the generic protocol of this module)."""
    return type(value).__module__ == "magcal._core" and not is_enum(value) and bool(field_names(value))


def is_enum(value: Any) -> bool:
    return hasattr(type(value), "__members__") and type(value).__module__ == "magcal._core"


def fields(obj: Any) -> Iterator[Tuple[str, Any]]:
    for name in field_names(obj):
        yield name, getattr(obj, name)


def _repr_value(v: Any) -> str:
    if is_enum(v):
        return f"{type(v).__name__}.{v.name}"
    if isinstance(v, np.ndarray):
        return repr(v.tolist())
    return repr(v)


def struct_repr(obj: Any) -> str:
    return f"{type(obj).__name__}(" + ", ".join(f"{n}={_repr_value(v)}" for n, v in fields(obj)) + ")"


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


def struct_eq(a: Any, b: Any) -> Any:
    if type(a) is not type(b):
        return NotImplemented
    return all(_equal(x, y) for (_, x), (_, y) in zip(fields(a), fields(b)))


def plain(value: Any) -> Any:
    """A JSON-compatible copy: enums as their C++ names (str), arrays as
    lists, bound structs as dicts of their fields, non-finite floats as None."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if is_enum(value):
        return str(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()] if value.ndim else plain(value.item())
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if is_struct(value):
        return struct_dict(value)
    raise TypeError(f"cannot convert {type(value).__name__} to plain data")


def struct_dict(obj: Any) -> Dict[str, Any]:
    """plain() of every field of a bound struct."""
    return {name: plain(v) for name, v in fields(obj)}
