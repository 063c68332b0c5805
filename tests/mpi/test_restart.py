"""Two ranks: restart bit for bit, restart on another rank count, and rebalancing that evens
the work without changing the physics. Run with
``mpiexec -n 2 python -m pytest --with-mpi tests/mpi``."""

import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from dsph.config import resolve
from dsph.run import RunLimits, run, setup


@pytest.fixture
def shared_dir():
    """A directory every rank writes into (tmp_path differs per rank), removed afterwards."""
    comm = MPI.COMM_WORLD
    path = Path(comm.bcast(tempfile.mkdtemp(prefix="dsph-restart-") if comm.rank == 0
                           else None))
    yield path
    comm.Barrier()
    if comm.rank == 0:
        shutil.rmtree(path, ignore_errors=True)


def crossing_box(**extra):
    """Periodic box whose particles cross the slab faces and the periodic faces."""
    raw = {
        "case": {"builder": "periodic_box", "dim": 2},
        "periodic_box": {"cells": [24.0, 16.0], "dx": 0.05, "mean_velocity": [1.0, 0.4],
                         "amplitude": 0.3, "noise": 0.05, "seed": 7},
        "fluid": {"density": 1.0, "viscosity": 0.01},
        "sph": {"kernel": "quintic"},
        "time": {"t_end": 100.0},
        "output": {"progress_interval": 1000.0},
    }
    for section, keys in extra.items():
        raw.setdefault(section, {}).update(keys)
    return resolve(raw)


def go(comm, cfg, out: Path, steps: int, restart: Path | None = None):
    return run(comm, cfg, out, RunLimits(cfg["time"]["t_end"], steps), restart=restart,
               argv=["pytest"])


def final_state(out: Path, step: int) -> dict[str, np.ndarray]:
    with h5py.File(out / "snapshots" / f"snap_{step:08d}.h5", "r") as f:
        o = np.argsort(f["id"][...])
        state = {k: f[k][...][o] for k in ("id", "position", "velocity", "density",
                                           "pressure")}
        state["time"] = np.array(f.attrs["time"])
    with h5py.File(out / "checkpoints" / f"ckpt_{step:08d}.h5", "r") as f:
        state["dt"] = np.array(f.attrs["dt"])
    return state


def assert_same(a: dict, b: dict) -> None:
    for k in a:
        assert np.array_equal(a[k], b[k]), (k, np.max(np.abs(a[k] - b[k])))


def diagnostics_rows(out: Path) -> tuple[list[str], list[int]]:
    lines = (out / "diagnostics.csv").read_text().splitlines()
    return lines, [int(ln.split(",")[0]) for ln in lines[1:]]


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("integrator", ["predictor_corrector", "kick_drift_kick"])
def test_restart_on_two_ranks_is_bit_for_bit(shared_dir, integrator):
    comm = MPI.COMM_WORLD
    d = shared_dir
    cfg = crossing_box(output={"progress_interval": 1000.0, "diagnostics_interval": 0.025},
                       time={"t_end": 100.0, "integrator": integrator})
    go(comm, cfg, d / "straight", 300)
    go(comm, cfg, d / "split", 120)
    go(comm, cfg, d / "split", 300, restart=d / "split" / "checkpoints" / "ckpt_00000120.h5")
    a, b = final_state(d / "straight", 300), final_state(d / "split", 300)
    assert_same(a, b)
    start = final_state(d / "split", 120)
    # particles crossed slab faces (24 columns, two slabs) and the periodic faces
    moved = np.abs(a["position"] - start["position"])
    assert (moved[:, 0] > 0.1).any() and (moved[:, 0] > 0.6).any()
    # the continued run's diagnostics: the rows of the first part, then the new ones, no
    # step missing or twice, every value that of the uninterrupted run
    if comm.rank == 0:
        lines, steps = diagnostics_rows(d / "split")
        reference, reference_steps = diagnostics_rows(d / "straight")
        assert steps == sorted(set(steps)) == reference_steps
        assert min(steps) < 120 < max(steps) and len(steps) >= 6
        assert lines == reference


@pytest.mark.mpi(min_size=2)
def test_checkpoint_moves_between_one_and_two_ranks(shared_dir):
    """Tolerance stated in the issue: 1e-9 relative; measured: bit-identical, because the
    pair sums run in an order that does not depend on the decomposition."""
    comm = MPI.COMM_WORLD
    solo = comm.Split(0 if comm.rank == 0 else MPI.UNDEFINED, 0)
    d = shared_dir
    cfg = crossing_box()
    go(comm, cfg, d / "two", 220, )  # reference, two ranks all the way
    go(comm, cfg, d / "two_part", 120)
    if comm.rank == 0:  # 2 -> 1
        go(solo, cfg, d / "two_to_one", 220,
           restart=d / "two_part" / "checkpoints" / "ckpt_00000120.h5")
        go(solo, cfg, d / "one_part", 120)
    comm.Barrier()
    go(comm, cfg, d / "one_to_two", 220,  # 1 -> 2
       restart=d / "one_part" / "checkpoints" / "ckpt_00000120.h5")
    ref = final_state(d / "two", 220)
    for name in ("two_to_one", "one_to_two"):
        got = final_state(d / name, 220)
        for k in ("position", "velocity", "density"):
            scale = np.max(np.abs(ref[k]))
            assert np.max(np.abs(got[k] - ref[k])) <= 1e-9 * scale, (name, k)
        assert_same(ref, got)


def half_filled_box(rebalance: bool):
    """All fluid starts in the lower half of a periodic channel and drifts along it: one of
    two slabs holds everything at first (imbalance 2)."""
    return crossing_box(
        periodic_box={"cells": [40.0, 20.0], "fill": [0.5, 1.0], "mean_velocity": [0.5, 0.0],
                      "amplitude": 0.0, "noise": 0.02},
        sph={"kernel": "wendland_c4", "background_pressure": 0.0},
        checks={"max_density_deviation": 0.5},
        parallel={"rebalance": rebalance})


@pytest.mark.mpi(min_size=2)
def test_rebalancing_evens_the_work_and_changes_nothing_else():
    comm = MPI.COMM_WORLD
    runs = {}
    for on in (False, True):
        _, sim = setup(comm, half_filled_box(on))
        worst_after_first = 1.0
        first_imbalance = None
        for _ in range(500):
            sim.advance()
            if first_imbalance is None:
                first_imbalance = sim.imbalance()
            if on and sim.rebalances:
                worst_after_first = max(worst_after_first, sim.imbalance())
        P = sim.particles
        ids = np.concatenate(comm.allgather(P.id))
        o = np.argsort(ids)
        runs[on] = {
            "x": np.concatenate(comm.allgather(P.x))[o],
            "u": np.concatenate(comm.allgather(P.u))[o],
            "first": first_imbalance, "worst": worst_after_first,
            "events": list(sim.rebalances), "bounds": sim.slabs.bounds.copy(),
        }
    off, on = runs[False], runs[True]
    assert off["first"] >= 1.99  # without rebalancing one slab holds twice the mean
    assert len(on["events"]) >= 2  # the drifting block needed more than one rebalance
    assert on["worst"] < 1.15, on["events"]
    assert not np.allclose(on["bounds"], off["bounds"])
    for k in ("x", "u"):
        scale = np.max(np.abs(off[k]))
        assert np.max(np.abs(on[k] - off[k])) <= 1e-9 * scale, k
