"""Checkpoints, restarts, signals, kills while writing, failures and the run record, through
the command line as a user runs them (one rank; the two-rank cases are in tests/mpi)."""

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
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


class Running:
    """A dsph process whose stderr is read line by line, so a test can wait for a line (with
    a bounded timeout) instead of sleeping for a guessed time."""

    def __init__(self, cmd: list[str]) -> None:
        self.proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._new: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)
            self._new.put(line)
        self._new.put(None)

    def wait_for(self, pattern: str, timeout: float = 180.0) -> str:
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._new.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                break
            if re.search(pattern, line):
                return line
        raise AssertionError(f"no line matching {pattern!r} within {timeout} s; stderr:\n"
                             + "".join(self.lines))

    def finish(self, timeout: float = 120.0) -> tuple[int, str]:
        code = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=10)
        return code, "".join(self.lines)


def dsph_running(*args) -> Running:
    return Running([sys.executable, "-m", "dsph.cli", *args])


def rows_by_step(path: Path) -> tuple[list[str], list[int]]:
    lines = path.read_text().splitlines()
    return lines, [int(ln.split(",")[0]) for ln in lines[1:]]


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


def test_restart_in_place_rewrites_the_diagnostics_without_gap_or_duplicate(tmp_path):
    """A run continued in its own directory from step 100 drops the rows the first attempt
    wrote after 100 and computes them again: the file equals the uninterrupted run's."""
    sets = ["--set", "checkpoint.interval_steps=100", "--set", "checkpoint.keep=5",
            "--set", "output.diagnostics_interval=0.012"]  # a row every 10 steps
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--max-steps", "300", *sets)
    assert res.returncode == 0, res.stderr
    reference, reference_steps = rows_by_step(tmp_path / "diagnostics.csv")
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--max-steps", "300", *sets,
               "--restart", str(tmp_path / "checkpoints" / "ckpt_00000100.h5"))
    assert res.returncode == 0, res.stderr
    lines, steps = rows_by_step(tmp_path / "diagnostics.csv")
    assert len(set(steps)) == len(steps) and steps == sorted(steps)
    assert steps == list(range(0, 301, 10))
    assert steps == reference_steps
    assert lines == reference  # every value, bit for bit (repr of the floats)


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


PROGRESS = r"INFO step \d+/\d+ "  # the progress line: the time loop is running


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stop_signal_writes_a_final_checkpoint_and_exits_cleanly(tmp_path, sig):
    """SIGTERM (a batch system) and SIGINT (Ctrl-C) alike: the step ends, a checkpoint is
    written, the status is 0, summary.json says which signal and that the result is not
    final, and a line says how to continue."""
    run_ = dsph_running("run", str(POIS), "--out", str(tmp_path), "--set", "time.t_end=1000",
                        "--set", "output.progress_interval=0.2")
    run_.wait_for(PROGRESS)
    run_.proc.send_signal(sig)
    code, err = run_.finish()
    assert code == 0, err
    name = signal.Signals(sig).name
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_by"] == f"signal {name}" and summary["final"] is False
    newest = list_checkpoints(tmp_path / "checkpoints")[-1]
    assert newest.name == f"ckpt_{summary['steps']:08d}.h5" and summary["steps"] > 0
    assert is_loadable(newest)
    assert f"stopped by {name} at step {summary['steps']}; continue with --restart" in err
    if sig == signal.SIGINT:
        assert "Ctrl-C: stopping after this step and writing a checkpoint" in err
    assert "Traceback" not in err


def test_a_second_ctrl_c_aborts_at_once(tmp_path):
    # a case whose steps take long enough that the second Ctrl-C comes within the step
    run_ = dsph_running("run", str(POIS), "--out", str(tmp_path), "--set", "time.t_end=1000",
                        "--set", "poiseuille.resolution=120", "--set", "poiseuille.columns=120",
                        "--set", "output.progress_interval=0.2")
    run_.wait_for(PROGRESS)
    run_.proc.send_signal(signal.SIGINT)
    run_.wait_for("Ctrl-C: stopping after this step")
    run_.proc.send_signal(signal.SIGINT)
    code, err = run_.finish()
    assert code == 130, err
    assert "second Ctrl-C: aborting now, without a checkpoint" in err
    assert "Traceback" not in err
    assert not (tmp_path / "summary.json").exists()


def test_sigkill_while_writing_leaves_the_previous_checkpoint_loadable(tmp_path):
    # a checkpoint every step of a case big enough that writing takes most of the time
    args = ["run", str(POIS), "--out", str(tmp_path), "--set", "time.t_end=1000",
            "--set", "poiseuille.resolution=60", "--set", "poiseuille.columns=80",
            "--set", "checkpoint.interval_steps=1", "--set", "checkpoint.keep=2"]
    ckdir = tmp_path / "checkpoints"
    killed_during_write = False
    for _attempt in range(5):
        proc = start(*args, "--overwrite")  # each attempt replaces the one before
        deadline = time.monotonic() + 180
        while (time.monotonic() < deadline and proc.poll() is None
               and len(list_checkpoints(ckdir)) < 1):
            time.sleep(0.05)
        # poll often: a checkpoint of this case is written in some 10 ms
        while time.monotonic() < deadline and proc.poll() is None:
            if any(p.suffix == ".tmp" for p in ckdir.iterdir()):
                os.kill(proc.pid, signal.SIGKILL)
                break
            time.sleep(0.001)
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=60)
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


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stop_signal_under_mpiexec_stops_both_ranks_at_the_same_step(tmp_path, sig):
    run_ = Running(["mpiexec", "-n", "2", sys.executable, "-m", "dsph.cli", "run",
                    str(POIS), "--out", str(tmp_path), "--set", "time.t_end=1000",
                    "--set", "output.progress_interval=0.2"])
    run_.wait_for(PROGRESS)
    run_.proc.send_signal(sig)  # mpiexec forwards it to every rank
    code, err = run_.finish()
    assert code == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_by"] == f"signal {signal.Signals(sig).name}"
    assert err.count("Ctrl-C: stopping") == (sig == signal.SIGINT)  # one line, not per rank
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
