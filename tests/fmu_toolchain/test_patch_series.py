"""The export libraries as pristine upstream trees plus numbered patch series (buildtools/patches/).

The series applies in order to a copy of each pristine tree; a patch that does not apply is named by the build and
by the re-vendoring command; re-vendoring the vendored release reproduces the tree bit for bit. The library built
from the patched tree is the one every FMU test runs (tests/fmu/, the fixtures here).
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
BUILDTOOLS = REPO_ROOT / "buildtools"
REVENDOR = BUILDTOOLS / "revendor.py"
#: pristine tree -> its upstream package
TREES = {"pythonfmu-export": "pythonfmu", "pythonfmu3-export": "pythonfmu3"}


def _load(stem: str):
    name = f"twospeed_buildtools_{stem}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, BUILDTOOLS / f"{stem}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def _files(tree: Path) -> dict[str, bytes]:
    return {p.relative_to(tree).as_posix(): p.read_bytes() for p in sorted(tree.rglob("*")) if p.is_file()}


def _revendor(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REVENDOR), *args], capture_output=True, text=True, timeout=600)


def _sdist_of(tree: Path, package: str, version: str, dest: Path, *, with_sources: bool = True) -> Path:
    """A source distribution laid out as upstream's (``<package>-<version>/<package>/pythonfmu-export/``)."""
    top = dest / f"{package}-{version}"
    if with_sources:
        shutil.copytree(tree, top / package / "pythonfmu-export", ignore=shutil.ignore_patterns("PROVENANCE.md",
                                                                                             "LICENSE"))
    top.mkdir(parents=True, exist_ok=True)
    shutil.copy2(tree / "LICENSE", top / "LICENSE")
    sdist = dest / f"{package}-{version}.tar.gz"
    with tarfile.open(sdist, "w:gz") as archive:
        archive.add(top, arcname=top.name)
    return sdist


@pytest.mark.parametrize("tree", sorted(TREES))
def test_each_patch_is_one_numbered_fix_with_its_reason(tree: str) -> None:
    export = _load("pythonfmu_export")
    patches = export.series(export.PATCHES_DIR / tree)
    assert len(patches) >= 10
    for patch in patches:
        text = patch.read_text()
        header, _, diff = text.partition("\ndiff --git ")
        subject = re.search(r"^Subject: (.+)$", header, re.MULTILINE)
        assert subject is not None and diff, f"{patch.name}: not a format-patch file with a diff"
        reason = header[subject.end():].strip()
        assert len(reason.split()) >= 30, f"{patch.name}: its header does not say why ({reason!r})"
        # paths relative to the pristine tree: the series applies to the tree itself
        assert not re.search(r"^\+\+\+ b/(buildtools|pythonfmu)", diff, re.MULTILINE), patch.name


@pytest.mark.parametrize("tree", sorted(TREES))
def test_series_applies_to_a_copy_of_the_pristine_tree_and_only_once(tree: str, tmp_path: Path) -> None:
    export = _load("pythonfmu_export")
    pristine = BUILDTOOLS / tree
    before = _files(pristine)
    patches = export.patched_tree(pristine, export.PATCHES_DIR / tree, tmp_path / tree)
    patched = _files(tmp_path / tree)
    assert _files(pristine) == before  # the pristine tree is never written
    assert "PROVENANCE.md" not in patched and patched["LICENSE"] == before["LICENSE"]
    assert [name for name, data in before.items() if name in patched and patched[name] != data]  # patched
    # a second pass finds every change already there: the first patch is refused, not skipped silently
    with pytest.raises(export.PatchSeriesError, match=re.escape(patches[0].name)):
        export.apply_patch(patches[0], tmp_path / tree)


def test_the_build_names_the_patch_that_does_not_apply(tmp_path: Path) -> None:
    export = _load("pythonfmu_export")
    changed = tmp_path / "pythonfmu-export"  # the name selects the series of buildtools/patches/
    shutil.copytree(export.SOURCE_DIR, changed)
    source = changed / "src" / "pythonfmu" / "PySlaveInstance.cpp"
    text = source.read_text()
    assert text.count("std::shared_ptr<PyState> pyState{};") == 1
    source.write_text(text.replace("std::shared_ptr<PyState> pyState{};", "std::shared_ptr<PyState> pyState;"))
    exit_crash = next(p.name for p in export.PATCHES_DIR.joinpath("pythonfmu-export").glob("0003-*.patch"))
    with pytest.raises(export.ExportBuildError, match=re.escape(exit_crash)) as failure:
        export.fixed_export_library(tmp_path / "cache", source_dir=changed)
    assert "PySlaveInstance.cpp" in str(failure.value)
    assert not list((tmp_path / "cache").glob("lib-*/*.so"))


def test_revendor_reports_each_patch_that_no_longer_applies(tmp_path: Path) -> None:
    # a "newer release" whose exit-crash line changed: only that patch fails, the others still apply
    tree = tmp_path / "release"
    shutil.copytree(BUILDTOOLS / "pythonfmu-export", tree)
    source = tree / "src" / "pythonfmu" / "PySlaveInstance.cpp"
    source.write_text(source.read_text().replace("std::shared_ptr<PyState> pyState{};",
                                                 "static std::shared_ptr<PyState> pyState{};"))
    sdist = _sdist_of(tree, "pythonfmu", "9.9.9", tmp_path / "dist")
    proc = _revendor("pythonfmu", "9.9.9", "--sdist", str(sdist), "--check")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    lines = [line for line in proc.stdout.splitlines() if re.match(r"^\d{4}-", line)]
    assert len(lines) == len(list((BUILDTOOLS / "patches" / "pythonfmu-export").glob("*.patch")))
    failed = [line for line in lines if "DOES NOT APPLY" in line]
    assert len(failed) == 1 and failed[0].startswith("0003-"), proc.stdout
    assert "hunk" in proc.stdout and "PySlaveInstance.cpp" in proc.stdout
    assert "10 of 11 patches apply; re-cut 0003-" in proc.stdout


def test_revendor_refuses_a_release_without_export_library_sources(tmp_path: Path) -> None:
    sdist = _sdist_of(BUILDTOOLS / "pythonfmu-export", "pythonfmu", "9.9.9", tmp_path, with_sources=False)
    proc = _revendor("pythonfmu", "9.9.9", "--sdist", str(sdist), "--check")
    assert proc.returncode == 2
    assert "ships no export-library C++ sources" in proc.stderr and "pythonfmu/pythonfmu-export" in proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize("tree", sorted(TREES))
def test_revendoring_the_vendored_release_reproduces_the_tree_bit_for_bit(tree: str, tmp_path: Path) -> None:
    """Downloads the recorded release's sdist from the package index (pip), as a developer's upgrade would."""
    copy = tmp_path / "buildtools"
    shutil.copytree(BUILDTOOLS, copy, ignore=shutil.ignore_patterns("__pycache__"))
    record = json.loads((BUILDTOOLS / "patches" / tree / "upstream.json").read_text())
    (copy / tree / "src" / "stale-file.txt").write_text("not upstream\n")  # removed by re-vendoring
    proc = _revendor(TREES[tree], record["version"], "--buildtools", str(copy))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert _files(copy / tree) == _files(BUILDTOOLS / tree)
    assert json.loads((copy / "patches" / tree / "upstream.json").read_text()) == record
