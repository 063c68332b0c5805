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
