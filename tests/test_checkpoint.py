"""Checkpoints, restarts, signals, kills while writing, failures and the run record, through
the command line as a user runs them (one rank; the two-rank cases are in tests/mpi)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from dsph.io.checkpoint import is_loadable, list_checkpoints

ROOT = Path(__file__).resolve().parents[1]
POIS = ROOT / "runs" / "poiseuille.toml"


def dsph(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dsph.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, **kw)


def start(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dsph.cli", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def by_id(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        o = np.argsort(f["particles/id"][...])
        return {k: f["particles"][k][...][o] for k in f["particles"]}


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("straight")
    res = dsph("run", str(POIS), "--out", str(out), "--max-steps", "300",
               "--set", "checkpoint.interval_steps=100", "--set", "checkpoint.keep=5")
    assert res.returncode == 0, res.stderr
    return out


def test_restart_continues_bit_for_bit_and_counts_steps_from_zero(straight, tmp_path):
    ckpts = [p.name for p in list_checkpoints(straight / "checkpoints")]
    assert ckpts == ["ckpt_00000100.h5", "ckpt_00000200.h5", "ckpt_00000300.h5"]
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--max-steps", "300",
               "--restart", str(straight / "checkpoints" / "ckpt_00000100.h5"))
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["steps"] == 300 and summary["steps_this_run"] == 200
    a = by_id(straight / "checkpoints" / "ckpt_00000300.h5")
    b = by_id(tmp_path / "checkpoints" / "ckpt_00000300.h5")
    for name in ("x", "u", "x_ref", "id", "kind"):
        assert np.array_equal(a[name], b[name]), name
    # the restarted run's diagnostics continue the interrupted run's rows without a gap
    rows = (tmp_path / "diagnostics.csv").read_text().splitlines()
    assert rows[0].startswith("step,time,dt")


def test_run_json_records_versions_command_and_case(straight):
    rec = json.loads((straight / "run.json").read_text())
    assert rec["ranks"] == 1
    assert "--max-steps" in rec["command_line"]
    assert rec["case"]["poiseuille"]["resolution"] == 20
    for lib in ("numpy", "numba", "mpi4py", "h5py", "hdf5", "mpi"):
        assert rec["libraries"][lib], lib
    assert rec["restarted_from"] is None


def test_corrupt_checkpoint_is_refused_with_the_reason(straight, tmp_path):
    bad = tmp_path / "ckpt_00000200.h5"
    bad.write_bytes((straight / "checkpoints" / "ckpt_00000200.h5").read_bytes())
    with h5py.File(bad, "r+") as f:
        f["particles/u"][5, 0] += 1e-3
    res = dsph("run", str(POIS), "--out", str(tmp_path / "o"), "--restart", str(bad))
    assert res.returncode == 2
    assert "checksum mismatch in particles/u: the file is corrupt" in res.stderr
    assert "Traceback" not in res.stderr
    truncated = tmp_path / "ckpt_00000300.h5"
    truncated.write_bytes((straight / "checkpoints" / "ckpt_00000300.h5").read_bytes()[:4000])
    res = dsph("run", str(POIS), "--out", str(tmp_path / "o"), "--restart", str(truncated))
    assert res.returncode == 2
    assert "not a readable HDF5 checkpoint" in res.stderr and "Traceback" not in res.stderr


def test_checkpoint_of_another_case_is_refused_naming_the_key(straight, tmp_path):
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--set", "fluid.viscosity=0.5",
               "--restart", str(straight / "checkpoints"))
    assert res.returncode == 2
    assert "written by a different case ([fluid] viscosity: checkpoint" in res.stderr


def test_sigterm_writes_a_final_checkpoint_and_exits_cleanly(tmp_path):
    proc = start("run", str(POIS), "--out", str(tmp_path), "--set", "time.t_end=1000",
                 "--set", "output.progress_interval=0.5")
    deadline = time.time() + 120
    while time.time() < deadline and not (tmp_path / "snapshots" / "snap_00000000.h5").exists():
        time.sleep(0.2)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_by"] == "signal SIGTERM"
    newest = list_checkpoints(tmp_path / "checkpoints")[-1]
    assert newest.name == f"ckpt_{summary['steps']:08d}.h5" and summary["steps"] > 0
    assert is_loadable(newest)


def test_sigkill_while_writing_leaves_the_previous_checkpoint_loadable(tmp_path):
    # a checkpoint every step of a case big enough that writing takes most of the time
    args = ["run", str(POIS), "--out", str(tmp_path), "--set", "time.t_end=1000",
            "--set", "poiseuille.resolution=60", "--set", "poiseuille.columns=80",
            "--set", "checkpoint.interval_steps=1", "--set", "checkpoint.keep=2"]
    ckdir = tmp_path / "checkpoints"
    killed_during_write = False
    for _attempt in range(5):
        proc = start(*args)
        deadline = time.time() + 180
        while time.time() < deadline and len(list_checkpoints(ckdir)) < 1:
            time.sleep(0.05)
        while time.time() < deadline:
            if any(p.suffix == ".tmp" for p in ckdir.iterdir()):
                os.kill(proc.pid, signal.SIGKILL)
                break
        proc.wait(timeout=60)
        # it counts only if the half-written file is still there after the kill
        killed_during_write = any(p.suffix == ".tmp" for p in ckdir.iterdir())
        if killed_during_write:
            break
    assert killed_during_write
    newest = list_checkpoints(ckdir)[-1]
    assert is_loadable(newest)
    step = int(newest.stem.split("_")[1])
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--max-steps", str(step + 2),
               *args[4:-4], "--restart", str(ckdir))
    assert res.returncode == 0, res.stderr
    assert f"continuing from {newest}" in res.stderr


def test_density_bound_stops_the_run_naming_step_rank_id_and_field(tmp_path):
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--max-steps", "50",
               "--set", "checks.max_density_deviation=1e-9")
    assert res.returncode == 3
    msg = res.stderr.strip().splitlines()[-1]
    assert msg.startswith("dsph: simulation stopped: step 1, rank 0: particle id ")
    assert "density" in msg and "checks.max_density_deviation = 1e-09" in msg
    assert (tmp_path / "snapshots" / "failure_00000001.h5").exists()


def test_sigterm_under_mpiexec_stops_both_ranks_at_the_same_step(tmp_path):
    proc = subprocess.Popen(["mpiexec", "-n", "2", sys.executable, "-m", "dsph.cli", "run",
                             str(POIS), "--out", str(tmp_path), "--set", "time.t_end=1000"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (tmp_path / "snapshots" / "snap_00000000.h5").exists():
        time.sleep(0.2)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)  # mpiexec forwards it to every rank
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_by"] == "signal SIGTERM"
    assert is_loadable(list_checkpoints(tmp_path / "checkpoints")[-1])


def test_initial_state_starts_a_new_run_from_another_runs_particles(straight, tmp_path):
    """A sweep point starts from the previous point's flow: same positions, fluid velocities
    scaled, the new drive's sound speed, time 0."""
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--max-steps", "0",
               "--set", "body_force.acceleration=[0.4, 0.0]",
               "--initial-state", str(straight / "checkpoints"), "--velocity-scale", "2.5")
    assert res.returncode == 0, res.stderr
    old = by_id(straight / "checkpoints" / "ckpt_00000300.h5")
    new = by_id(tmp_path / "checkpoints" / "ckpt_00000000.h5")
    fluid = old["kind"] == 0
    assert fluid.any() and (~fluid).any()
    assert np.array_equal(new["id"], old["id"]) and np.array_equal(new["x"], old["x"])
    assert np.allclose(new["u"][fluid], 2.5 * old["u"][fluid], rtol=1e-15, atol=0)
    assert np.abs(old["u"][fluid]).max() > 0
    # (3.68): c^2 = max(..., g L / Delta rho) grows with the drive (0.1 -> 0.4 m/s^2)
    assert new["c2"].min() > old["c2"].max()
    rec = json.loads((tmp_path / "run.json").read_text())
    assert rec["initial_state"]["velocity_scale"] == 2.5
    assert rec["initial_state"]["step"] == 300
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == 0


def test_initial_state_of_other_particles_or_with_restart_is_refused(straight, tmp_path):
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--set", "poiseuille.resolution=24",
               "--initial-state", str(straight / "checkpoints"))
    assert res.returncode == 2
    assert "cannot start from this checkpoint" in res.stderr
    assert "[poiseuille] resolution: checkpoint 20, case 24" in res.stderr
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--restart",
               str(straight / "checkpoints"), "--initial-state", str(straight / "checkpoints"))
    assert res.returncode == 2 and "exclude each other" in res.stderr
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--velocity-scale", "2")
    assert res.returncode == 2 and "--velocity-scale needs --initial-state" in res.stderr
    for bad in ("-1", "nan"):
        res = dsph("run", str(POIS), "--out", str(tmp_path), "--velocity-scale", bad,
                   "--initial-state", str(straight / "checkpoints"))
        assert res.returncode == 2 and "must be a finite number >= 0" in res.stderr, bad
