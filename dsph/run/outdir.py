"""The output directory: which run it holds (the run id of run.json, also written into every
checkpoint), refusing to mix a new run into another's output, clearing it on --overwrite, and
the run record run.json."""

from __future__ import annotations

import datetime
import json
import platform
import subprocess
import uuid
from pathlib import Path

import numpy as np
from mpi4py import MPI

from dsph import __version__
from dsph.config import Config
from dsph.io.checkpoint import Checkpoint
from dsph.io.jsonfile import write_json

# files and directories a run writes at the top of its output directory
RUN_FILES = ("run.json", "case.toml", "diagnostics.csv", "summary.json", "validation.json",
             "validation.png", "snapshots.xdmf", "diagnostics.png", "snapshot.png",
             "permeability.png")
SNAPSHOT_GLOBS = ("snap_*.h5", "failure_*.h5")
CHECKPOINT_GLOBS = ("ckpt_*.h5", "ckpt_*.h5.tmp")


class OutputError(RuntimeError):
    """The output directory cannot be used (bad path, another run in it, not writable)."""


def new_run_id() -> str:
    return uuid.uuid4().hex[:12]


def read_run_id(outdir: Path) -> str | None:
    """The run id in outdir/run.json (None: no run.json, or one written before run ids)."""
    try:
        return json.loads((Path(outdir) / "run.json").read_text()).get("run_id")
    except (OSError, ValueError, AttributeError):
        return None


def owner_run_id(checkpoint_dir: Path) -> str | None:
    """The run id of the output directory a checkpoint directory belongs to: the nearest
    run.json in it or in one of its two parents."""
    checkpoint_dir = Path(checkpoint_dir).resolve()
    for d in (checkpoint_dir, *list(checkpoint_dir.parents)[:2]):
        if (d / "run.json").exists():
            return read_run_id(d)
    return None


def holds_a_run(outdir: Path, checkpoint_dir: str) -> bool:
    """Does outdir hold the output of a run (a record, diagnostics, snapshots, checkpoints)?"""
    if any((outdir / name).exists() for name in ("run.json", "diagnostics.csv",
                                                  "summary.json")):
        return True
    return (_matching(outdir / "snapshots", SNAPSHOT_GLOBS)
            + _matching(outdir / checkpoint_dir, CHECKPOINT_GLOBS)) != []


def _matching(directory: Path, patterns: tuple[str, ...]) -> list[Path]:
    if not directory.is_dir():
        return []
    return [p for pattern in patterns for p in directory.glob(pattern)]


def clear_run(outdir: Path, checkpoint_dir: str) -> None:
    """Remove what a run wrote into outdir (only dsph's own files; others stay)."""
    for name in RUN_FILES:
        (outdir / name).unlink(missing_ok=True)
    for d in {"checkpoints", checkpoint_dir}:
        for p in _matching(outdir / d, CHECKPOINT_GLOBS):
            p.unlink()
    for p in _matching(outdir / "snapshots", SNAPSHOT_GLOBS):
        p.unlink()


def prepare_outdir(comm: MPI.Comm, path: Path, checkpoint_dir: str, run_id: str | None,
                   overwrite: bool, restart: Path | None, initial: Path | None = None) -> None:
    """Make path ready for a run: refuse one holding another run (unless overwrite, which
    clears it), allow the run it holds to continue (run_id: the id of the run being
    continued from `restart`), check it is writable. Rank 0 decides; every rank raises the
    same error."""
    err = None
    if comm.Get_rank() == 0:
        try:
            err = _check_outdir(path, checkpoint_dir, run_id, overwrite, restart, initial)
            if err is None:
                (path / "snapshots").mkdir(parents=True, exist_ok=True)
                probe = path / ".write_test"
                probe.write_text("")
                probe.unlink()
        except OSError as e:
            err = (f"cannot write to output directory {path}: {e.strerror}; choose another "
                   f"with --out or output.directory")
    err = comm.bcast(err)
    if err:
        raise OutputError(err)


def _check_outdir(path: Path, checkpoint_dir: str, run_id: str | None, overwrite: bool,
                  restart: Path | None, initial: Path | None) -> str | None:
    if path.exists() and not path.is_dir():
        return f"output directory {path} is a file; choose another with --out"
    if not path.exists() or not holds_a_run(path, checkpoint_dir):
        return None
    owner = read_run_id(path)
    inside = restart is not None and _within(restart, path)
    if run_id is not None and (owner == run_id or (owner is None and inside)):
        return None  # the run this directory holds, continued
    if overwrite:
        source = restart if inside else initial if initial and _within(initial, path) else None
        if source is not None:
            return (f"--overwrite would delete {source}, the checkpoint to start from; "
                    f"give the run another --out")
        clear_run(path, checkpoint_dir)
        return None
    if run_id is not None:
        return (f"output directory {path} holds another run ({owner or 'no run id'}) than the "
                f"one checkpoint {restart} belongs to ({run_id}); give the restarted run "
                f"another --out, or --overwrite to replace the run in {path}")
    return (f"output directory {path} holds another run; continue it with --restart "
            f"{path / checkpoint_dir}, replace it with --overwrite, or choose another --out")


def _within(inner: Path, outer: Path) -> bool:
    return Path(outer).resolve() in Path(inner).resolve().parents


def write_run_record(outdir: Path, comm: MPI.Comm, cfg: Config, restart: Checkpoint | None,
                     argv: list[str], run_id: str, initial=None) -> None:
    """OUT/run.json: what produced this output, to reproduce it (rank 0 writes)."""
    if comm.Get_rank() != 0:
        return
    import h5py
    import mpi4py
    import numba

    record = {
        "run_id": run_id,
        "dsph_version": __version__,
        "git_commit": _git_commit(),
        "command_line": argv,
        "ranks": comm.Get_size(),
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "host": platform.node(),
        "restarted_from": None if restart is None else {
            "path": str(restart.path), "step": int(restart.attrs["step"]),
            "ranks": int(restart.attrs["nranks"])},
        "initial_state": None if initial is None else {
            "path": str(initial.checkpoint.path),
            "step": int(initial.checkpoint.attrs["step"]),
            "velocity_scale": initial.velocity_scale},
        "case": cfg.data,
        "case_source": cfg.source,
        "overrides": cfg.overrides,
        "libraries": {
            "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__,
            "mpi4py": mpi4py.__version__, "h5py": h5py.__version__,
            "hdf5": h5py.version.hdf5_version, "h5py_mpi": bool(h5py.get_config().mpi),
            "mpi": MPI.Get_library_version().strip().splitlines()[0],
        },
    }
    write_json(outdir / "run.json", record)


def _git_commit() -> str | None:
    """HEAD of the checkout holding dsph/, "-dirty" if dsph/ differs from it (untracked
    files included); one `git status` tells both (a process of its own costs ms)."""
    here = Path(__file__).resolve().parents[1]  # the package, dsph/
    try:
        out = subprocess.run(["git", "-C", str(here), "status", "--porcelain=v2", "--branch",
                              "--", "."], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return commit_from_status(out.stdout) if out.returncode == 0 else None


def commit_from_status(status: str) -> str | None:
    """The commit (with "-dirty") from `git status --porcelain=v2 --branch` output; None
    before the first commit."""
    lines = status.splitlines()
    oid = next((ln.split()[2] for ln in lines if ln.startswith("# branch.oid ")), None)
    if oid is None or oid == "(initial)":
        return None
    dirty = any(ln and not ln.startswith("#") for ln in lines)
    return oid + ("-dirty" if dirty else "")
