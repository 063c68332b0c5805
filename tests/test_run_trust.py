"""What a user sees of a run, through the command line: one line and a documented status for
each bad input or failure, an output directory never shared by two runs, checkpoints of one
run only, what stopped a run and whether its result is final, cost estimates before a run,
metadata in the snapshots, strict JSON and ``dsph plot``."""

import errno
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from dsph import cli
from dsph.io.checkpoint import list_checkpoints
from dsph.particles import FLUID, WALL
from tests.test_porous_flow import channel

ROOT = Path(__file__).resolve().parents[1]
POIS = ROOT / "runs" / "poiseuille.toml"
DROPLET = ROOT / "runs" / "droplet.toml"


def dsph(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dsph.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)


def one_error_line(res: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("dsph: ")]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    return lines[0]


def strict_json(path: Path):
    def refuse(name):
        raise AssertionError(f"{path}: bare {name} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.fixture(scope="module")
def short(tmp_path_factory) -> Path:
    """Poiseuille, 40 steps, a checkpoint every 20 and a snapshot every 24 ms."""
    out = tmp_path_factory.mktemp("short")
    res = dsph("run", str(POIS), "--out", str(out), "--max-steps", "40",
               "--set", "checkpoint.interval_steps=20", "--set", "checkpoint.keep=5",
               "--set", "output.snapshot_interval=0.024",
               "--set", "output.diagnostics_interval=0.006")
    assert res.returncode == 0, res.stderr
    return out


# --- output directories and run ids -------------------------------------------------------

def test_a_directory_holding_another_run_is_refused_and_left_as_it_was(short, tmp_path):
    before = {p: p.read_bytes() for p in short.rglob("*") if p.is_file()}
    res = dsph("run", str(POIS), "--out", str(short), "--max-steps", "10")
    assert res.returncode == 2
    line = one_error_line(res)
    assert f"--restart {short / 'checkpoints'}" in line and "--overwrite" in line
    assert {p: p.read_bytes() for p in short.rglob("*") if p.is_file()} == before


def test_overwrite_replaces_the_old_run_entirely(short, tmp_path):
    where = tmp_path / "out"
    res = dsph("run", str(POIS), "--out", str(where), "--max-steps", "30",
               "--set", "checkpoint.interval_steps=10", "--set", "checkpoint.keep=5",
               "--set", "output.snapshot_interval=0.012")
    assert res.returncode == 0, res.stderr
    old_id = strict_json(where / "run.json")["run_id"]
    (where / "notes.txt").write_text("mine")  # not dsph's: stays
    res = dsph("run", str(POIS), "--out", str(where), "--max-steps", "5", "--overwrite")
    assert res.returncode == 0, res.stderr
    new_id = strict_json(where / "run.json")["run_id"]
    assert new_id != old_id
    assert [p.name for p in list_checkpoints(where / "checkpoints")] == ["ckpt_00000005.h5"]
    assert sorted(p.name for p in (where / "snapshots").iterdir()) == [
        "snap_00000000.h5", "snap_00000005.h5"]
    with h5py.File(where / "checkpoints" / "ckpt_00000005.h5", "r") as f:
        assert f.attrs["run_id"] == new_id
    steps = [int(ln.split(",")[0]) for ln in
             (where / "diagnostics.csv").read_text().splitlines()[1:]]
    assert steps == [0, 5]
    assert (where / "notes.txt").read_text() == "mine"


def test_a_restart_picks_only_checkpoints_of_the_run_owning_the_directory(short, tmp_path):
    """A newer checkpoint of another run in the directory is passed over; given by name, a
    checkpoint of another run is refused for this directory."""
    other = tmp_path / "other"
    res = dsph("run", str(POIS), "--out", str(other), "--max-steps", "10")
    assert res.returncode == 0, res.stderr
    stranger = other / "checkpoints" / "ckpt_00000030.h5"  # another run's, and newer
    stranger.write_bytes((short / "checkpoints" / "ckpt_00000020.h5").read_bytes())
    with h5py.File(stranger, "r+") as f:
        f.attrs["step"] = 30
    res = dsph("run", str(POIS), "--out", str(other), "--max-steps", "12",
               "--restart", str(other / "checkpoints"))
    assert res.returncode == 0, res.stderr
    assert f"continuing from {other / 'checkpoints' / 'ckpt_00000010.h5'}" in res.stderr
    res = dsph("run", str(POIS), "--out", str(other), "--max-steps", "50",
               "--restart", str(short / "checkpoints" / "ckpt_00000020.h5"))
    assert res.returncode == 2
    assert "holds another run" in one_error_line(res)


def test_a_corrupt_newest_checkpoint_names_the_newest_good_one(short, tmp_path):
    where = tmp_path / "copy"
    res = dsph("run", str(POIS), "--out", str(where), "--max-steps", "40",
               "--set", "checkpoint.interval_steps=20", "--set", "checkpoint.keep=5")
    assert res.returncode == 0, res.stderr
    with h5py.File(where / "checkpoints" / "ckpt_00000040.h5", "r+") as f:
        f["particles/u"][3, 0] += 1.0
    res = dsph("run", str(POIS), "--out", str(where), "--max-steps", "60",
               "--restart", str(where / "checkpoints"))
    assert res.returncode == 2
    line = one_error_line(res)
    good = where / "checkpoints" / "ckpt_00000020.h5"
    assert "ckpt_00000040.h5: checksum mismatch" in line
    assert f"the newest good checkpoint of this run is {good}: --restart {good}" in line


def test_an_empty_out_is_an_error(tmp_path):
    res = dsph("run", str(POIS), "--out", "", "--max-steps", "1")
    assert res.returncode == 2
    assert one_error_line(res) == "dsph: error: --out: empty; give an output directory"


# --- bad input and failures: one line, a documented status ---------------------------------

def test_a_case_file_that_is_not_utf8_is_one_line_and_status_2(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(POIS.read_bytes() + "# Poiseuille à la Hagen\n".encode("latin-1"))
    for command in ("run", "check"):
        res = dsph(command, str(bad))
        assert res.returncode == 2
        line = one_error_line(res)
        assert line.startswith(f"dsph: error: {bad}: not UTF-8 text (byte 0xe0 at offset ")


def test_an_output_write_failing_mid_run_is_one_line_status_4_and_damages_nothing(
        tmp_path, monkeypatch, capsys):
    """The output directory turning read-only after the first snapshot (simulated: as root,
    a read-only mode does not stop writes)."""
    import dsph.run.output as output

    real = output.write_snapshot
    calls = []

    def read_only_after_the_first(path, *args, **kw):
        calls.append(path)
        if len(calls) > 1:
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real(path, *args, **kw)

    monkeypatch.setattr(output, "write_snapshot", read_only_after_the_first)
    status = cli.main(["run", str(POIS), "--out", str(tmp_path), "--max-steps", "30",
                       "--set", "output.snapshot_interval=0.012",
                       "--set", "output.diagnostics_interval=0.006"])
    err = capsys.readouterr().err
    assert status == cli.EXIT_RESOURCES == 4
    lines = [ln for ln in err.splitlines() if ln.startswith("dsph: ")]
    assert len(lines) == 1 and "Traceback" not in err
    assert re.match(r"dsph: stopped: step 10: writing the output in .* failed \(Read-only "
                    r"file system: .*snap_00000010.h5\); what was written before is intact",
                    lines[0]), lines[0]
    with h5py.File(tmp_path / "snapshots" / "snap_00000000.h5", "r") as f:
        assert f["position"].shape[0] == 336
    steps = [int(ln.split(",")[0]) for ln in
             (tmp_path / "diagnostics.csv").read_text().splitlines()[1:]]
    assert steps == [0, 5, 10]
    assert not (tmp_path / "summary.json").exists()


def test_exit_statuses_are_documented_in_the_help():
    res = dsph("run", "--help")
    text = " ".join(res.stdout.split())
    for code, meaning in ((0, "done"), (2, "bad input"), (3, "the simulation stopped"),
                          (4, "writing the output failed mid-run"),
                          (130, "aborted by a second Ctrl-C")):
        assert f"{code} {meaning}" in text, code


# --- cost before a run ---------------------------------------------------------------------

def test_check_prints_particles_steps_memory_and_time(short):
    from dsph.run import estimate as est

    res = dsph("check", str(POIS))
    assert res.returncode == 0, res.stderr
    cost = dict(re.findall(r"^# (particles|steps|memory|time): (.*)$", res.stdout, re.M))
    with h5py.File(short / "snapshots" / "snap_00000000.h5", "r") as f:
        n = f["id"].shape[0]  # what the run built, slab by slab on its ranks
    assert cost["particles"] == f"{n:,d}"
    dt = float(re.search(r"^# derived dt = (.*)$", res.stdout, re.M).group(1))
    assert int(cost["steps"].replace(",", "")) == math.ceil(70.0 / dt - 1e-9)
    memory = est.BYTES_PER_PROCESS + n * est.BYTES_PER_PARTICLE["2d"]
    assert cost["memory"].startswith(f"about {memory / 1e6:.3g} MB on 1 rank(s)")
    rate = est.STEPS_PER_SECOND_PER_CORE["2d"]["kick_drift_kick"]  # the case file's
    seconds = n * math.ceil(70.0 / dt - 1e-9) / rate
    assert cost["time"].startswith(f"about {seconds:.0f} s on 1 core(s)")
    assert "with kick_drift_kick" in cost["time"]
    assert "measured on a 2-vCPU machine" in cost["memory"]


def test_check_times_the_thesis_integrator_at_its_own_rate():
    from dsph.run import estimate as est

    def seconds(integrator: str) -> float:
        res = dsph("check", str(POIS), "--set", f'time.integrator="{integrator}"')
        assert res.returncode == 0, res.stderr
        line = re.search(r"^# time: about (\d+) s on 1 core\(s\) \(([0-9.e+]+) particle-steps",
                         res.stdout, re.M)
        assert float(line.group(2)) == float(
            f"{est.STEPS_PER_SECOND_PER_CORE['2d'][integrator]:.3g}")
        return float(line.group(1))

    # two force evaluations a step against one (docs/performance.md measures both)
    assert seconds("predictor_corrector") > 1.3 * seconds("kick_drift_kick")


def test_every_case_kind_has_a_rate_for_every_integrator():
    from dsph.integrators import INTEGRATORS
    from dsph.run import estimate as est

    assert set(est.STEPS_PER_SECOND_PER_CORE) == set(est.BYTES_PER_PARTICLE)
    for kind, rates in est.STEPS_PER_SECOND_PER_CORE.items():
        assert set(rates) == set(INTEGRATORS), kind


def test_a_case_too_big_for_the_memory_is_refused_before_allocating(tmp_path):
    res = dsph("check", str(POIS), "--set", "poiseuille.resolution=100000000")
    assert res.returncode == 0 and "particles: at most 1,200,000,096" in res.stdout
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--set",
               "poiseuille.resolution=100000000")
    assert res.returncode == 2
    line = one_error_line(res)
    assert re.match(r"dsph: error: .*poiseuille.toml: up to 1,200,000,096 particles need about "
                    r".* [GT]B on this node .* but it has .* free", line), line
    assert not list(tmp_path.glob("snapshots/*.h5"))


def test_the_refusal_counts_the_particles_when_the_box_bound_does_not_fit():
    from mpi4py import MPI

    from dsph.cases import make_case
    from dsph.config import load
    from dsph.run.estimate import ResourceError, refuse_if_too_big

    cfg = load(POIS)
    case = make_case(cfg)
    refuse_if_too_big(MPI.COMM_SELF, cfg, case, available=336 * 700.0 + 1)  # fits
    with pytest.raises(ResourceError, match=r" 336 particles need about 235 kB"):
        refuse_if_too_big(MPI.COMM_SELF, cfg, case, available=336 * 700.0 - 1)


# --- what stopped a run --------------------------------------------------------------------

def test_stopped_by_says_t_end_or_max_steps_and_whether_final(short, tmp_path):
    summary = strict_json(short / "summary.json")
    assert summary["stopped_by"] == "max_steps" and summary["final"] is False
    assert strict_json(short / "validation.json")["final"] is False
    res = dsph("run", str(POIS), "--out", str(tmp_path), "--t-end", "0.012")
    assert res.returncode == 0, res.stderr
    summary = strict_json(tmp_path / "summary.json")
    assert summary["stopped_by"] == "t_end" and summary["final"] is True
    assert summary["steps"] == 10
    assert strict_json(tmp_path / "validation.json")["stopped_by"] == "t_end"


def test_a_porous_run_stopped_before_steady_state_says_not_steady(tmp_path):
    from mpi4py import MPI

    from dsph.run import RunLimits, completed, run

    summary = run(MPI.COMM_SELF, channel(10), tmp_path / "cut", RunLimits(5.0, 20))
    assert summary["stopped_by"] == "max_steps" and summary["final"] is False
    v = strict_json(tmp_path / "cut" / "validation.json")
    assert v["steady"] is False and v["note"].startswith("not steady")
    assert not completed(tmp_path / "cut")
    summary = run(MPI.COMM_SELF, channel(10), tmp_path / "steady", RunLimits(5.0, None))
    assert summary["stopped_by"] == "steady" and summary["final"] is True
    v = strict_json(tmp_path / "steady" / "validation.json")
    assert v["steady"] is True and "note" not in v
    assert completed(tmp_path / "steady")


# --- outputs -------------------------------------------------------------------------------

def test_snapshots_say_what_the_kind_and_phase_codes_mean(short, tmp_path):
    with h5py.File(short / "snapshots" / "snap_00000000.h5", "r") as f:
        assert f.attrs["kind_codes"] == f"{FLUID} = fluid, {WALL} = wall (solid ghost particle)"
        assert f.attrs["phase_codes"] == "0 = w (wetting, or the only fluid), 1 = solid"
        assert f.attrs["solid_phase"] == 1 and f.attrs["fluid_phases"] == 1
        kind, phase = f["kind"][...], f["phase"][...]
    assert np.all(phase[kind == WALL] == 1) and np.all(phase[kind == FLUID] == 0)
    res = dsph("run", str(DROPLET), "--out", str(tmp_path), "--max-steps", "0",
               "--set", "droplet.resolution=6")
    assert res.returncode == 0, res.stderr
    with h5py.File(tmp_path / "snapshots" / "snap_00000000.h5", "r") as f:
        assert f.attrs["phase_codes"] == ("0 = w (wetting, or the only fluid), "
                                          "1 = n (non-wetting), 2 = solid")
        assert f.attrs["solid_phase"] == 2 and f.attrs["fluid_phases"] == 2
        kind, phase = f["kind"][...], f["phase"][...]
    assert np.all(phase[kind == WALL] == 2)
    assert set(np.unique(phase[kind == FLUID])) == {0, 1}


def test_json_outputs_are_strict_json_with_null_for_nan(tmp_path):
    """An oscillating droplet stopped after 2 steps has too few rows to fit a period: NaN,
    written as null."""
    res = dsph("run", str(DROPLET), "--out", str(tmp_path), "--max-steps", "2",
               "--set", "droplet.resolution=6", "--set", 'droplet.velocity="rayleigh"')
    assert res.returncode == 0, res.stderr
    v = strict_json(tmp_path / "validation.json")
    assert v["period"] is None and v["period_error"] is None
    for name in ("summary.json", "run.json"):
        strict_json(tmp_path / name)
    assert strict_json(tmp_path / "summary.json")["period"] is None


def _image(path: Path) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(path)


def test_dsph_plot_draws_the_diagnostics_and_the_last_snapshot(short):
    from dsph.io.diagnostics import read_diagnostics
    from dsph.io.plots import draw_diagnostics, draw_snapshot, plotted_columns

    res = dsph("plot", str(short))
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [str(short / "diagnostics.png"), str(short / "snapshot.png")]
    for name in ("diagnostics.png", "snapshot.png"):
        image = _image(short / name)
        assert image.ndim == 3 and min(image.shape[:2]) > 200
        assert len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 20  # not blank
    diag = read_diagnostics(short)
    fig = draw_diagnostics(diag)
    columns = plotted_columns(diag)
    assert columns[:3] == ["kinetic_energy", "max_speed", "max_density_error"]
    assert "centreline_speed" in columns  # the case's own columns too
    drawn = {ax.get_title(): ax.lines[0].get_ydata() for ax in fig.axes if ax.get_visible()}
    assert set(drawn) == set(columns)
    for name in columns:
        assert np.array_equal(drawn[name], diag[name], equal_nan=True), name
    snap = sorted((short / "snapshots").glob("snap_*.h5"))[-1]
    with h5py.File(snap, "r") as f:
        walls = int(np.sum(f["kind"][...] == WALL))
        speed = np.linalg.norm(f["velocity"][...][f["kind"][...] == FLUID], axis=1)
    fig = draw_snapshot(snap)
    solid, fluid = fig.axes[0].collections
    assert len(solid.get_offsets()) == walls
    assert np.allclose(solid.get_facecolor()[0][:3], 0.6)  # grey
    assert np.array_equal(fluid.get_array(), speed)


def test_dsph_plot_draws_the_permeability_of_a_porous_run(tmp_path):
    from mpi4py import MPI

    from dsph.io.diagnostics import read_diagnostics
    from dsph.io.plots import draw_permeability
    from dsph.run import RunLimits, run

    run(MPI.COMM_SELF, channel(10), tmp_path, RunLimits(5.0, 40))
    res = dsph("plot", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert str(tmp_path / "permeability.png") in res.stdout.split()
    assert _image(tmp_path / "permeability.png").shape[:2] == (374, 550)  # (5, 3.4) at 110
    diag = read_diagnostics(tmp_path)
    ax = draw_permeability(diag, 1e-6 / 12).axes[0]
    assert np.array_equal(ax.lines[0].get_ydata(), diag["permeability"])
    assert list(ax.lines[1].get_ydata()) == [1e-6 / 12] * 2  # H^2 / 12


def test_dsph_plot_of_a_directory_without_a_run_is_one_line(tmp_path):
    res = dsph("plot", str(tmp_path))
    assert res.returncode == 2
    assert "no diagnostics.csv" in one_error_line(res)


def test_overwrite_keeps_the_old_run_when_the_new_case_is_refused(tmp_path):
    """--overwrite clears a directory only once every input is accepted: a case refused for
    a bad value leaves the old run's files as they were."""
    out = tmp_path / "out"
    assert dsph("run", str(POIS), "--out", str(out), "--max-steps", "2").returncode == 0
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    res = dsph("run", str(POIS), "--out", str(out), "--overwrite", "--set", "time.dt=1.0")
    assert res.returncode == 2 and "[time] dt" in one_error_line(res)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
