"""Porous-flow machinery against closed forms: the permeability of a plane channel is H^2/12,
and steady-state detection stops a run once the kinetic energy has settled."""

import csv
import math

import numpy as np
import pytest
from mpi4py import MPI

from dsph.analysis.references import square_cylinders_k_over_d2
from dsph.analysis.steady import SteadyState
from dsph.config import resolve
from dsph.run import RunLimits, run


def test_steady_state_on_an_exponential_approach():
    # E(t) = 1 - exp(-t): the change over the window W is exp(-t) (exp(W) - 1), E ~ 1
    s = SteadyState(tolerance=1e-3, window=0.5)
    t_hit = None
    for i in range(2000):
        t = 0.01 * i
        change = s.update(t, 1.0 - math.exp(-t))
        if t < 0.5 - 1e-12:
            assert change == math.inf
        if s.steady and t_hit is None:
            t_hit = t
    exact = math.log((math.exp(0.5) - 1) / 1e-3)
    assert t_hit == pytest.approx(exact, abs=0.02)


def channel(resolution: int, kernel: str = "quintic", transport_pressure: float = 0.0):
    return resolve({
        "case": {"builder": "plane_channel", "dim": 2},
        "plane_channel": {"width": 1e-3, "resolution": resolution, "columns": 8},
        "fluid": {"density": 1000.0, "viscosity": 1e-3},
        "body_force": {"acceleration": [0.01, 0.0]},
        "sph": {"kernel": kernel, "background_pressure": 0.02,
                "transport_pressure": transport_pressure},
        "steady": {"window": 0.05, "tolerance": 1e-5},
        "time": {"t_end": 5.0}, "output": {"diagnostics_interval": 0.01}}, source="channel")


def test_plane_channel_permeability_is_h2_over_12(tmp_path):
    summary = run(MPI.COMM_SELF, channel(20), tmp_path, RunLimits(5.0, None))
    # viscous time H^2 / nu = 1 s: steady (to 1e-5 per 0.05 s) well before t_end
    assert summary["stopped_by"] == "steady"
    assert 0.5 < summary["steady_at"] < 3.0
    # measured 0.75 % at H/dx = 20 (3.8 % at 10, 0.08 % at 40)
    assert summary["permeability"] == pytest.approx(1e-6 / 12.0, rel=0.015)
    assert summary["porosity_discretised"] == pytest.approx(1.0, abs=1e-12)
    # (5.4) at steady state the wall drag balances the body force (measured 1 + 5e-5), and
    # between flat plates it is all skin friction; straight streamlines: T_M = 1
    assert summary["drag_over_body_force"] == pytest.approx(1.0, abs=2e-3)
    assert abs(summary["drag_form"]) < 1e-3 * summary["drag_total"]
    assert summary["tortuosity_bound"] == pytest.approx(1.0, abs=1e-6)
    with open(tmp_path / "diagnostics.csv") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["energy_change"]) < 1e-5
    assert float(rows[-1]["permeability"]) == pytest.approx(summary["permeability"])


def square_array(solid_fraction: float, resolution: int, kernel: str = "quintic",
                 transport_pressure: float = 0.0, stop_when_steady: bool = True):
    return resolve({
        "case": {"builder": "fibres", "dim": 2},
        "fibres": {"arrangement": "square", "porosity": 1 - solid_fraction, "length": 1e-3,
                   "resolution": resolution},
        "fluid": {"density": 1000.0, "viscosity": 1e-3},
        "body_force": {"acceleration": [0.01, 0.0]},
        "sph": {"kernel": kernel, "background_pressure": 0.02,
                "transport_pressure": transport_pressure},
        "steady": {"window": 0.05, "tolerance": 1e-5, "stop": stop_when_steady},
        "time": {"t_end": 3.0}, "output": {"diagnostics_interval": 0.005}}, source="square")


@pytest.mark.parametrize("c", [0.4, 0.5])
def test_square_fibre_array_against_sangani_acrivos(tmp_path, c):
    # measured at 40 particles per cell: c = 0.1 -2.4 %, 0.2 -0.2 %, 0.3 -4.1 %, 0.4 +3.1 %,
    # 0.5 -3.1 %; the dense arrays settle fastest, so they are the ones tested here
    summary = run(MPI.COMM_SELF, square_array(c, 40), tmp_path, RunLimits(3.0, None))
    assert summary["stopped_by"] == "steady"
    assert summary["k_over_D2"] == pytest.approx(square_cylinders_k_over_d2(1 - c), rel=0.10)


def test_permeability_tensor_of_a_square_array_is_isotropic(tmp_path):
    import importlib.util
    import json
    from pathlib import Path

    tool = Path(__file__).resolve().parents[1] / "tools" / "permeability_tensor.py"
    spec = importlib.util.spec_from_file_location("permeability_tensor", tool)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    case = tmp_path / "square.toml"
    case.write_text(square_array(0.5, 40).to_toml())
    assert module.main([str(case), "--out", str(tmp_path / "tensor")]) == 0
    report = json.loads((tmp_path / "tensor" / "permeability_tensor.json").read_text())
    k = np.array(report["k_over_D2"])
    # the array and the particle lattice are both invariant under x <-> y
    assert k[0, 0] == pytest.approx(k[1, 1], rel=1e-3)
    assert abs(k[0, 1]) < 1e-3 * k[0, 0] and abs(k[1, 0]) < 1e-3 * k[0, 0]
    assert k[0, 0] == pytest.approx(square_cylinders_k_over_d2(0.5), rel=0.10)
