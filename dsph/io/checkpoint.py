"""Checkpoints: the whole state of a run in one HDF5 file, written collectively, atomically.

Layout of ``OUT/checkpoints/ckpt_<step:08d>.h5``:

- root attributes: ``format = "dsph-checkpoint"``, ``format_version``, ``step``, ``time``,
  ``dt``, ``nranks`` (of the writer), ``n_particles``, ``run_id`` (of the run that wrote it,
  as in its run.json), ``case_toml`` (the resolved case it was
  started with), ``state`` (JSON: neighbour-list bookkeeping, output cadence, case
  diagnostics), ``dsph_version``, and ``checksum/<dataset>`` for every particle dataset;
- ``slab_bounds``: the writer's slab boundaries (after any rebalancing);
- ``particles/<field>``: every per-particle array, one row per particle, in no particular order.

The checksum of a dataset is a sum over rows, modulo 2^64, of a 64-bit mix of each value's
bits with the particle id and column, so it does not depend on row order or on how many ranks
wrote or read the file, and it catches flipped bits and rows torn apart.

A checkpoint is written under ``<name>.tmp``, flushed to disk, and only then renamed: a kill
during writing leaves the previous checkpoint untouched and the temporary file ignored.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mpi4py import MPI

from dsph.io.snapshots import open_parallel, write_rows

FORMAT = "dsph-checkpoint"
FORMAT_VERSION = 1
_NAME = re.compile(r"^ckpt_(\d{8})\.h5$")
_MASK = (1 << 64) - 1


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; the message says which file and what to do."""


@dataclass
class Checkpoint:
    """What a rank gets back from reading a checkpoint."""

    path: Path
    attrs: dict[str, Any]
    state: dict[str, Any]
    bounds: np.ndarray
    rows: dict[str, np.ndarray]  # this rank's block of rows (not yet sent to their owners)


def checkpoint_name(step: int) -> str:
    return f"ckpt_{step:08d}.h5"


def _digest(ids: np.ndarray, values: np.ndarray) -> int:
    v = np.ascontiguousarray(values).reshape(len(ids), -1)
    if v.dtype.itemsize != 8:
        v = v.astype(np.int64)
    v = v.view(np.uint64)
    cols = np.uint64(v.shape[1])
    with np.errstate(over="ignore"):
        salt = ids.astype(np.uint64)[:, None] * cols + np.arange(v.shape[1], dtype=np.uint64)
        z = v ^ (salt * np.uint64(0x9E3779B97F4A7C15))
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
        return int(z.sum(dtype=np.uint64))


def checksums(comm: MPI.Comm, rows: dict[str, np.ndarray]) -> dict[str, str]:
    """Global, order-independent checksum of every dataset (collective)."""
    ids = rows["id"]
    return {name: f"{comm.allreduce(_digest(ids, a)) & _MASK:016x}" for name, a in rows.items()}


def write_checkpoint(directory: Path, comm: MPI.Comm, step: int, attrs: dict[str, Any],
                     state: dict[str, Any], bounds: np.ndarray, rows: dict[str, np.ndarray],
                     keep: int) -> Path:
    """Write rows of every rank into directory/ckpt_<step>.h5, atomically; keep the newest
    `keep` checkpoints. Collective."""
    final = directory / checkpoint_name(step)
    tmp = final.with_name(final.name + ".tmp")
    if comm.Get_rank() == 0:
        directory.mkdir(parents=True, exist_ok=True)
    comm.Barrier()
    sums = checksums(comm, rows)
    n_total = comm.allreduce(len(rows["id"]))
    with open_parallel(tmp, "w", comm) as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["nranks"] = comm.Get_size()
        f.attrs["n_particles"] = n_total
        f.attrs["state"] = json.dumps(state)
        for k, v in attrs.items():
            f.attrs[k] = v
        for name, s in sums.items():
            f.attrs[f"checksum/{name}"] = s
        f.create_dataset("slab_bounds", data=np.asarray(bounds, dtype=float))
        write_rows(f.create_group("particles"), comm, rows)
    comm.Barrier()
    if comm.Get_rank() == 0:
        _flush_to_disk(tmp)
        os.replace(tmp, final)
        _flush_to_disk(directory)
        _prune(directory, keep)
    comm.Barrier()
    return final


def _flush_to_disk(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _prune(directory: Path, keep: int) -> None:
    for old in list_checkpoints(directory)[:-keep]:
        old.unlink(missing_ok=True)


def list_checkpoints(directory: Path) -> list[Path]:
    """Complete checkpoints in directory, oldest first (temporary files are not listed)."""
    if not directory.is_dir():
        return []
    found = [p for p in directory.iterdir() if _NAME.match(p.name)]
    return sorted(found, key=lambda p: int(_NAME.match(p.name).group(1)))


def checkpoint_run_id(path: Path) -> str | None:
    """The run id a checkpoint was written by (None: unreadable, or written before run ids);
    serial, attributes only."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            value = f.attrs.get("run_id")
    except OSError:
        return None
    return None if value is None else str(value)


def restart_candidates(path: Path, run_id: str | None) -> list[Path]:
    """Checkpoints to restart from, newest first: the file itself and the older ones beside it,
    or the checkpoints of a directory; with run_id, none that another run wrote (a file whose
    run id cannot be read stays, so that reading it says what is wrong with it)."""
    chosen = resolve_restart_path(path)
    found = list_checkpoints(chosen.parent)
    if chosen in found:
        found = found[:found.index(chosen) + 1]
    else:
        found = [chosen]
    if run_id is not None:
        found = [p for p in found if checkpoint_run_id(p) in (run_id, None)]
        if not found:
            raise CheckpointError(f"--restart {path}: no checkpoint there belongs to run "
                                  f"{run_id}, the run of its output directory")
    return found[::-1]


def resolve_restart_path(path: Path) -> Path:
    """A checkpoint file, or a directory meaning its newest checkpoint."""
    if path.is_dir():
        found = list_checkpoints(path)
        if not found:
            raise CheckpointError(f"--restart {path}: the directory holds no checkpoint "
                                  f"(ckpt_<step>.h5)")
        return found[-1]
    if not path.exists():
        raise CheckpointError(f"--restart {path}: no such file; give a checkpoint "
                              f"OUT/checkpoints/ckpt_<step>.h5 or its directory")
    return path


def _collective(comm: MPI.Comm, message: str | None) -> None:
    """Raise the same CheckpointError on every rank if any rank found a problem."""
    messages = [m for m in comm.allgather(message) if m]
    if messages:
        raise CheckpointError(messages[0])


def read_checkpoint(path: Path, comm: MPI.Comm) -> Checkpoint:
    """Read and verify a checkpoint; rank r gets the r-th contiguous block of rows.
    Collective; raises CheckpointError (on every rank) for a file that cannot be used."""
    rank, size = comm.Get_rank(), comm.Get_size()
    problem = None
    f = None
    try:
        f = open_parallel(path, "r", comm)
    except OSError as err:
        problem = f"{path}: not a readable HDF5 checkpoint ({err}); restart from an earlier " \
                  f"checkpoint"
    _collective(comm, problem)
    assert f is not None
    with f:
        attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in f.attrs.items()}
        if attrs.get("format") != FORMAT:
            problem = f"{path}: not a dsph checkpoint (no format = {FORMAT!r} attribute)"
        elif attrs.get("format_version") != FORMAT_VERSION:
            problem = (f"{path}: checkpoint format version {attrs.get('format_version')} "
                       f"cannot be read by this dsph (format {FORMAT_VERSION})")
        elif "particles" not in f or "slab_bounds" not in f:
            problem = f"{path}: incomplete checkpoint (particles or slab_bounds missing)"
        _collective(comm, problem)
        group = f["particles"]
        n_total = int(attrs["n_particles"])
        lengths = {name: group[name].shape[0] for name in group}
        wrong = [f"{k} has {n} rows" for k, n in lengths.items() if n != n_total]
        if wrong:
            problem = (f"{path}: particle count mismatch: n_particles = {n_total} but "
                       f"{', '.join(wrong)}")
        _collective(comm, problem)
        lo = n_total * rank // size
        hi = n_total * (rank + 1) // size
        rows = {name: group[name][lo:hi] for name in group}
        bounds = f["slab_bounds"][...]
    sums = checksums(comm, rows)
    bad = [name for name, s in sums.items() if attrs.get(f"checksum/{name}") != s]
    if bad:
        problem = (f"{path}: checksum mismatch in particles/{', particles/'.join(bad)}: the "
                   f"file is corrupt; restart from an earlier checkpoint")
    _collective(comm, problem)
    state = json.loads(attrs.pop("state"))
    return Checkpoint(path=path, attrs=attrs, state=state, bounds=bounds, rows=rows)


def is_loadable(path: Path) -> bool:
    """Serial check: the file opens and verifies."""
    try:
        read_checkpoint(path, MPI.COMM_SELF)
    except (CheckpointError, OSError, KeyError):
        return False
    return True
