"""Where numba keeps the compiled kernels: one directory per state of dsph's sources.

numba's `cache=True` checks only the source file of the function it compiles, not the files of
the functions inlined into it: after an edit of `physics/kernels.py` the cached pair loops of
`physics/surface_stress.py` would go on running the old kernel, silently. Keying the cache
directory by a digest of every source file of the package makes any edit (or an upgrade)
recompile everything once.

The directory is base / dsph-<digest>, base being $NUMBA_CACHE_DIR if set, else
$XDG_CACHE_HOME/dsph-numba (~/.cache/dsph-numba). The base may be shared with other projects
(a cluster's common numba cache), so dsph removes only directories it made itself: named
dsph-<16 hex digits>, holding its marker file, unused for 30 days.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import time
from pathlib import Path

_UNUSED_DAYS = 30
_OWN_NAME = re.compile(r"^dsph-[0-9a-f]{16}$")
MARKER = ".dsph-numba-cache"  # written into every directory dsph makes


def source_digest(package_dir: Path) -> str:
    """Digest of the names and contents of all .py files below package_dir."""
    h = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        h.update(str(path.relative_to(package_dir)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_base() -> Path:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "dsph-numba"


def made_by_dsph(path: Path) -> bool:
    """A directory this module created: its name and its marker say so."""
    return (_OWN_NAME.match(path.name) is not None and path.is_dir() and not path.is_symlink()
            and (path / MARKER).is_file())


def _prune(base: Path, keep: Path) -> None:
    cutoff = time.time() - _UNUSED_DAYS * 86400
    for old in base.iterdir():
        try:
            if old != keep and made_by_dsph(old) and old.stat().st_mtime < cutoff:
                shutil.rmtree(old, ignore_errors=True)
        except OSError:  # another process removed it first
            pass


def configure(package_dir: Path) -> Path | None:
    """Point numba's cache at base / dsph-<digest> (before any cached function is defined);
    None if there is no writable place (numba then falls back to its own locations)."""
    import numba

    try:
        base = cache_base()  # RuntimeError: no home directory to be found
        path = base / f"dsph-{source_digest(package_dir)}"
        path.mkdir(parents=True, exist_ok=True)
        (path / MARKER).touch()
        os.utime(path)  # marks it used, for the pruning of other digests
        _prune(base, path)
    except (OSError, RuntimeError):
        return None
    numba.config.CACHE_DIR = str(path)
    return path
