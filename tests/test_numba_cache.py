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


def _aged(path, days):
    old = time.time() - days * 86400
    os.utime(path, (old, old))


def test_configure_points_numba_below_the_base_and_prunes_only_its_own_old_digests(
        tmp_path, monkeypatch):
    """The base may be a cache shared with other projects: only directories dsph made (its
    name pattern and marker) and left unused for 30 days go; everything else stays."""
    pkg = _package(tmp_path)
    base = tmp_path / "cache"
    base.mkdir()
    stale = base / "dsph-0123456789abcdef"
    stale.mkdir()
    (stale / numba_cache.MARKER).touch()
    recent = base / "dsph-fedcba9876543210"
    recent.mkdir()
    (recent / numba_cache.MARKER).touch()
    foreign = base / "other-project"  # another project's compiled code, just as old
    (foreign / "module").mkdir(parents=True)
    (foreign / "module" / "f.nbi").write_text("index")
    lookalike = base / "dsph-aaaaaaaaaaaaaaaa"  # dsph's name pattern, but not made by dsph
    lookalike.mkdir()
    bare_digest = base / "0123456789abcdef"  # the layout before dsph- prefixes: not ours now
    bare_digest.mkdir()
    for d in (stale, foreign, lookalike, bare_digest):
        _aged(d, 40)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(base))
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    path = numba_cache.configure(pkg)
    assert path == base / f"dsph-{numba_cache.source_digest(pkg)}" and path.is_dir()
    assert (path / numba_cache.MARKER).is_file()
    assert numba.config.CACHE_DIR == str(path)
    assert not stale.exists() and recent.exists()
    assert (foreign / "module" / "f.nbi").read_text() == "index"
    assert lookalike.is_dir() and bare_digest.is_dir()


def test_pruning_never_leaves_the_base(tmp_path, monkeypatch):
    """A symlink in the base pointing elsewhere is not followed, even with dsph's name."""
    pkg = _package(tmp_path)
    base = tmp_path / "cache"
    base.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / numba_cache.MARKER).touch()
    link = base / "dsph-0123456789abcdef"
    link.symlink_to(elsewhere, target_is_directory=True)
    _aged(elsewhere, 40)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(base))
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    numba_cache.configure(pkg)
    assert (elsewhere / numba_cache.MARKER).is_file() and link.is_symlink()


def test_an_unwritable_base_leaves_numba_its_own_locations(tmp_path, monkeypatch):
    pkg = _package(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker / "cache"))
    before = numba.config.CACHE_DIR
    assert numba_cache.configure(pkg) is None
    assert numba.config.CACHE_DIR == before
