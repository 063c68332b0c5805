"""The numba cache directory follows every source file of the package, so that an edit of an
inlined kernel cannot leave stale compiled callers behind (dsph.numba_cache)."""

import os
import time

import numba

from dsph import numba_cache


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "physics").mkdir(parents=True)
    (pkg / "physics" / "kernels.py").write_text("def f(q):\n    return q\n")
    (pkg / "physics" / "surface_stress.py").write_text("from .kernels import f\n")
    return pkg


def test_digest_changes_with_any_source_file_and_only_then(tmp_path):
    pkg = _package(tmp_path)
    first = numba_cache.source_digest(pkg)
    assert numba_cache.source_digest(pkg) == first
    (pkg / "notes.txt").write_text("not source")
    assert numba_cache.source_digest(pkg) == first
    (pkg / "physics" / "kernels.py").write_text("def f(q):\n    return max(q, 1e-6)\n")
    assert numba_cache.source_digest(pkg) != first


def test_configure_points_numba_below_the_base_and_prunes_old_unused_digests(
        tmp_path, monkeypatch):
    pkg = _package(tmp_path)
    base = tmp_path / "cache"
    stale = base / "0123456789abcdef"
    stale.mkdir(parents=True)
    recent = base / "fedcba9876543210"
    recent.mkdir()
    old = time.time() - 40 * 86400
    os.utime(stale, (old, old))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(base))
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    path = numba_cache.configure(pkg)
    assert path == base / numba_cache.source_digest(pkg) and path.is_dir()
    assert numba.config.CACHE_DIR == str(path)
    assert not stale.exists() and recent.exists()


def test_an_unwritable_base_leaves_numba_its_own_locations(tmp_path, monkeypatch):
    pkg = _package(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker / "cache"))
    before = numba.config.CACHE_DIR
    assert numba_cache.configure(pkg) is None
    assert numba.config.CACHE_DIR == before
