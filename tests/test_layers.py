"""The package's layers, read from the source: each imports only from the layers below it, without circles.

docs/architecture.md draws them. Every import counts, at module level, inside
a function (lazy) or under ``TYPE_CHECKING``: a circle held together by a lazy
import is still a circle. Names with a leading underscore stay in their module,
except between the modules of the compiled core (``twospeed/core/``), which
share their inlined helpers; ``fmu_src/`` uses public names only.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "twospeed"

#: Layers from the bottom up; a module may import from its own layer and the ones before it.
LAYERS: tuple[str, ...] = ("model", "core", "analysis", "plotting", "cosim", "cli", "package")


def layer_of(module: str) -> str:
    """The layer of a module of the package (dotted name)."""
    parts = module.split(".")
    if parts == ["twospeed"]:
        return "package"  # the public face: re-exports from every layer
    head = parts[1]
    if head == "__main__":
        return "cli"
    assert head in LAYERS, f"{module} belongs to no layer; add its folder to LAYERS and docs/architecture.md"
    return head


@dataclass(frozen=True)
class Import:
    source: str
    """The importing module (dotted)."""
    target: str
    """The imported module (dotted): a submodule where the name is one, else the module the name is taken from."""
    names: tuple[str, ...]
    """Names taken from target (empty for a module import)."""
    line: int


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(dotted: str) -> bool:
    path = ROOT.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imports_of(path: Path) -> Iterator[Import]:
    """Every import of twospeed modules in the file, relative ones resolved."""
    source = module_name(path)
    package = source if path.name == "__init__.py" else source.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "twospeed":
                    yield Import(source, alias.name, (), node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "twospeed":
                continue
            plain = []
            for alias in node.names:
                if is_module(f"{target}.{alias.name}"):
                    yield Import(source, f"{target}.{alias.name}", (), node.lineno)
                else:
                    plain.append(alias.name)
            if plain:
                yield Import(source, target, tuple(plain), node.lineno)


def package_files() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "_numba_cache" not in p.parts)


ALL_IMPORTS = [imp for path in package_files() for imp in imports_of(path)]


def test_every_module_has_a_layer():
    for path in package_files():
        layer_of(module_name(path))


def test_layers_import_only_downwards():
    upward = [f"{i.source} ({layer_of(i.source)}) line {i.line} imports {i.target} ({layer_of(i.target)})"
              for i in ALL_IMPORTS if LAYERS.index(layer_of(i.target)) > LAYERS.index(layer_of(i.source))]
    assert not upward, "imports against the layer order:\n" + "\n".join(upward)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_no_import_circles():
    edges: dict[str, set[str]] = {}
    for i in ALL_IMPORTS:
        if i.target != i.source:
            edges.setdefault(i.source, set()).add(i.target)
    assert _cycles(edges) == []


def test_cycle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _private(i: Import) -> list[str]:
    names = [n for n in i.names if n.startswith("_") and not n.startswith("__")]
    leaf = i.target.rpartition(".")[2]
    if not i.names and leaf.startswith("_") and not leaf.startswith("__"):
        names.append(leaf)
    return names


def test_private_names_stay_in_their_module():
    inside_core = "twospeed.core"
    crossing = [f"{i.source} line {i.line}: {', '.join(_private(i))} of {i.target}" for i in ALL_IMPORTS
                if _private(i) and not (i.source.startswith(inside_core) and i.target.startswith(inside_core))]
    assert not crossing, "private names imported across modules:\n" + "\n".join(crossing)


@pytest.mark.parametrize("path", sorted((ROOT / "fmu_src").glob("*.py")), ids=lambda p: p.name)
def test_fmu_sources_use_the_public_api(path):
    tree = ast.parse(path.read_text())
    private = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("twospeed"):
            parts = node.module.split(".") + [a.name for a in node.names]
            private += [f"line {node.lineno}: {node.module}: {p}" for p in parts
                        if p.startswith("_") and not p.startswith("__")]
    assert not private, f"{path.name} imports private names of the library:\n" + "\n".join(private)
