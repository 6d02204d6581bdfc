"""twospeed: nonlinear dynamics of a helicopter two-speed transmission in low-gear mode.

Two spur gear pairs joined by shafts and a one-way (sprag) clutch, after the
seed paper, as specified in ``docs/model.md``: parameters from gear geometry,
equations of motion, a compiled fixed-step RK4 integrator, frequency sweeps with
continuation, metrics, linear eigen-analysis and plots.
"""

from __future__ import annotations

import importlib
from typing import Any

from .core.numba_cache import package_cache

# every module with kernels is first imported here, where numba files them in the package's own cache (keyed by
# the kernels' sources, wherever they sit: an FMU's copy included)
with package_cache():
    from .analysis.point_runner import IntegrationError
    from .analysis.protocol import SweepSettings
    from .analysis.results import StudyResult, SweepResult, library_version
    from .analysis.sweep import study, sweep, sweep_both
    importlib.import_module(".core.drive", __name__)  # the FMU kernel
    from .model.eigen import Modes, modes
    from .model.parameters import Derived, Parameters, load_toml, save_toml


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
