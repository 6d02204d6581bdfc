"""twospeed: nonlinear dynamics of a helicopter two-speed transmission in low-gear mode.

Two spur gear pairs joined by shafts and a one-way (sprag) clutch, after the
seed paper, as specified in ``docs/model.md``: parameters from gear geometry,
equations of motion, a compiled fixed-step RK4 integrator, frequency sweeps with
continuation, metrics, linear eigen-analysis and plots.
"""

from __future__ import annotations

from typing import Any

from .core.numba_cache import use_package_cache

use_package_cache()  # numba's cache keyed by the kernels' sources, wherever they sit (an FMU's copy included)

# after the cache is set: these modules compile (or load) their numba kernels
from .analysis.point_runner import IntegrationError  # noqa: E402
from .analysis.protocol import SweepSettings  # noqa: E402
from .analysis.results import StudyResult, SweepResult, library_version  # noqa: E402
from .analysis.sweep import study, sweep, sweep_both  # noqa: E402
from .model.eigen import Modes, modes  # noqa: E402
from .model.parameters import Derived, Parameters, load_toml, save_toml  # noqa: E402


def __getattr__(name: str) -> Any:
    """``__version__`` on first use (:func:`twospeed.analysis.results.library_version`)."""
    if name != "__version__":
        raise AttributeError(f"module 'twospeed' has no attribute {name!r}")
    return library_version()


__all__ = [
    "Parameters", "Derived", "load_toml", "save_toml",
    "Modes", "modes",
    "SweepSettings", "SweepResult", "StudyResult", "IntegrationError",
    "sweep", "sweep_both", "study",
    "__version__",
]
