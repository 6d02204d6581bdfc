"""twospeed: nonlinear dynamics of a helicopter two-speed transmission in low-gear mode.

Two spur gear pairs joined by shafts and a one-way (sprag) clutch, after the
seed paper, as specified in ``docs/model.md``: parameters from gear geometry,
equations of motion, a compiled fixed-step RK4 integrator, frequency sweeps with
continuation, metrics, linear eigen-analysis and plots.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from ._numba_cache import use_package_cache

use_package_cache()  # numba's cache keyed by the kernels' sources, wherever they sit (an FMU's copy included)

# after the cache is set: these modules compile (or load) their numba kernels
from .eigen import Modes, modes  # noqa: E402
from .parameters import Derived, Parameters, load_toml, save_toml  # noqa: E402
from .results import StudyResult, SweepResult  # noqa: E402
from .sweep import IntegrationError, SweepSettings, study, sweep, sweep_both  # noqa: E402

try:
    __version__ = version("twospeed")
except PackageNotFoundError:  # running from a source tree (e.g. the FMU's resources copy)
    __version__ = "0.1.0"

__all__ = [
    "Parameters", "Derived", "load_toml", "save_toml",
    "Modes", "modes",
    "SweepSettings", "SweepResult", "StudyResult", "IntegrationError",
    "sweep", "sweep_both", "study",
    "__version__",
]
