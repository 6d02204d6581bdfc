"""twospeed: nonlinear dynamics of a helicopter two-speed transmission in low-gear mode.

Two spur gear pairs joined by shafts and a one-way (sprag) clutch, after the
seed paper, as specified in ``docs/model.md``: parameters from gear geometry,
equations of motion, a compiled fixed-step RK4 integrator, frequency sweeps with
continuation, metrics, linear eigen-analysis and plots.
"""

from __future__ import annotations

import ast
import hashlib
import os
import re
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

_KERNEL_DECORATOR = re.compile(r"^\s*@(numba\.)?(njit|jit)\b", re.MULTILINE)


def _kernel_sources(package: Path) -> list[Path]:
    """The modules a compiled kernel depends on: those that define kernels and, transitively, the package
    modules they import (numba freezes imported functions and constants into the compiled code)."""
    pending = [path for path in package.rglob("*.py") if _KERNEL_DECORATOR.search(path.read_text())]
    seen: set[Path] = set()
    while pending:
        path = pending.pop()
        if path in seen:
            continue
        seen.add(path)
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or node.level == 0:
                continue
            base = path.parents[node.level - 1]
            if node.module:
                target = base.joinpath(*node.module.split("."))
                candidates = [target.with_suffix(".py"), target / "__init__.py"]
            else:
                candidates = [base / f"{alias.name}.py" for alias in node.names] + [base / "__init__.py"]
            pending += [c for c in candidates if c.is_file() and c not in seen]
    return sorted(seen)


def _use_source_keyed_numba_cache() -> None:
    """Point numba's on-disk cache at a folder keyed by the hash of the kernels' sources.

    numba checks a cached function against its own file only: a kernel that
    inlines functions of another module would otherwise keep running the old
    code after that module changed. The key covers the kernel modules and what
    they import, so editing the command line, plots or scenario runner keeps the
    compiled kernels. A user-set NUMBA_CACHE_DIR is respected.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    digest = hashlib.sha256()
    package = Path(__file__).parent
    for source in _kernel_sources(package):
        digest.update(source.relative_to(package).as_posix().encode())
        digest.update(source.read_bytes())
    import numba

    numba.config.CACHE_DIR = str(Path.home() / ".cache" / "twospeed" / "numba" / digest.hexdigest()[:16])


_use_source_keyed_numba_cache()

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
