"""twospeed/core/numba_cache.py: our kernels cache in our folder, and nothing else of numba's changes.

Each check runs in a fresh interpreter (numba picks a function's cache locator once, when it is decorated).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from twospeed.core.numba_cache import PACKAGE_ROOT, sources_digest

_PROBE = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[1])
    import numba.core.caching as caching, numba.core.config as config
    before = {"cache_dir": config.CACHE_DIR, "locators": [c.__qualname__ for c in caching.CacheImpl._locator_classes]}
    import host_before
    import twospeed
    imported = sorted(m for m in sys.modules if m.startswith("twospeed."))
    from twospeed.core import drive, kernels
    import host_after
    after = {"cache_dir": config.CACHE_DIR, "locators": [c.__qualname__ for c in caching.CacheImpl._locator_classes]}
    print(json.dumps({"before": before, "after": after,
                      "ours": [next(getattr(m, n) for n in sorted(dir(m)) if hasattr(getattr(m, n), "_cache")
                                    )._cache.cache_path for m in (kernels, drive)],
                      "host": [host_before.f._cache.cache_path, host_after.f._cache.cache_path],
                      "imported": imported}))
""")


def _probe(tmp_path: Path, env: dict[str, str]) -> dict:
    for name in ("host_before", "host_after"):
        (tmp_path / f"{name}.py").write_text("from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return x\n")
    proc = subprocess.run([sys.executable, "-c", _PROBE, str(tmp_path)], capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture()
def clean_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}


def test_our_kernels_cache_in_our_folder_and_the_hosts_where_numba_puts_them(tmp_path: Path, clean_env) -> None:
    report = _probe(tmp_path, clean_env)
    assert report["after"] == report["before"]  # numba.config.CACHE_DIR and numba's locator list untouched
    assert report["before"]["cache_dir"] == ""
    ours = Path.home() / ".cache" / "twospeed" / "numba" / sources_digest() / PACKAGE_ROOT.name / "core"
    assert report["ours"] == [str(ours)] * 2
    assert report["host"] == [str(tmp_path / "__pycache__")] * 2


def test_a_user_set_numba_cache_dir_holds_both(tmp_path: Path, clean_env) -> None:
    folder = tmp_path / "numba-cache"
    report = _probe(tmp_path, {**clean_env, "NUMBA_CACHE_DIR": str(folder)})
    assert report["after"] == report["before"]
    assert report["ours"] == [str(folder / PACKAGE_ROOT.name / "core")] * 2
    assert all(path.startswith(str(folder)) for path in report["host"])


def test_every_kernel_module_is_decorated_inside_the_package_cache(tmp_path: Path, clean_env) -> None:
    """A module with cache=True kernels must be first imported by twospeed/__init__.py (inside package_cache):
    one imported later would cache beside its source, which an FMU's host may delete."""
    report = _probe(tmp_path, clean_env)
    kernel_modules = {".".join(p.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts)
                      for p in PACKAGE_ROOT.rglob("*.py")
                      if "cache=True" in p.read_text() and "_numba_cache" not in p.parts and p.name != "numba_cache.py"}
    assert kernel_modules and kernel_modules <= set(report["imported"])
