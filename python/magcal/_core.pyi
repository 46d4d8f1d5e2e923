"""Type stubs of the C++ extension magcal._core (pybind11).

tests/python/test_stubs.py checks that these names, parameters, defaults and
return types match the compiled module.
"""


import numpy as np
import numpy.typing as npt

from ._errors import CalibrationError as CalibrationError

__version__: str
openmp: bool
native: bool

class GaSettings:
    """Options of the genetic plane search (C++ magcal::GaSettings)."""

    generations: int
    population: int
    crossover: float
    mutation: float
    temperature: float
    final_temperature_ratio: float
    final_mutation_ratio: float
    mutation_sigma: float
    mutation_sigma_final: float
    tournament: int
    seed: int
    threads: int
    def __init__(self) -> None: ...
    @staticmethod
    def paper() -> GaSettings: ...
    @staticmethod
    def fast() -> GaSettings: ...
    def validate(self) -> None: ...

class FitReport:
    """What a C++ fit returned (magcal::FitReport), in float64."""

    @property
    def G(self) -> npt.NDArray[np.float64]: ...
    @property
    def b(self) -> npt.NDArray[np.float64]: ...
    @property
    def field(self) -> float: ...
    @property
    def plane_normal(self) -> npt.NDArray[np.float64]: ...
    @property
    def lambda_(self) -> float: ...
    @property
    def k(self) -> npt.NDArray[np.float64]: ...
    @property
    def n_samples(self) -> int: ...
    @property
    def norm_mean(self) -> float: ...
    @property
    def norm_std(self) -> float: ...
    @property
    def norm_spread(self) -> float: ...
    @property
    def norm_exact(self) -> bool: ...
    @property
    def fitness_history(self) -> list[float]: ...
    @property
    def ga_evaluations(self) -> int: ...
    @property
    def ga_fitness(self) -> float: ...
    @property
    def dtype(self) -> str: ...
    @property
    def verdict(self) -> str: ...
    @property
    def reason(self) -> str: ...
    @property
    def diagnosis(self) -> dict[str, float]: ...
    @property
    def model(self) -> str: ...
    @property
    def polished(self) -> bool: ...
    @property
    def noise_frame(self) -> str: ...
    @property
    def noise_frame_tested(self) -> bool: ...
    @property
    def sensor_cost(self) -> float: ...
    @property
    def field_cost(self) -> float: ...
    @property
    def noise_frame_log_lr(self) -> float: ...
    @property
    def noise_frame_z(self) -> float: ...

def fit_plane(
    samples: npt.ArrayLike,
    normal: npt.ArrayLike = (0.0, 0.0, 1.0),
    *,
    field: float = 1.0,
    path: str = "fast",
    dtype: str = "float64",
) -> FitReport: ...
def fit_ga(
    samples: npt.ArrayLike,
    settings: GaSettings,
    *,
    field: float = 1.0,
    path: str = "fast",
    dtype: str = "float64",
) -> FitReport: ...
def fit_method(
    samples: npt.ArrayLike,
    method: str,
    *,
    settings: GaSettings | None = None,
    field: float = 1.0,
    path: str = "fast",
    quality: str = "sampson",
    als_noise_sigma: float = 0.0,
    als_max_evaluations: int = 200,
    refine: bool = False,
    refine_max_iterations: int = 100,
    refine_tolerance: float = 1e-10,
    refine_initial_damping: float = 0.0001,
    refine_distance: str = "sampson",
    select_noise_frame: bool = True,
    refuse_planar: bool = True,
    diagnose: bool = False,
    dtype: str = "float64",
) -> FitReport: ...
def fit_reduced_2d(samples: npt.ArrayLike, *, field: float = 1.0, dtype: str = "float64") -> dict: ...
def check_not_planar(samples: npt.ArrayLike, *, dtype: str = "float64") -> str | None: ...
def plane_lambda(
    samples: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    path: str = "fast",
    dtype: str = "float64",
) -> npt.NDArray[np.float64]: ...
def _bench_plane_lambda(
    samples: npt.ArrayLike,
    normals: npt.ArrayLike,
    *,
    repeats: int = 5,
    dtype: str = "float64",
) -> list[float]: ...
def apply(G: npt.ArrayLike, b: npt.ArrayLike, samples: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def heading(
    mag: npt.ArrayLike,
    accel: npt.ArrayLike | None = None,
    *,
    declination: float = 0.0,
) -> npt.NDArray[np.float64]: ...
def _sample_view(samples: npt.ArrayLike) -> tuple[str, bool]: ...
