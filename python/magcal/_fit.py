"""magcal.fit(): one entry point, one table of methods.

Every calibration method is one entry of ``_METHODS``: a name, its options
with their defaults, and a ``run`` function that calls the C++ core and
returns its FitReport plus the method's own diagnostics. Adding a method is
one ``@_method`` function here; fit(), the CLI's ``--method`` and the docs
pick it up. "plane" and "ga" call their own C++ entry points; minmax,
sphere, li-griffiths, als, ga-scale-free and auto go through the C++
``fit_method`` (include/magcal/methods.hpp, docs/methods.md).
"""

from __future__ import annotations

import math
import operator
import warnings
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Dict, Mapping, Optional, Tuple

import numpy as np

from . import _core
from ._calibration import Calibration
from ._errors import CalibrationError, CalibrationWarning

#: GaSettings fields that fit(method="ga") accepts as options (seed is fit's
#: own argument). tests/python/test_stubs.py checks this against the binding.
GA_INT_OPTIONS = ("generations", "population", "tournament", "threads")
GA_FLOAT_OPTIONS = (
    "crossover",
    "mutation",
    "temperature",
    "final_temperature_ratio",
    "final_mutation_ratio",
    "mutation_sigma",
    "mutation_sigma_final",
)
GA_PRESETS: Mapping[str, Callable[[], _core.GaSettings]] = MappingProxyType(
    {"paper": _core.GaSettings.paper, "fast": _core.GaSettings.fast}
)
PATHS = ("fast", "reference")

Diagnostics = Dict[str, Any]
RunFn = Callable[[Any, Dict[str, Any], float, int, str], Tuple[_core.FitReport, Diagnostics]]


@dataclass(frozen=True)
class _Method:
    name: str
    summary: str
    options: Mapping[str, Any]  # option name -> default
    run: RunFn


_METHODS: Dict[str, _Method] = {}


def _method(name: str, summary: str, options: Mapping[str, Any]) -> Callable[[RunFn], RunFn]:
    def register(run: RunFn) -> RunFn:
        _METHODS[name] = _Method(name, summary, MappingProxyType(dict(options)), run)
        return run

    return register


def methods() -> Dict[str, str]:
    """The calibration methods fit() knows, as {name: one-line summary}."""
    return {m.name: m.summary for m in _METHODS.values()}


# ----------------------------------------------------------------- options


def dtype_name(dtype: Any) -> str:
    """'float64' or 'float32' from a string or NumPy dtype-like."""
    try:
        name = np.dtype(dtype).name
    except TypeError:
        name = str(dtype)
    if name not in ("float64", "float32"):
        raise ValueError(f"dtype must be 'float64' or 'float32', got {dtype!r}")
    return name


def _int_option(name: str, value: Any) -> int:
    if isinstance(value, bool):
        raise TypeError(f"option {name!r} must be an integer, got {value!r}")
    try:
        return operator.index(value)
    except TypeError:
        raise TypeError(f"option {name!r} must be an integer, got {value!r}") from None


def _float_option(name: str, value: Any) -> float:
    if isinstance(value, (bool, str, bytes)):
        raise TypeError(f"option {name!r} must be a real number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise TypeError(f"option {name!r} must be a real number, got {value!r}") from None


def _path_option(value: Any) -> str:
    if value not in PATHS:
        raise ValueError(f"option 'path' must be 'fast' or 'reference', got {value!r}")
    return str(value)


def _plane_option(value: Any) -> Tuple[float, float, float]:
    try:
        n = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        n = None
    if n is None or n.shape != (3,):
        raise ValueError(f"option 'plane' must be three numbers (a, b, g), got {value!r}")
    return (float(n[0]), float(n[1]), float(n[2]))


def _number(value: float) -> Optional[float]:
    """A finite float, or None (JSON null) where the core's value overflowed.

    E.g. lambda in input units is lambda_conditioned / s^4, which leaves the
    floating-point range for samples of magnitude ~1e10 in float or ~1e77 in
    double although the fit itself is fine.
    """
    v = float(value)
    return v if math.isfinite(v) else None


def _plane_diagnostics(report: _core.FitReport) -> Diagnostics:
    return {
        "plane_normal": [float(v) for v in report.plane_normal],
        "lambda": _number(report.lambda_),
    }


def _planar_reason(samples: Any, dtype: str) -> Optional[str]:
    """check_not_planar's sentence if the samples span a single plane, else None.

    The C++ check (coverage.hpp, bound as ``_core.check_not_planar``)
    compares the thickness of the sample cloud with the ALS noise estimate;
    it runs on J^T J (one pass over the samples to accumulate it). Methods
    that refuse such samples (fit_method's refuse_planar) never get here.
    """
    try:
        return _core.check_not_planar(samples, dtype=dtype)
    except CalibrationError:
        return None  # not conditionable (e.g. too few samples): the fit said so already


def _flag_planar(samples: Any, dtype: str, diag: Diagnostics) -> None:
    """Verdict "degenerate", the reason and a CalibrationWarning for samples
    that span a single plane (the plane and ga methods fit them anyway)."""
    reason = _planar_reason(samples, dtype)
    if reason is None:
        return
    diag["verdict"] = "degenerate"
    diag["reason"] = reason
    warnings.warn(reason, CalibrationWarning, stacklevel=4)


# ----------------------------------------------------------------- methods


@_method(
    "plane",
    "ellipsoid fit on one fixed intersecting plane (Eq. 8-21), no search",
    {"plane": (0.0, 0.0, 1.0), "path": "fast"},
)
def _run_plane(
    samples: Any, opts: Dict[str, Any], field: float, seed: int, dtype: str
) -> Tuple[_core.FitReport, Diagnostics]:
    del seed  # deterministic
    normal = _plane_option(opts["plane"])
    path = _path_option(opts["path"])
    report = _core.fit_plane(samples, normal, field=field, path=path, dtype=dtype)
    diag: Diagnostics = {"path": path, **_plane_diagnostics(report)}
    _flag_planar(samples, dtype, diag)
    return report, diag


def _ga_settings(opts: Dict[str, Any], seed: int) -> _core.GaSettings:
    preset = opts["preset"]
    if preset not in GA_PRESETS:
        raise ValueError(f"option 'preset' must be one of {', '.join(map(repr, GA_PRESETS))}, got {preset!r}")
    settings = GA_PRESETS[preset]()
    for name in GA_INT_OPTIONS:
        if opts.get(name) is not None:
            value = _int_option(name, opts[name])
            if not -(2**31) <= value < 2**31:
                raise ValueError(f"option {name!r} is out of range: {value}")
            setattr(settings, name, value)
    for name in GA_FLOAT_OPTIONS:
        if opts.get(name) is not None:
            setattr(settings, name, _float_option(name, opts[name]))
    settings.seed = seed  # ranges are checked by the core (GaSettings::validate)
    return settings


def _settings_dict(s: _core.GaSettings) -> Dict[str, Any]:
    return {name: getattr(s, name) for name in (*GA_INT_OPTIONS, *GA_FLOAT_OPTIONS, "seed")}


@_method(
    "ga",
    "the paper's method: genetic search of the plane with simulated annealing (Eq. 22-24)",
    {"preset": "paper", "path": "fast", **{name: None for name in (*GA_INT_OPTIONS, *GA_FLOAT_OPTIONS)}},
)
def _run_ga(
    samples: Any, opts: Dict[str, Any], field: float, seed: int, dtype: str
) -> Tuple[_core.FitReport, Diagnostics]:
    settings = _ga_settings(opts, seed)
    path = _path_option(opts["path"])
    report = _core.fit_ga(samples, settings, field=field, path=path, dtype=dtype)
    diag: Diagnostics = {"path": path, **_plane_diagnostics(report)}
    diag["preset"] = opts["preset"]
    diag["ga_settings"] = _settings_dict(settings)
    diag["ga_evaluations"] = int(report.ga_evaluations)
    diag["ga_best_fitness"] = _number(report.ga_fitness)
    diag["fitness_history"] = [_number(v) for v in report.fitness_history]
    _flag_planar(samples, dtype, diag)
    return report, diag


# ------------------------------------------- methods of magcal::fit_method

#: Options shared by the fit_method methods, with the C++ defaults
#: (MethodSettings, RefineSettings, AlsSettings; tests/python/test_methods.py
#: checks them against the binding's defaults).
REFINE_OPTIONS: Mapping[str, Any] = MappingProxyType(
    {
        "refine_max_iterations": 100,
        "refine_tolerance": 1e-10,
        "refine_initial_damping": 1e-4,
        "refine_distance": "sampson",
    }
)
ALS_OPTIONS: Mapping[str, Any] = MappingProxyType({"als_noise_sigma": 0.0, "als_max_evaluations": 200})
QUALITIES = ("sampson", "norm_spread")
REFINE_DISTANCES = ("sampson", "orthogonal", "calibrated")
_BOOL_OPTIONS = ("refine", "refuse_planar", "diagnose", "select_noise_frame")
_INT_OPTIONS = ("refine_max_iterations", "als_max_evaluations")
_FLOAT_OPTIONS = ("refine_tolerance", "refine_initial_damping", "als_noise_sigma")


def _bool_option(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"option {name!r} must be True or False, got {value!r}")
    return bool(value)


def _core_kwargs(opts: Dict[str, Any]) -> Dict[str, Any]:
    """The fit_method keyword arguments among opts, type-checked."""
    kw: Dict[str, Any] = {}
    for name in _BOOL_OPTIONS:
        if name in opts:
            kw[name] = _bool_option(name, opts[name])
    for name in _INT_OPTIONS:
        if name in opts:
            value = _int_option(name, opts[name])
            if not -(2**31) <= value < 2**31:
                raise ValueError(f"option {name!r} is out of range: {value}")
            kw[name] = value
    for name in _FLOAT_OPTIONS:
        if name in opts:
            kw[name] = _float_option(name, opts[name])
    if "path" in opts:
        kw["path"] = _path_option(opts["path"])
    if "quality" in opts:
        if opts["quality"] not in QUALITIES:
            raise ValueError(f"option 'quality' must be 'sampson' or 'norm_spread', got {opts['quality']!r}")
        kw["quality"] = str(opts["quality"])
    if "refine_distance" in opts:
        if opts["refine_distance"] not in REFINE_DISTANCES:
            raise ValueError(
                "option 'refine_distance' must be 'sampson', 'orthogonal' or 'calibrated', "
                f"got {opts['refine_distance']!r}"
            )
        kw["refine_distance"] = str(opts["refine_distance"])
    return kw


def _verdict_diagnostics(report: _core.FitReport) -> Diagnostics:
    """diagnose()'s verdict, reason and measurements, when it ran."""
    if not report.verdict:
        return {}
    diag: Diagnostics = {"verdict": report.verdict, "reason": report.reason}
    for name, value in report.diagnosis.items():
        diag[name] = int(value) if name in ("cells_hit", "cells_total") else _number(value)
    return diag


def _run_method(
    name: str, samples: Any, opts: Dict[str, Any], field: float, dtype: str, settings: Optional[_core.GaSettings] = None
) -> Tuple[_core.FitReport, Diagnostics]:
    kw = _core_kwargs(opts)
    report = _core.fit_method(samples, name, settings=settings, field=field, dtype=dtype, **kw)
    diag: Diagnostics = {}
    if "refine" in kw:
        diag["refined"] = kw["refine"]
    diag.update(_verdict_diagnostics(report))
    return report, diag


_COMMON = {"refine": False, **REFINE_OPTIONS, "refuse_planar": True, "diagnose": False}


def _register_simple(name: str, summary: str, options: Mapping[str, Any]) -> None:
    def run(samples: Any, opts: Dict[str, Any], field: float, seed: int, dtype: str) -> Tuple[_core.FitReport, Diagnostics]:
        del seed  # deterministic
        return _run_method(name, samples, opts, field, dtype)

    _method(name, summary, options)(run)


_register_simple("minmax", "per-axis offset and scale from the extremes (no cross-axis soft iron)", _COMMON)
_register_simple("sphere", "hard iron only: least-squares sphere, G a multiple of the identity", _COMMON)
_register_simple(
    "li-griffiths", "ellipsoid-specific direct algebraic fit (Li and Griffiths 2004)", _COMMON
)
_register_simple(
    "als", "adjusted least squares: consistent algebraic fit that also estimates the noise", {**_COMMON, **ALS_OPTIONS}
)


@_method(
    "ga-scale-free",
    "the paper's GA with planes ranked by calibration quality (ScaleFreeFitness) instead of lambda",
    {
        "preset": "paper",
        "path": "fast",
        "quality": "sampson",
        **{name: None for name in (*GA_INT_OPTIONS, *GA_FLOAT_OPTIONS)},
        **_COMMON,
    },
)
def _run_ga_scale_free(
    samples: Any, opts: Dict[str, Any], field: float, seed: int, dtype: str
) -> Tuple[_core.FitReport, Diagnostics]:
    settings = _ga_settings(opts, seed)
    report, extra = _run_method("ga-scale-free", samples, opts, field, dtype, settings)
    diag: Diagnostics = {"path": opts["path"], "quality": opts["quality"], **_plane_diagnostics(report)}
    diag["preset"] = opts["preset"]
    diag["ga_settings"] = _settings_dict(settings)
    diag["ga_evaluations"] = int(report.ga_evaluations)
    diag["ga_best_fitness"] = _number(report.ga_fitness)
    diag["fitness_history"] = [_number(v) for v in report.fitness_history]
    diag.update(extra)
    return report, diag


#: AutoFit::model (auto_fit.hpp) when the C++ pipeline reported the
#: Li-Griffiths fit of samples that trace a single ellipse.
SINGLE_ELLIPSE_MODEL = "li-griffiths (single ellipse)"


@_method(
    "auto",
    "the default: ALS, Li-Griffiths and sphere starts refined geometrically (Sampson, then orthogonal distance; noise in the sensor or the field, by likelihood), with a coverage verdict",
    {**ALS_OPTIONS, **REFINE_OPTIONS, "select_noise_frame": True, "refuse_planar": False, "diagnose": True},
)
def _run_auto(
    samples: Any, opts: Dict[str, Any], field: float, seed: int, dtype: str
) -> Tuple[_core.FitReport, Diagnostics]:
    del seed  # deterministic
    report, diag = _run_method("auto", samples, opts, field, dtype)
    # Which calibration the C++ run_auto reported: "refined", or for samples
    # whose thickness off their plane is below AutoSettings::
    # single_ellipse_thickness (1.5) times the noise -- one ellipse, a level
    # turntable -- the Li-Griffiths fit (docs/methods.md, "Single-plane
    # samples").
    diag["model"] = report.model
    diag["polished"] = bool(report.polished)
    # AutoFit::noise_frame: "sensor" (orthogonal distance) or "field"
    # (calibrated-frame distance, kept where Vuong's test finds it
    # significantly likelier); None when auto did not report a refinement.
    diag["noise_frame"] = report.noise_frame or None
    if report.noise_frame_tested:
        # compare_noise_frames: the two fits' comparable costs, the log
        # likelihood ratio field / sensor and Vuong's z (field kept above 1.96).
        diag["noise_frame_test"] = {
            "sensor_cost": _number(report.sensor_cost),
            "field_cost": _number(report.field_cost),
            "log_likelihood_ratio": _number(report.noise_frame_log_lr),
            "z": _number(report.noise_frame_z),
        }
    single_ellipse = report.model == SINGLE_ELLIPSE_MODEL
    if diag.get("verdict") == "degenerate" or single_ellipse:
        # Single-plane samples (refuse_planar=False): the calibration is
        # valid near the recorded attitudes only; say so loudly.
        # Without diagnose the reason is check_not_planar's sentence.
        reason = diag.get("reason") or _planar_reason(samples, dtype) or "the samples trace a single ellipse"
        diag["verdict"] = "degenerate"
        diag["reason"] = (
            f"{reason}. The calibration returned is determined only near "
            "the recorded attitudes (e.g. level heading on a turntable, small tilts for a vehicle): do not "
            "trust it at other attitudes"
        )
        warnings.warn(diag["reason"], CalibrationWarning, stacklevel=4)
    return report, diag


# ----------------------------------------------------------------- fit()


def _seed(seed: Any) -> int:
    if isinstance(seed, bool):
        raise TypeError(f"seed must be a non-negative integer, got {seed!r}")
    try:
        s = operator.index(seed)
    except TypeError:
        raise TypeError(f"seed must be a non-negative integer, got {seed!r}") from None
    if not 0 <= s < 2**64:
        raise ValueError(f"seed must be in [0, 2**64), got {s}")
    return s


def _field(field: Any) -> float:
    # None: the core's default; the range is checked by the core.
    return 1.0 if field is None else _float_option("field", field)


def fit(
    samples: Any,
    method: str = "auto",
    *,
    field: Optional[float] = None,
    seed: int = 0,
    dtype: Any = "float64",
    **options: Any,
) -> Calibration:
    # The docstring is assembled below from the C++ defaults.
    try:
        spec = _METHODS[method]
    except (KeyError, TypeError):
        raise ValueError(f"unknown method {method!r}; choose one of: {', '.join(_METHODS)}") from None
    unknown = sorted(set(options) - set(spec.options))
    if unknown:
        raise TypeError(
            f"fit() got unknown option(s) {', '.join(map(repr, unknown))} for method {method!r}; "
            f"its options are: {', '.join(spec.options)}"
        )
    opts = {**spec.options, **options}
    report, extra = spec.run(samples, opts, _field(field), _seed(seed), dtype_name(dtype))
    diagnostics: Diagnostics = {
        "n_samples": int(report.n_samples),
        "norm_mean": _number(report.norm_mean),
        "norm_std": _number(report.norm_std),
        "norm_spread": _number(report.norm_spread),
        "dtype": report.dtype,
        "seed": _seed(seed),
        **extra,
    }
    return Calibration(report.G, report.b, report.field, method, diagnostics)


def _fit_doc() -> str:
    p = _core.GaSettings.paper()
    f = _core.GaSettings.fast()
    method_lines = "\n".join(f"    - ``{m.name!r}``: {m.summary}." for m in _METHODS.values())
    return f"""Calibrates a three-axis magnetometer from raw samples.

The model is ``calibrated = G (raw - b)`` with G upper triangular (G is K^-1
of Eq. 2 up to a rotation) and ``|calibrated| = field``. All computation is
the C++ core's, without the GIL.

Parameters
----------
samples : array_like, shape (N, 3)
    Raw samples, one per row, N >= 10, recorded while rotating the sensor
    through many orientations. float32 and float64 arrays are read in place
    in any memory order or slicing; integers are converted to float64.
method : str, default "auto"
    One of:

{method_lines}
field : float, optional
    The norm of a calibrated sample, e.g. 48.5 for microtesla; default 1.
seed : int
    Seed of the GA's random streams; the result depends only on the seed
    and the options, never on the number of threads.
dtype : {{"float64", "float32"}}
    Floating-point type of the C++ computation. float32 input is computed
    in double unless ``dtype="float32"`` (the float instantiation).
**options
    Options of the method:

    ``method="plane"``
        plane : (a, b, g), default (0, 0, 1)
            The intersecting plane a x + b y + g z + z0 = 1 (Eq. 18).
        path : {{"fast", "reference"}}, default "fast"
            The reduced 3x3 solver or the 10x10 reference eigen solve (Eq. 21).

    ``method="ga"`` (GaSettings; defaults are the preset's)
        preset : {{"paper", "fast"}}, default "paper"
            "paper": Table 1 ({p.generations} generations x {p.population});
            "fast": GaSettings.fast() ({f.generations} x {f.population}).
        population : int, default {p.population}
        generations : int, default {p.generations}
        crossover : float, default {p.crossover!r}
            Crossover probability.
        mutation : float, default {p.mutation!r}
            Initial mutation probability per gene.
        temperature : float, default {p.temperature!r}
            Initial simulated-annealing temperature (Eq. 24), in units of the
            median fitness of generation 0.
        final_temperature_ratio : float, default {p.final_temperature_ratio!r}
        final_mutation_ratio : float, default {p.final_mutation_ratio!r}
        mutation_sigma : float, default {p.mutation_sigma!r}
        mutation_sigma_final : float, default {p.mutation_sigma_final!r}
        tournament : int, default {p.tournament}
        threads : int, default {p.threads}
            0: all cores (OpenMP), 1: serial. Does not change the result.
        path : {{"fast", "reference"}}, default "fast"
            Solver for the final fit on the best plane.

    ``method="ga-scale-free"``
        The options of ``"ga"``, the common options below, and
        quality : {{"sampson", "norm_spread"}}, default "sampson"
            How a plane's calibration is ranked (PlaneQuality).

    ``method="minmax"``, ``"sphere"``, ``"li-griffiths"``, ``"als"``,
    ``"ga-scale-free"`` (MethodSettings; C++ defaults)
        refine : bool, default {_COMMON["refine"]}
            Refine the result geometrically (refine.hpp).
        refine_max_iterations : int, default {REFINE_OPTIONS["refine_max_iterations"]}
        refine_tolerance : float, default {REFINE_OPTIONS["refine_tolerance"]!r}
        refine_initial_damping : float, default {REFINE_OPTIONS["refine_initial_damping"]!r}
            RefineSettings of the refinement.
        refine_distance : {{"sampson", "orthogonal", "calibrated"}}, default "sampson"
            The distance the refinement minimises: the Sampson distance, the
            exact orthogonal distance (maximum likelihood for isotropic sensor
            noise) or the calibrated-frame distance (maximum likelihood for
            noise in the field: disturbances, nonlinearity). For ``"auto"``,
            ``"orthogonal"`` or ``"calibrated"`` refines every start on it; by
            default auto refines on the Sampson distance, polishes the chosen
            fit on the orthogonal one where the starts agree, and then
            chooses the noise frame (``select_noise_frame``).
        refuse_planar : bool, default {_COMMON["refuse_planar"]}
            Refuse samples that span a single plane (CalibrationError with
            code "degenerate") instead of an undetermined 3-D calibration.
        diagnose : bool, default {_COMMON["diagnose"]}
            Also run the C++ ``diagnose`` on the samples: adds ``verdict``,
            ``reason`` and its measurements to the diagnostics (they judge
            the samples and the auto calibration, not this method's).

    ``method="als"`` (also ``"auto"``)
        als_noise_sigma : float, default {ALS_OPTIONS["als_noise_sigma"]!r}
            Known noise std in input units; <= 0 estimates it.
        als_max_evaluations : int, default {ALS_OPTIONS["als_max_evaluations"]}

    ``method="auto"`` (the default; the most accurate in
    docs/benchmarks.md, "Accuracy")
        The ALS and refinement options above, and
        select_noise_frame : bool, default True
            Where the starts agree, also fit with the noise in the field
            (``refine_distance="calibrated"``) and keep that fit where
            Vuong's test finds it significantly likelier than the orthogonal
            one (z > 1.96; diagnostics["noise_frame"]: "sensor" or "field";
            diagnostics["noise_frame_test"]: costs, log likelihood ratio and
            z; docs/methods.md, "Noise frame").
        refuse_planar : bool, default False
            False: samples that span a single plane (a turntable, a vehicle
            that barely tilts) still get a calibration, valid only near the
            recorded attitudes (the refined fit; Li-Griffiths when the
            samples trace one ellipse, diagnostics["model"], decided by the
            C++ run_auto), with verdict "degenerate", a reason and a
            CalibrationWarning. True: CalibrationError (code "degenerate").
        diagnose : bool, default True
            The verdict ("good", "poor coverage", "degenerate", "poor fit")
            and an actionable reason in the diagnostics (the C++
            ``diagnose`` of the same pipeline run, not a second one).

    ``method="plane"`` and ``"ga"`` fit single-plane samples as asked, but
    set verdict "degenerate" and the reason and issue a CalibrationWarning.

Returns
-------
Calibration
    ``G``, ``b``, ``field``, ``method`` and ``diagnostics`` (n_samples,
    norm_mean, norm_std, norm_spread = std/mean of the calibrated norm,
    plane_normal and lambda (input units) for plane methods, and for the GA
    fitness_history (best fitness per generation), ga_evaluations,
    ga_best_fitness, ga_settings; ``refined`` for the fit_method methods;
    for auto, ``model``: which calibration the C++ pipeline returned
    ("refined", "li-griffiths (single ellipse)", "algebraic (unrefined)",
    "sphere");
    with diagnose (auto's default), ``verdict``, ``reason``, flatness, thickness, cells_hit,
    cells_total, residual_rms, residual_relative, radius, noise_sigma,
    condition, disagreement, heading_rms_deg).

Warns
-----
CalibrationWarning
    When a calibration is returned for samples that span a single plane
    (verdict "degenerate"): it is determined only near the recorded attitudes.

Raises
------
CalibrationError
    (a ValueError) when the core cannot calibrate: too few samples, NaN or
    infinity, degenerate data (a line, a plane), no ellipsoid, an option out
    of range. ``.code`` names the reason.
ValueError, TypeError
    For an unknown method or option, a wrong shape (expected (N, 3)) or a
    non-real dtype.

Examples
--------
>>> cal = magcal.fit(samples)                # method="auto"
>>> cal.diagnostics["verdict"], cal.diagnostics["reason"]
('good', 'good: 26 of 26 direction cells hit, ...')
>>> cal = magcal.fit(samples, "ga")          # the paper's GA, Table 1
>>> cal = magcal.fit(samples, "ga", preset="fast", field=48.5)
>>> cal = magcal.fit(samples, "plane", plane=(0, 0, 1))
"""


fit.__doc__ = _fit_doc()
