"""Module names of its own for each FMU: FMUs of any build, in any order, share one host process.

A pythonfmu FMU runs in its host's interpreter, where a module is imported once
per *name*: the first FMU that imports ``twospeed`` (or ``pythonfmu``, or its
slave module) decides what every later FMU of that process gets under the same
name, even after its extraction folder was deleted. So each FMU's top-level
modules (the slave, ``twospeed_fmi_support``, pythonfmu's Python side and the
``twospeed`` package copy) are carried as ``<name>_<digest>``, the digest being
that of the FMU's whole Python payload before renaming. Two FMU files share
modules only when their payloads are byte-identical (the same FMU extracted
twice), and then they import the same modules in full at their first
instantiation. The host's own ``twospeed`` and ``pythonfmu`` are never touched.

The package and pythonfmu use relative imports inside; the absolute imports of
the renamed names (in the slaves, the support module, pythonfmu's command-line
helpers) are rewritten at their exact positions in the source, found with
:mod:`ast`. ``import X`` becomes ``import X_<digest> as X``, so names bound in
the module stay the same.
"""

from __future__ import annotations

import ast
import hashlib
import shutil
from collections.abc import Mapping
from pathlib import Path

__all__ = ["DIGEST_LENGTH", "payload_digest", "isolated_names", "rewrite_imports", "stage_isolated"]

#: hex digits of the payload digest in every module name (48 bits: no collision among a host's FMUs)
DIGEST_LENGTH = 12


def _payload_files(source: Path) -> list[Path]:
    """The files a top-level module brings: the file itself, or a package folder's files (no bytecode)."""
    if source.is_file():
        return [source]
    return sorted(p for p in source.rglob("*") if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")


def payload_digest(modules: Mapping[str, Path]) -> str:
    """sha256 (first DIGEST_LENGTH hex digits) over the top-level modules' names, relative paths and contents."""
    digest = hashlib.sha256()
    for name in sorted(modules):
        source = modules[name]
        for path in _payload_files(source):
            relative = path.relative_to(source).as_posix() if source.is_dir() else ""
            digest.update(f"{name}/{relative}\0".encode() + path.read_bytes() + b"\0")
    return digest.hexdigest()[:DIGEST_LENGTH]


def isolated_names(modules: Mapping[str, Path]) -> dict[str, str]:
    """Top-level module name -> the FMU's own name for it, ``<name>_<payload digest>``."""
    digest = payload_digest(modules)
    return {name: f"{name}_{digest}" for name in modules}


def rewrite_imports(source: str, renames: Mapping[str, str]) -> str:
    """The source with every absolute import of a renamed top-level module pointing at its new name.

    ``from X.a import b`` -> ``from X_d.a import b``; ``import X`` -> ``import X_d as X``;
    ``import X as y`` -> ``import X_d as y``. ``import X.a`` (which binds ``X``) is refused: write it
    ``from X import a``.
    """
    lines = source.encode().splitlines(keepends=True)
    edits: list[tuple[int, int, int, bytes]] = []  # (line index, start byte, end byte, replacement)
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            head = node.module.split(".")[0]
            if head in renames:
                line = lines[node.lineno - 1]
                start = line.index(b"from", node.col_offset) + len(b"from")
                start = line.index(head.encode(), start)
                edits.append((node.lineno - 1, start, start + len(head), renames[head].encode()))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                head = alias.name.split(".")[0]
                if head not in renames:
                    continue
                if alias.asname is None and "." in alias.name:
                    raise ValueError(f"line {alias.lineno}: 'import {alias.name}' binds {head!r}; "
                                     f"write 'from {alias.name.rsplit('.', 1)[0]} import ...' instead")
                new = renames[head] + alias.name[len(head):]
                if alias.asname is None:
                    new += f" as {head}"
                end = alias.col_offset + len(alias.name.encode())
                edits.append((alias.lineno - 1, alias.col_offset, end, new.encode()))
    for index, start, end, replacement in sorted(edits, reverse=True):
        lines[index] = lines[index][:start] + replacement + lines[index][end:]
    return b"".join(lines).decode()


def stage_isolated(modules: Mapping[str, Path], dest: Path) -> dict[str, str]:
    """Copy each top-level module (a ``.py`` file or a package folder) into ``dest`` under its isolated name,
    every Python file's imports rewritten; returns the renames (see :func:`isolated_names`)."""
    renames = isolated_names(modules)
    for name, source in modules.items():
        target = dest / (renames[name] + (".py" if source.is_file() else ""))
        for path in _payload_files(source):
            out = target if source.is_file() else target / path.relative_to(source)
            out.parent.mkdir(parents=True, exist_ok=True)
            if path.suffix == ".py":
                out.write_text(rewrite_imports(path.read_text(), renames))
            else:
                shutil.copyfile(path, out)
    return renames
