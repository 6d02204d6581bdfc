"""The architecture page and the repository maps name only what exists: paths, modules and functions."""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "docs/README.md", "docs/architecture.md")
FILE_SUFFIXES = (".md", ".py", ".toml", ".png", ".txt", ".csv", ".json", ".c", ".fmu")
LAYER_PREFIX = re.compile(r"^(twospeed\.)?(model|core|analysis|plotting|cosim|cli)\b")


def _quoted(doc: str) -> list[str]:
    return re.findall(r"`([^`\s]+)`", (ROOT / doc).read_text())


def _resolves(dotted: str) -> bool:
    """Whether twospeed.<dotted> is a module, or a name in one."""
    parts = dotted.removeprefix("twospeed.").split(".")
    for cut in range(len(parts), -1, -1):
        name = ".".join(["twospeed", *parts[:cut]])
        try:
            obj = importlib.import_module(name)
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


@pytest.mark.parametrize("doc", DOCS)
def test_every_quoted_path_exists(doc):
    """A quoted path that starts like one of ours (its first part is in the repository root, the document's
    folder or a layer's folder) exists there; outputs (dist/, results/) and patterns are not checked."""
    bases = {ROOT, (ROOT / doc).parent, ROOT / "twospeed", ROOT / "twospeed" / "analysis"}
    ours = {child.name for base in bases for child in base.iterdir()} - {"dist", "results", ".venv", "build"}
    paths = [q for q in _quoted(doc) if "/" in q and not any(c in q for c in "*<>~$") and q.split("/")[0] in ours]
    missing = [q for q in paths if not any((base / q).exists() for base in bases)]
    assert paths and not missing, f"{doc} names paths that do not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS)
def test_every_quoted_module_or_function_exists(doc):
    names = [q.rstrip("()") for q in _quoted(doc)
             if LAYER_PREFIX.match(q) and "." in q and "/" not in q and not q.endswith(FILE_SUFFIXES)]
    missing = [n for n in names if not _resolves(n)]
    assert names and not missing, f"{doc} names modules or functions that do not exist: {missing}"


def _figure_script():
    path = ROOT / "docs" / "make_architecture_figure.py"
    spec = importlib.util.spec_from_file_location("make_architecture_figure", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_architecture_figure_names_real_modules_and_every_layer():
    figure = _figure_script()
    assert figure.missing_paths() == []
    drawn = {name.rstrip("/").removesuffix(".py") for name, *_ in figure.LAYERS}
    layers = {p.stem for p in (ROOT / "twospeed").iterdir()
              if (p.is_dir() and p.name != "__pycache__") or p.name in ("plotting.py", "cli.py")}
    assert drawn == layers
