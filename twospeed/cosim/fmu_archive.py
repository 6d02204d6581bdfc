"""Atomic rewrite of an FMU archive (a zip file) with some entries replaced, added or dropped.

The build post-processing, the export-library and bootstrap installers and
``twospeed fmu configure`` all edit a few entries of a built FMU. They do it
through :func:`rewrite_archive`: the new archive is written beside the old one
and moved over it, so an interrupted edit never leaves a half-written FMU.
"""

from __future__ import annotations

import os
import tempfile
import time
import zipfile
from collections.abc import Mapping
from pathlib import Path

__all__ = ["rewrite_archive"]


def rewrite_archive(path: str | os.PathLike, changes: Mapping[str, tuple[bytes, int] | None], *,
                    file_mode: int | None = None) -> None:
    """Rewrite the zip at ``path`` atomically: every entry is copied unchanged except those named in ``changes``.

    ``changes[name] = None`` drops the entry; ``(data, unix_mode)`` writes it (deflated, dated now, with that
    permission, e.g. 0o755 for a shared library), replacing an entry of that name or adding one. The file keeps
    its permission bits, or gets ``file_mode``.
    """
    target = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=target.name + ".", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        with zipfile.ZipFile(target) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                if info.filename not in changes:
                    zout.writestr(info, zin.read(info.filename))
            for name, change in changes.items():
                if change is None:
                    continue
                data, unix_mode = change
                entry = zipfile.ZipInfo(name, date_time=time.localtime()[:6])
                entry.compress_type = zipfile.ZIP_DEFLATED
                entry.external_attr = unix_mode << 16
                zout.writestr(entry, data)
        os.chmod(tmp, (target.stat().st_mode & 0o777) if file_mode is None else file_mode)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
