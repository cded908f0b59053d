"""Numba's on-disk cache of dem_kernel, in a folder keyed by the kernel's own source.

Numba decides whether a cached function is still valid from its own source file alone
(its modification time and size): a kernel compiled with functions inlined or called
from other files — ``relax_batch`` in ``batch_kernels.py`` runs the contact law of
``integrate.py`` — is loaded unchanged after those files were edited, and runs the old
code. So the cache of this package lives in a folder named after a hash of all its
sources: any change to any of them starts a fresh cache (compiled once, as after a
clean install), an unchanged checkout keeps loading the cached kernels.

The folder is ``$NUMBA_CACHE_DIR/numba-<key>`` when ``NUMBA_CACHE_DIR`` is set (as
``scripts/in-env`` and the Dockerfile do), else ``dem_kernel/__pycache__/numba-<key>``
beside the sources (``~/.cache/fe2dem/numba-<key>`` where that is not writable). Folders
of other keys that have not been used for ``STALE_DAYS`` days are removed.
:func:`use_keyed_cache` runs when ``dem_kernel`` is imported, before any kernel is
defined (Numba picks a function's cache folder when it is decorated).
"""
from __future__ import annotations

import hashlib
import os
import shutil
import time
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
PREFIX = "numba-"
#: keyed cache folders of other sources unused for this long are removed
STALE_DAYS = 7.0


def source_key(package: Path = PACKAGE) -> str:
    """16 hex digits of the SHA-256 of the package's ``*.py`` files (names and
    contents, in name order)."""
    h = hashlib.sha256()
    for path in sorted(package.glob("*.py")):
        h.update(path.name.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK)


def cache_root(env: dict | None = None) -> Path | None:
    """The folder that holds the keyed cache folders (see the module doc), or None
    when none is writable (Numba then caches as it would by itself)."""
    env = os.environ if env is None else env
    candidates = [Path(env["NUMBA_CACHE_DIR"])] if env.get("NUMBA_CACHE_DIR") else []
    candidates += [PACKAGE / "__pycache__", Path.home() / ".cache" / "fe2dem"]
    return next((c for c in candidates if _writable(c)), None)


def prune(root: Path, keep: str, now: float | None = None) -> list[Path]:
    """Remove the keyed folders under ``root`` other than ``keep`` whose last use is
    more than ``STALE_DAYS`` old; returns those removed."""
    now = time.time() if now is None else now
    removed = []
    for folder in root.glob(PREFIX + "*"):
        if folder.name == keep or not folder.is_dir():
            continue
        try:
            if now - folder.stat().st_mtime > STALE_DAYS * 86400.0:
                shutil.rmtree(folder, ignore_errors=True)
                removed.append(folder)
        except OSError:
            pass
    return removed


def use_keyed_cache() -> Path | None:
    """Point ``numba.config.CACHE_DIR`` at this source's keyed folder; returns it (None:
    no writable place, Numba's own choice stays)."""
    import numba

    root = cache_root()
    if root is None:
        return None
    name = PREFIX + source_key()
    folder = root / name
    if not _writable(folder):
        return None
    os.utime(folder)                 # its last use, for prune() of other checkouts' runs
    prune(root, name)
    numba.config.CACHE_DIR = str(folder)
    return folder
