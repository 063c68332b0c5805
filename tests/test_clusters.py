"""Disconnected wetting clusters and their classes (6.7) on constructed particle sets with a
known answer, the minimum bounding boxes, and the Euler characteristic of simple shapes."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from dsph.analysis import clusters, euler
from dsph.analysis.bounding_box import min_area_rectangle, min_volume_box
from dsph.domain import Domain

ROOT = Path(__file__).resolve().parents[1]
DX = 1e-4
W, N, S = 0, 1, 2
P_N = 1000.0  # pressure of the non-wetting phase everywhere


@dataclass
class Scene:
    """Lattice particles (spacing DX, sites at (i + 1/2) DX) with phases and pressures."""

    grid: np.ndarray  # site coordinates in units of DX
    phase: np.ndarray
    pressure: np.ndarray
    domain: Domain
    reservoir_x: float  # in DX: particles beyond are in the wetting reservoir
    masks: dict

    @property
    def x(self) -> np.ndarray:
        return self.grid * DX

    @property
    def volume(self) -> np.ndarray:
        return np.full(len(self.grid), DX**self.grid.shape[1])

    @property
    def ids(self) -> np.ndarray:
        return np.arange(len(self.grid)) + 100

    @property
    def reservoir(self) -> np.ndarray:
        return self.grid[:, 0] > self.reservoir_x

    @property
    def fluid_volume(self) -> float:
        return float(np.count_nonzero(self.phase != S)) * DX**self.grid.shape[1]

    def analyse(self, **options) -> clusters.ClusterAnalysis:
        return clusters.analyse(self.x, self.ids, self.phase, self.volume, self.pressure,
                                self.domain, DX, self.reservoir, self.fluid_volume, **options)


def sites(*counts: int) -> np.ndarray:
    return np.indices(counts).reshape(len(counts), -1).T + 0.5


def distance(grid: np.ndarray, centre, lengths=None) -> np.ndarray:
    """Distance to centre (in DX), minimum image along axes with a length."""
    d = grid - np.asarray(centre, dtype=float)
    for a, length in enumerate(lengths or []):
        if length:
            d[:, a] -= length * np.rint(d[:, a] / length)
    return np.linalg.norm(d, axis=1)


def drainage_scene() -> Scene:
    """A 120 x 80 dx sample, periodic along e2, the wetting reservoir beyond X1 = 110 dx, n
    elsewhere at P_N, and four fibres carrying: a film one particle thick round fibre A; a
    cap on fibre B (p_w = P_N - 100); a pendular bridge between fibres C and D (p_w = P_N +
    100); a blob cut by the periodic boundary (p_w = P_N + 50); a blob touching the reservoir."""
    nx, ny = 120, 80
    g = sites(nx, ny)
    phase = np.full(len(g), N)
    pressure = np.full(len(g), P_N)
    fibres = {"A": ((28, 40), 24), "B": ((70, 20), 10), "C": ((70, 55), 10),
              "D": ((92, 55), 10)}
    solid = np.zeros(len(g), dtype=bool)
    for centre, radius in fibres.values():
        solid |= distance(g, centre) < radius
    r_a = distance(g, fibres["A"][0])
    masks = {
        "film": (r_a >= 24) & (r_a < 25),
        "cap": ~solid & (distance(g, (70, 30)) < 6),
        # round the 2 dx gap between the fibres: closer than 8 dx to both surfaces together
        "bridge": ~solid & (distance(g, fibres["C"][0]) + distance(g, fibres["D"][0]) < 28),
        "blob": distance(g, (100, 0), [None, ny]) < 5,
        "reservoir": g[:, 0] > 110,
        "touch": distance(g, (105, 40)) < 6,
    }
    phase[solid] = S
    for name, p in (("film", P_N - 10), ("cap", P_N - 100), ("bridge", P_N + 100),
                    ("blob", P_N + 50), ("reservoir", P_N), ("touch", P_N)):
        phase[masks[name]] = W
        pressure[masks[name]] = p
    domain = Domain((0.0, 0.0), (nx * DX, ny * DX), (False, True))
    return Scene(g, phase, pressure, domain, 110, masks)


def row_of(table: clusters.ClusterTable, scene: Scene, name: str) -> int:
    """The table row of the cluster made of the scene's mask `name` (its lowest id)."""
    lowest = int(scene.ids[scene.masks[name]].min())
    found = np.flatnonzero(table.min_id == lowest)
    assert len(found) == 1, name
    return int(found[0])


@pytest.fixture(scope="module")
def drainage():
    scene = drainage_scene()
    return scene, scene.analyse()


def test_film_cap_bridge_and_blob_get_their_classes(drainage):
    scene, result = drainage
    t = result.table
    assert len(t) == 4
    expected = {"film": clusters.FILM, "cap": clusters.CAP, "bridge": clusters.PENDULAR,
                "blob": clusters.PENDULAR}
    for name, cls in expected.items():
        k = row_of(t, scene, name)
        assert t.cls[k] == cls, name
        assert t.particles[k] == np.count_nonzero(scene.masks[name]), name
    film, cap = row_of(t, scene, "film"), row_of(t, scene, "cap")
    assert t.hull_ratio[film] < 0.1 < t.hull_ratio[cap]
    # every n particle in a box is at P_N and every w particle in it belongs to the cluster
    assert t.pc_bbox[cap] == pytest.approx(100.0, rel=1e-12)
    assert t.pc_bbox[row_of(t, scene, "bridge")] == pytest.approx(-100.0, rel=1e-12)
    assert t.pc_bbox[row_of(t, scene, "blob")] == pytest.approx(-50.0, rel=1e-12)
    assert t.box_n[row_of(t, scene, "bridge")] > 0  # the menisci leave n in the box


def test_saturations_are_the_clusters_volumes_over_the_fluid(drainage):
    scene, result = drainage
    fluid = np.count_nonzero(scene.phase != S)
    count = {k: np.count_nonzero(v) for k, v in scene.masks.items()}
    tot = result.totals
    assert tot["saturation_film"] == pytest.approx(count["film"] / fluid, rel=1e-12)
    assert tot["saturation_cap"] == pytest.approx(count["cap"] / fluid, rel=1e-12)
    assert tot["saturation_pendular"] == pytest.approx(
        (count["bridge"] + count["blob"]) / fluid, rel=1e-12)
    assert tot["saturation_unresolved"] == tot["saturation_spanning"] == 0.0
    assert (tot["clusters_film"], tot["clusters_cap"], tot["clusters_pendular"]) == (1, 1, 2)
    connected = np.count_nonzero(scene.masks["reservoir"] | scene.masks["touch"])
    assert tot["saturation_w_connected"] == pytest.approx(connected / fluid, rel=1e-12)


def test_connected_saturation_counts_only_the_sample(drainage):
    """With the sample x < 110 dx, the reservoir's own w is not in the sample's connected
    saturation: only the part of the blob touching the reservoir that lies in the sample."""
    scene, _ = drainage
    sample = scene.x[:, 0] < 110 * DX
    fluid = np.count_nonzero((scene.phase != S) & sample)
    result = clusters.analyse(scene.x, scene.ids, scene.phase, scene.volume, scene.pressure,
                              scene.domain, DX, scene.reservoir, fluid * DX**2, sample=sample)
    touching = np.count_nonzero(scene.masks["touch"] & sample)
    assert 0 < touching < np.count_nonzero(scene.masks["touch"])
    assert result.totals["saturation_w_connected"] == pytest.approx(touching / fluid,
                                                                    rel=1e-12)
    assert result.totals["clusters_disconnected"] == 4


def test_cluster_cut_by_the_periodic_boundary_is_one(drainage):
    scene, result = drainage
    t = result.table
    k = row_of(t, scene, "blob")
    ny = scene.domain.length[1] / DX
    # centred on the periodic face y = 0: reported inside the box, at 0 or the period
    y = t.centroid[k, 1] / DX
    assert min(y, ny - y) < 1e-9
    assert t.centroid[k, 0] / DX == pytest.approx(100.0, abs=1e-9)
    assert sorted(t.box_lengths[k] / DX) == pytest.approx([10.0, 10.0], abs=1e-9)


def test_cluster_touching_the_reservoir_is_connected_and_left_out(drainage):
    scene, result = drainage
    touch_ids = set(scene.ids[scene.masks["touch"]].tolist())
    assert not touch_ids & set(result.table.min_id.tolist())
    assert result.totals["clusters_connected"] == 1  # the reservoir and the blob touching it
    assert result.totals["clusters"] == 5


def test_table_rows_name_every_column(drainage):
    scene, result = drainage
    rows = result.table.rows(scene.fluid_volume)
    assert list(rows[0]) == clusters.ClusterTable.columns(2)
    assert [r["class"] for r in rows] == result.table.class_names
    assert {"id", "particles", "volume", "saturation", "centroid_x", "hull_ratio", "pc_bbox",
            "box_centre_y", "box_length_2", "box_axis_2_y"} <= set(rows[0])


def test_bulk_mask_without_n_leaves_the_class_unresolved():
    scene = drainage_scene()
    result = scene.analyse(bulk=scene.phase != N)
    t = result.table
    assert np.isnan(t.pc_bbox).all()
    assert t.cls[row_of(t, scene, "cap")] == clusters.UNRESOLVED
    assert t.cls[row_of(t, scene, "film")] == clusters.FILM  # by its hull alone


def test_band_round_the_periodic_axis_spans():
    g = sites(40, 30)
    phase = np.where((g[:, 0] > 10) & (g[:, 0] < 14), W, N)
    domain = Domain((0.0, 0.0), (40 * DX, 30 * DX), (False, True))
    scene = Scene(g, phase, np.full(len(g), P_N), domain, 39, {})
    result = scene.analyse()
    assert result.table.cls.tolist() == [clusters.SPANNING]
    assert np.isnan(result.table.hull_volume[0]) and np.isnan(result.table.centroid).all()
    assert result.totals["saturation_spanning"] == pytest.approx(120 / 1200, rel=1e-12)


def test_cube_across_every_periodic_face_is_one_cluster_with_its_hull():
    g = sites(12, 10, 8)
    near = np.all(np.minimum(g, np.array([12, 10, 8]) - g) < 2.0, axis=1)  # 4^3 at corners
    phase = np.where(near, W, N)
    domain = Domain((0.0,) * 3, (12 * DX, 10 * DX, 8 * DX), (True, True, True))
    scene = Scene(g, phase, np.full(len(g), P_N), domain, 99, {})
    t = scene.analyse().table
    assert len(t) == 1 and t.particles[0] == 64
    assert t.hull_volume[0] == pytest.approx(64 * DX**3, rel=1e-9)
    assert t.hull_ratio[0] == pytest.approx(1.0, rel=1e-9)
    assert t.box_lengths[0] / DX == pytest.approx([4.0, 4.0, 4.0], rel=1e-9)
    assert t.cls[0] == clusters.UNRESOLVED  # no n particle in its box (P_C^bbox undefined)


def test_disorder_keeps_clusters_thicker_than_one_particle():
    # +-0.2 dx of disorder breaks the film one particle thick (neighbours up to 2 dx apart)
    # but not the clusters a few particles thick
    scene = drainage_scene()
    rng = np.random.default_rng(2)
    scene.grid = scene.grid + rng.uniform(-0.2, 0.2, scene.grid.shape)
    t = scene.analyse().table
    for name, cls in (("cap", clusters.CAP), ("bridge", clusters.PENDULAR),
                      ("blob", clusters.PENDULAR)):
        k = row_of(t, scene, name)
        assert t.cls[k] == cls and t.particles[k] == np.count_nonzero(scene.masks[name])


def test_images_that_disagree_round_a_loop_wrap():
    # a ring of four nodes whose images add up to one period: it wraps; a tree does not
    i, j = np.array([0, 1, 2, 3, 5]), np.array([1, 2, 3, 0, 6])
    m = np.array([[0], [0], [0], [1], [1]])
    labels, phi, wraps = clusters.components_with_images(7, i, j, m)
    assert labels.tolist() == [0, 0, 0, 0, 1, 2, 2]
    assert wraps.tolist() == [True, False, False]
    assert phi[6, 0] - phi[5, 0] == 1


def test_minimum_area_rectangle_of_a_rotated_rectangle():
    rng = np.random.default_rng(4)
    t = 0.3
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    pts = rng.uniform([-3.0, -1.0], [3.0, 1.0], size=(200, 2))
    pts = np.vstack([pts, [[-3, -1], [3, -1], [3, 1], [-3, 1]]]) @ rot.T + [5.0, 2.0]
    box = min_area_rectangle(pts)
    assert box.volume == pytest.approx(12.0, rel=1e-9)
    assert box.contains(pts + 1e-9 * (box.centre - pts)).all()
    assert np.allclose(box.centre, [5.0, 2.0])


def test_box_in_3d_flush_with_a_face_of_a_rotated_box():
    rng = np.random.default_rng(6)
    a, b = 0.4, 0.7
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    corners = np.array(np.meshgrid([-2, 2], [-1, 1], [-0.5, 0.5], indexing="ij")).reshape(3, -1).T
    pts = np.vstack([rng.uniform([-2, -1, -0.5], [2, 1, 0.5], size=(300, 3)), corners])
    box = min_volume_box(pts @ (rz @ rx).T)
    assert box.volume == pytest.approx(8.0, rel=1e-9)
    assert sorted(2 * box.half) == pytest.approx([1.0, 2.0, 4.0], rel=1e-9)


def test_inputs_that_do_not_fit_are_refused():
    scene = drainage_scene()
    with pytest.raises(ValueError, match="pressure must have one value per particle"):
        clusters.analyse(scene.x, scene.ids, scene.phase, scene.volume, scene.pressure[:-1],
                         scene.domain, DX, scene.reservoir, scene.fluid_volume)
    with pytest.raises(ValueError, match="fluid volume must be positive"):
        clusters.analyse(scene.x, scene.ids, scene.phase, scene.volume, scene.pressure,
                         scene.domain, DX, scene.reservoir, 0.0)
    with pytest.raises(ValueError, match="shorter than twice"):
        scene.analyse(connection=50.0)


# ------------------------------------------------------------------ Euler characteristic
def chi_of(mask: np.ndarray, periodic) -> int:
    g = sites(*mask.shape)
    domain = Domain((0.0,) * mask.ndim, tuple(np.array(mask.shape) * DX), tuple(periodic))
    return euler.euler_characteristics(g * DX, mask.reshape(-1).astype(int), domain, DX,
                                       phases=[1])[1]


def radius_grid(*shape: int) -> np.ndarray:
    g = sites(*shape) - np.array(shape) / 2
    return np.linalg.norm(g, axis=1).reshape(shape), g


def test_euler_characteristic_in_2d():
    r, _ = radius_grid(30, 30)
    assert chi_of(r < 8, (False, False)) == 1  # disc
    assert chi_of((r < 10) & (r > 5), (False, False)) == 0  # annulus
    assert chi_of(r >= 8, (True, True)) == -1  # a torus with a hole
    assert chi_of(np.ones((6, 5), dtype=bool), (True, True)) == 0  # the torus


def test_euler_characteristic_in_2d_is_components_minus_holes():
    mask = np.random.default_rng(1).random((40, 40)) < 0.45
    components = ndimage.label(mask, structure=np.ones((3, 3)))[1]
    background, count = ndimage.label(~mask)  # 4-connected
    edges = np.concatenate([background[0], background[-1], background[:, 0],
                            background[:, -1]])
    holes = count - len(set(edges.tolist()) - {0})
    assert chi_of(mask, (False, False)) == components - holes


def test_euler_characteristic_in_3d():
    r, g = radius_grid(20, 20, 20)
    assert chi_of(r < 6, (False,) * 3) == 1  # ball
    assert chi_of((r < 8) & (r > 4), (False,) * 3) == 2  # hollow sphere
    ring = np.hypot(np.hypot(g[:, 0], g[:, 1]) - 5, g[:, 2]).reshape(r.shape)
    assert chi_of(ring < 2.5, (False,) * 3) == 0  # solid torus
    assert chi_of(ring < 2.5, (True,) * 3) == 0  # the same inside a periodic box


def test_voxels_need_a_whole_number_of_dx_unless_no_phase_is_asked_for():
    g = sites(10, 10)
    domain = Domain((0.0, 0.0), (10.5 * DX, 10 * DX), (False, True))
    scene = Scene(g, np.where(g[:, 0] < 3, W, N), np.full(len(g), P_N), domain, 99, {})
    with pytest.raises(ValueError, match="whole number"):
        scene.analyse()
    result = scene.analyse(euler_phases=())
    assert result.euler == {} and result.table.cls.tolist() == [clusters.SPANNING]


def test_distributed_analysis_on_one_rank_is_the_serial_one():
    # one rank is its own periodic neighbour: the film round fibre A and the blob at y = 0
    # close through copies of its own particles
    from mpi4py import MPI

    from dsph.analysis.distributed_clusters import analyse_distributed
    from dsph.parallel.decomposition import equal_slabs

    scene = drainage_scene()
    serial = scene.analyse()
    slabs = equal_slabs(scene.domain, 1, 1, DX, 4 * DX)
    one = analyse_distributed(MPI.COMM_SELF, slabs, scene.domain, scene.x, scene.ids,
                              scene.phase, scene.volume, scene.pressure, DX, scene.reservoir,
                              scene.fluid_volume)
    assert one.table.class_names == serial.table.class_names
    assert np.array_equal(one.table.min_id, serial.table.min_id)
    assert np.allclose(one.table.pc_bbox, serial.table.pc_bbox, rtol=1e-12)
    assert one.euler == serial.euler
    assert one.totals == pytest.approx(serial.totals, rel=1e-12)


def test_bulk_mask_keeps_the_particles_away_from_the_other_fluid():
    scene = drainage_scene()
    bulk = clusters.no_other_fluid_within(scene.x, scene.phase, scene.domain, 2.0 * DX)
    assert not bulk[scene.phase == S].any()
    assert not bulk[scene.masks["film"]].any()  # one particle thick, n on both sides
    t_all, t_bulk = scene.analyse().table, scene.analyse(bulk=bulk).table
    k = row_of(t_bulk, scene, "cap")
    assert 0 < t_bulk.box_w[k] < t_all.box_w[k] and 0 < t_bulk.box_n[k] < t_all.box_n[k]
    assert t_bulk.pc_bbox[k] == pytest.approx(100.0, rel=1e-12)
    # the blob's box holds no n particle 2 dx away from w: no P_C^bbox, not a class
    k = row_of(t_bulk, scene, "blob")
    assert t_bulk.box_n[k] == 0 and t_bulk.cls[k] == clusters.UNRESOLVED


def test_cluster_files_have_a_header_and_strict_json(tmp_path, drainage):
    import json

    from dsph.io.clusters import write_cluster_csv, write_cluster_json

    scene, result = drainage
    write_cluster_csv(tmp_path / "c.csv", result.table, scene.fluid_volume)
    lines = (tmp_path / "c.csv").read_text().splitlines()
    assert lines[0].split(",") == clusters.ClusterTable.columns(2) and len(lines) == 5
    empty = clusters.analyse(scene.x, scene.ids, scene.phase, scene.volume, scene.pressure,
                             scene.domain, DX, scene.phase == W, scene.fluid_volume)
    write_cluster_csv(tmp_path / "e.csv", empty.table, scene.fluid_volume)
    assert (tmp_path / "e.csv").read_text().splitlines() == [lines[0]]
    unresolved = scene.analyse(bulk=scene.phase != N)  # P_C^bbox NaN
    write_cluster_json(tmp_path / "c.json", unresolved, scene.fluid_volume,
                       {0: "w", 1: "n", 2: "s"}, step=3)
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["step"] == 3 and data["euler"]["s"] == 4  # four fibres
    assert data["clusters"][0]["pc_bbox"] is None


def test_tool_reads_a_snapshot_and_its_case(tmp_path, capsys):
    from mpi4py import MPI

    from dsph.cases import make_case
    from dsph.config import load
    from dsph.io.snapshots import write_snapshot
    from tests.test_tools import tool

    cfg = load(ROOT / "runs" / "droplet.toml", ["droplet.resolution=8"])
    (tmp_path / "case.toml").write_text(cfg.to_toml())
    case = make_case(cfg)
    dom, dx = case.domain(), case.dx
    g = sites(40, 40)
    x = np.asarray(dom.lo) + g * dx
    r = distance(g, (20, 20))
    phase = np.where(r < 10, N, W)
    phase[r < 3] = W  # a w blob inside the n drop: disconnected
    phase[(g.min(axis=1) < 3) | (g.max(axis=1) > 37)] = S  # the walls
    pressure = np.where(phase == N, 10.0, 0.0)
    n = len(x)
    write_snapshot(tmp_path / "snapshots" / "snap_00000007.h5", MPI.COMM_SELF,
                   {"time": 0.5, "step": 7, "dim": 2, "dx": dx, "h": 1.7 * dx,
                    "kernel": "wendland_c4"},
                   {"id": np.arange(n), "position": x, "velocity": np.zeros((n, 2)),
                    "pressure": pressure, "density": np.full(n, 1000.0),
                    "kind": (phase == S).astype(np.int8), "phase": phase.astype(np.int8)})
    code = tool("clusters").main([str(tmp_path), "--reservoir-above", str(dom.hi[0] - 5 * dx),
                                  "--csv", str(tmp_path / "c.csv")])
    out = capsys.readouterr().out
    assert code == 0
    assert "1 disconnected" in out and "cap 1 " in out
    assert "Euler characteristic: w 1, n 0, s 0" in out  # annulus + blob, ring, frame
    assert len((tmp_path / "c.csv").read_text().splitlines()) == 2
