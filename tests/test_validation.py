"""Validation cases of chapter 4 run from their case files at test settings, against the
analytic solution (§4.1) and the published benchmark (§4.2)."""

from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from dsph.cases.poiseuille import series_velocity
from dsph.config import load
from dsph.run import RunLimits, run, setup

ROOT = Path(__file__).resolve().parents[1]


def test_series_solution_limits():
    """The series starts from rest and tends to the parabola g rho y (L - y) / (2 mu)."""
    y = np.linspace(0.05, 0.95, 19)
    assert np.max(np.abs(series_velocity(y, 0.0, 0.1, 1.0, 0.01, 1.0))) < 2e-5
    steady = 0.1 / (2 * 0.01) * y * (1 - y)
    assert np.allclose(series_velocity(y, 1e4, 0.1, 1.0, 0.01, 1.0), steady, rtol=1e-12)


class SavedFigures:
    """Figures saved while it is active (matplotlib's Figure.savefig wrapped), to check the
    data a case plotted, not only that a file appeared."""

    def __enter__(self):
        from matplotlib.figure import Figure

        self.saved: dict[str, object] = {}
        self._patch = pytest.MonkeyPatch()
        original = Figure.savefig

        def savefig(fig, path, *args, **kw):
            self.saved[Path(path).name] = fig
            return original(fig, path, *args, **kw)

        self._patch.setattr(Figure, "savefig", savefig)
        return self

    def __exit__(self, *exc):
        self._patch.undo()


def decoded(path: Path) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(path)


def assert_picture(path: Path, size: tuple[int, int]) -> None:
    """The PNG decodes to (height, width) pixels and is not blank."""
    image = decoded(path)
    assert image.shape[:2] == size
    assert len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 50


@pytest.fixture(scope="module")
def poiseuille(tmp_path_factory):
    """The acceptance case (L/dx = 20, quintic) run to t = 70 s, where the transient left is
    below 0.1 % of the peak speed."""
    out = tmp_path_factory.mktemp("poiseuille")
    cfg = load(ROOT / "runs" / "poiseuille.toml", ["output.snapshot_interval=35.0"])
    with SavedFigures() as figures:
        summary = run(MPI.COMM_SELF, cfg, out, RunLimits(t_end=70.0, max_steps=None))
    return summary, out, figures.saved["validation.png"]


def test_poiseuille_transient_profiles_within_two_percent(poiseuille):
    summary, _, _ = poiseuille
    times = [c["time_requested"] for c in summary["checks"]]
    assert times == [2.0, 10.0, 30.0]
    for c in summary["checks"]:
        # max over all fluid particles of |u - u_series| / (g rho L^2 / 8 mu)
        assert c["profile_error"] < 0.02, c


def test_poiseuille_steady_centreline_within_one_percent(poiseuille):
    summary, out, figure = poiseuille
    assert summary["centreline_error"] < 0.01
    assert summary["profile_error_vs_series"] < 0.02
    assert_picture(out / "validation.png", (585, 780))  # (6, 4.5) in at 130 dpi
    # the plot: the series at the check times (the steps nearest 2, 10, 30 s) and the end
    # (70 s), and the SPH row means on top of each within 2 % of the peak speed
    # g L^2 / (8 nu) = 1.25 m/s
    lines = figure.axes[0].lines
    series = [ln for ln in lines if ln.get_marker() in ("None", None, "")]
    sph = [ln for ln in lines if ln.get_marker() == "o"]
    assert len(series) == len(sph) == 4
    times = [c["time"] for c in summary["checks"]] + [summary["time"]]
    assert times == pytest.approx([2.0, 10.0, 30.0, 70.0], abs=2e-3)
    for t, curve, points in zip(times, series, sph, strict=True):
        y = curve.get_ydata()
        assert np.allclose(curve.get_xdata(), series_velocity(y, t, 0.1, 1.0, 0.01, 1.0),
                           rtol=0, atol=1e-12), t
        expected = series_velocity(points.get_ydata(), t, 0.1, 1.0, 0.01, 1.0)
        assert np.isfinite(points.get_xdata()).sum() >= 18, t  # rows across the gap
        assert np.nanmax(np.abs(points.get_xdata() - expected)) < 0.02 * 1.25, t
    header = (out / "diagnostics.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["step", "time", "dt", "kinetic_energy", "max_speed",
                          "max_density_error"]


def test_cavity_re100_low_resolution_against_ghia(tmp_path):
    """Re = 100 at L/dx = 30 (the acceptance run is L/dx = 100). Tolerances for this coarse
    resolution: RMS difference to Ghia et al. (1982) below 0.07 U_lid (u on the vertical
    centreline) and 0.05 U_lid (v on the horizontal one); measured 0.03-0.05 and 0.015."""
    cfg = load(ROOT / "runs" / "cavity.toml", ["cavity.resolution=30",
                                              "output.snapshot_interval=15.0"])
    with SavedFigures() as figures:
        summary = run(MPI.COMM_SELF, cfg, tmp_path, RunLimits(t_end=15.0, max_steps=None))
    assert summary["ghia_rms_u"] < 0.07
    assert summary["ghia_rms_v"] < 0.05
    # the flow is driven by the lid: a still fluid would miss Ghia's profile by far more
    assert_picture(tmp_path / "validation.png", (650, 715))  # (5.5, 5) in at 130 dpi
    # the plot: both SPH centrelines and Ghia's points of Re = 100 as tabulated
    from dsph.cases.cavity import ghia_data

    lines = {ln.get_label(): ln for ln in figures.saved["validation.png"].axes[0].lines}
    ghia = ghia_data(100.0)
    assert np.array_equal(lines["Ghia et al. (1982) u"].get_xdata(), ghia["u_vertical"][:, 1])
    assert np.array_equal(lines["Ghia et al. (1982) v"].get_ydata(),
                          ghia["v_horizontal"][:, 1])
    u_line = lines["SPH $U_1(X_1=L/2)$"].get_xdata()
    assert u_line.max() > 0.5 and u_line.min() < -0.1  # towards the lid, back below


def test_cavity_lid_corners_keep_the_fluid_in_at_the_thesis_resolution(tmp_path):
    """L/dx = 300 (the thesis' Re = 400 resolution), 90 steps of the impulsive start: with
    the corner blocks moving with the lid a fluid particle was pushed 0.32 dx past the
    top-right corner's surface and the run stopped at step 66 (density deviation 0.1); at
    rest with the side walls the fluid stays within 0.15 dx of the walls (measured 0.08)."""
    cfg = load(ROOT / "runs" / "cavity.toml", ["cavity.resolution=300",
                                              "output.snapshot_interval=15.0",
                                              "output.diagnostics_interval=0.001"])
    summary = run(MPI.COMM_SELF, cfg, tmp_path, RunLimits(t_end=15.0, max_steps=90))
    assert summary["steps"] == 90 and summary["stopped_by"] == "max_steps"
    rows = (tmp_path / "diagnostics.csv").read_text().splitlines()
    column = rows[0].split(",").index("wall_penetration")
    reach = [float(r.split(",")[column]) for r in rows[1:]]
    assert len(reach) > 10 and max(reach) < 0.15


def test_snapshots_follow_the_contract_and_xdmf_points_at_them(poiseuille):
    import xml.etree.ElementTree as ET

    import h5py

    _, out, _ = poiseuille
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


def test_cavity_centrelines_do_not_depend_on_a_reorder_at_sampling():
    """The first state_fields() of a state may rebuild the lists and store the particles in
    cell order; the centreline samples must be taken from the particles as they are then."""
    cfg = load(ROOT / "runs" / "cavity.toml", ["cavity.resolution=20"])
    case, sim = setup(MPI.COMM_SELF, cfg)
    for _ in range(3):
        sim.advance()
    coords = np.array([0.2, 0.5, 0.9])
    sim.particles.reorder(np.random.default_rng(1).permutation(sim.particles.n))
    sim.rebuild_provisional(sim.particles.x)  # lists of this order; rebuilt properly next
    sim.ownership.sorted_at = -10**6  # so that the rebuild stores the particles in cell order
    first = case.sample_centrelines(sim, coords)
    again = case.sample_centrelines(sim, coords)
    assert np.all(np.isfinite(first[0])) and np.any(first[0] != 0.0)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
