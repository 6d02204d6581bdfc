"""Re-vendor an export library from an upstream release and reapply our patch series, patch by patch.

    python buildtools/revendor.py pythonfmu 0.6.9            # the FMI 2.0 library, from PyPI's sdist
    python buildtools/revendor.py pythonfmu3 0.3.5 --check   # only report which patches still apply
    python buildtools/revendor.py pythonfmu3 0.3.5 --sdist pythonfmu3-0.3.5.tar.gz

The release's source distribution (``pip download --no-binary :all:``, or ``--sdist``) is unpacked, its
export-library folder becomes the new pristine tree (``buildtools/<tree>/``, the folder's files less the build
scripts, with the sdist's LICENSE; our PROVENANCE.md stays), and every patch of ``buildtools/patches/<tree>/`` is
applied to a copy of it in order. Each patch is reported as applying or not, with patch-ng's reason (the file,
the hunk, the line expected and found); a patch that does not apply is left out and the next ones are tried on
the tree without it. ``upstream.json`` beside the patches records the release and its sdist's sha256.

Exit code 0 if every patch applies, 1 if one does not (the tree is still written: re-cut those patches against
it, see buildtools/README.md), 2 for bad arguments or a release without export-library sources.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pythonfmu_export  # this script's folder is on sys.path: the build's patch applier

HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Library:
    """An export library we vendor: its pristine tree here and the folder of the sdist it comes from."""

    package: str
    tree: str
    sdist_folder: str
    #: files of the sdist folder we do not vendor (the build runs cmake itself)
    left_out: tuple[str, ...] = ("build_unix.sh", "build_win.sh")


LIBRARIES = {
    "pythonfmu": Library("pythonfmu", "pythonfmu-export", "pythonfmu/pythonfmu-export"),
    "pythonfmu3": Library("pythonfmu3", "pythonfmu3-export", "pythonfmu3/pythonfmu-export"),
}
RECORD_NAME = "upstream.json"


class RevendorError(RuntimeError):
    """The release cannot be vendored (no sdist, no export-library sources in it)."""


def download_sdist(package: str, version: str, dest: Path) -> Path:
    """The release's source distribution from the package index, by pip."""
    proc = subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", ":all:",
                           "--disable-pip-version-check", "-q", "-d", str(dest), f"{package}=={version}"],
                          capture_output=True, text=True)
    found = sorted(dest.glob(f"{package}-{version}.tar.gz"))
    if proc.returncode != 0 or not found:
        raise RevendorError(f"pip download of the sdist of {package}=={version} failed (exit code "
                            f"{proc.returncode}): {proc.stderr.strip()[-600:]}")
    return found[0]


def unpack_pristine(library: Library, sdist: Path, work: Path) -> Path:
    """The export-library folder of the sdist, as we vendor it, in ``work/<tree>``."""
    with tarfile.open(sdist) as archive:
        archive.extractall(work / "sdist", filter="data")
    tops = [p for p in (work / "sdist").iterdir() if p.is_dir()]
    folder = tops[0] / library.sdist_folder if len(tops) == 1 else None
    if folder is None or not (folder / "CMakeLists.txt").is_file():
        raise RevendorError(f"{sdist.name} has no {library.sdist_folder}/ with a CMakeLists.txt: this release "
                            f"ships no export-library C++ sources to vendor")
    tree = work / library.tree
    shutil.copytree(folder, tree, ignore=shutil.ignore_patterns(*library.left_out))
    shutil.copy2(tops[0] / "LICENSE", tree / "LICENSE")
    return tree


def reapply(tree: Path, patch_dir: Path, work: Path) -> dict[str, str | None]:
    """Apply the series to a copy of ``tree``, patch by patch: patch name -> None if it applies, else why not."""
    results: dict[str, str | None] = {}
    current = work / "patched"
    shutil.copytree(tree, current)
    for patch in pythonfmu_export.series(patch_dir):
        attempt = work / f"attempt-{patch.name}"
        shutil.copytree(current, attempt)
        try:
            pythonfmu_export.apply_patch(patch, attempt)
        except pythonfmu_export.PatchSeriesError as exc:
            results[patch.name] = "\n    ".join(exc.reasons)
            continue
        results[patch.name] = None
        current = attempt
    return results


def install_pristine(tree: Path, dest: Path) -> None:
    """Replace ``dest``'s upstream files by ``tree`` (bytes and permissions); our files (PROVENANCE.md) stay."""
    for path in sorted(dest.rglob("*"), reverse=True):
        if path.is_file() and path.name not in pythonfmu_export.NOT_UPSTREAM:
            path.unlink()
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()
    shutil.copytree(tree, dest, dirs_exist_ok=True)


def sha256_of(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def revendor(library: Library, version: str, *, buildtools: Path = HERE, sdist: Path | None = None,
             check: bool = False) -> dict[str, str | None]:
    """Vendor ``version`` of ``library`` into ``buildtools`` (unless ``check``) and reapply its patch series.

    Prints one line per patch; returns patch name -> None if it applies, else the reason."""
    patch_dir = buildtools / "patches" / library.tree
    with tempfile.TemporaryDirectory(prefix="revendor-") as tmp:
        work = Path(tmp)
        sdist = sdist if sdist is not None else download_sdist(library.package, version, work)
        tree = unpack_pristine(library, sdist, work)
        results = reapply(tree, patch_dir, work)
        for name, why in results.items():
            print(f"{name}: applies" if why is None else f"{name}: DOES NOT APPLY\n    {why}", flush=True)
        if not check:
            install_pristine(tree, buildtools / library.tree)
            record = {"package": library.package, "version": version, "sdist": sdist.name,
                      "sdist_sha256": sha256_of(sdist), "sdist_folder": library.sdist_folder,
                      "left_out": list(library.left_out)}
            (patch_dir / RECORD_NAME).write_text(json.dumps(record, indent=2) + "\n")
    failed = [name for name, why in results.items() if why is not None]
    where = "checked against" if check else "vendored into"
    print(f"{library.package} {version} {where} {buildtools / library.tree}: {len(results) - len(failed)} of "
          f"{len(results)} patches apply" + (f"; re-cut {', '.join(failed)} (buildtools/README.md)" if failed else ""))
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("package", choices=sorted(LIBRARIES), help="the upstream package whose library to vendor")
    parser.add_argument("version", help="its release, e.g. 0.3.5")
    parser.add_argument("--sdist", type=Path, default=None, help="this sdist instead of downloading one")
    parser.add_argument("--check", action="store_true", help="report only; leave buildtools/ as it is")
    parser.add_argument("--buildtools", type=Path, default=HERE, help=f"the folder to vendor into (default {HERE})")
    args = parser.parse_args(argv)
    if args.sdist is not None and not args.sdist.is_file():
        print(f"error: --sdist {args.sdist}: no such file", file=sys.stderr)
        return 2
    try:
        results = revendor(LIBRARIES[args.package], args.version, buildtools=args.buildtools, sdist=args.sdist,
                           check=args.check)
    except (RevendorError, pythonfmu_export.ExportBuildError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0 if all(why is None for why in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
