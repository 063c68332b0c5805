"""Validation cases of chapter 4 run from their case files at test settings, against the
analytic solution (§4.1) and the published benchmark (§4.2)."""

from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from dsph.cases.poiseuille import series_velocity
from dsph.config import load
from dsph.run import RunLimits, run

ROOT = Path(__file__).resolve().parents[1]


def test_series_solution_limits():
    """The series starts from rest and tends to the parabola g rho y (L - y) / (2 mu)."""
    y = np.linspace(0.05, 0.95, 19)
    assert np.max(np.abs(series_velocity(y, 0.0, 0.1, 1.0, 0.01, 1.0))) < 2e-5
    steady = 0.1 / (2 * 0.01) * y * (1 - y)
    assert np.allclose(series_velocity(y, 1e4, 0.1, 1.0, 0.01, 1.0), steady, rtol=1e-12)


@pytest.fixture(scope="module")
def poiseuille(tmp_path_factory):
    """The acceptance case (L/dx = 20, quintic) run to t = 70 s, where the transient left is
    below 0.1 % of the peak speed."""
    out = tmp_path_factory.mktemp("poiseuille")
    cfg = load(ROOT / "runs" / "poiseuille.toml", ["output.snapshot_interval=35.0"])
    return run(MPI.COMM_SELF, cfg, out, RunLimits(t_end=70.0, max_steps=None)), out


def test_poiseuille_transient_profiles_within_two_percent(poiseuille):
    summary, _ = poiseuille
    times = [c["time_requested"] for c in summary["checks"]]
    assert times == [2.0, 10.0, 30.0]
    for c in summary["checks"]:
        # max over all fluid particles of |u - u_series| / (g rho L^2 / 8 mu)
        assert c["profile_error"] < 0.02, c


def test_poiseuille_steady_centreline_within_one_percent(poiseuille):
    summary, out = poiseuille
    assert summary["centreline_error"] < 0.01
    assert summary["profile_error_vs_series"] < 0.02
    assert (out / "validation.png").stat().st_size > 10_000
    header = (out / "diagnostics.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["step", "time", "dt", "kinetic_energy", "max_speed",
                          "max_density_error"]


def test_cavity_re100_low_resolution_against_ghia(tmp_path):
    """Re = 100 at L/dx = 30 (the acceptance run is L/dx = 100). Tolerances for this coarse
    resolution: RMS difference to Ghia et al. (1982) below 0.07 U_lid (u on the vertical
    centreline) and 0.05 U_lid (v on the horizontal one); measured 0.03-0.05 and 0.015."""
    cfg = load(ROOT / "runs" / "cavity.toml", ["cavity.resolution=30",
                                              "output.snapshot_interval=15.0"])
    summary = run(MPI.COMM_SELF, cfg, tmp_path, RunLimits(t_end=15.0, max_steps=None))
    assert summary["ghia_rms_u"] < 0.07
    assert summary["ghia_rms_v"] < 0.05
    # the flow is driven by the lid: a still fluid would miss Ghia's profile by far more
    assert (tmp_path / "validation.png").stat().st_size > 10_000


def test_snapshots_follow_the_contract_and_xdmf_points_at_them(poiseuille):
    import xml.etree.ElementTree as ET

    import h5py

    _, out = poiseuille
    snaps = sorted((out / "snapshots").glob("snap_*.h5"))
    assert [s.name for s in snaps[:1]] == ["snap_00000000.h5"]
    assert len(snaps) == 3  # t = 0, 35, 70
    with h5py.File(snaps[-1], "r") as f:
        assert {"time", "step", "dim", "dx", "h", "kernel"} <= set(f.attrs)
        assert f.attrs["time"] == pytest.approx(70.0, abs=2e-3)
        n = f["id"].shape[0]
        assert f["position"].shape == (n, 2) and f["velocity"].shape == (n, 2)
        for name in ("pressure", "density", "kind", "phase"):
            assert f[name].shape == (n,)
        assert len(np.unique(f["id"][...])) == n
        density = f["density"][...][f["kind"][...] == 0]
        assert np.all(np.abs(density - 1.0) < 0.01)  # Delta rho = 1 % by construction
    tree = ET.parse(out / "snapshots.xdmf")
    items = [d.text for d in tree.iter("DataItem")]
    assert len(items) == 3 * 7
    for ref in items:
        file, path = ref.split(":")
        with h5py.File(out / file, "r") as f:
            assert path.lstrip("/") in f
