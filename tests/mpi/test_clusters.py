"""The distributed cluster analysis on two ranks equals the serial one of the same particles:
clusters cut by the slab faces and by the periodic faces (which are slab faces too when the
slab axis is periodic), particles a little outside their slab and the box (lazy migration and
wrapping), 2D and 3D, and a run's live particles."""

from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI
from scipy import ndimage

from dsph.analysis import clusters
from dsph.analysis.distributed_clusters import analyse_distributed, analyse_simulation
from dsph.config import load
from dsph.domain import Domain
from dsph.kinds import FLUID
from dsph.parallel.decomposition import Slabs, equal_slabs
from dsph.run import setup
from tests.test_clusters import DX, drainage_scene

ROOT = Path(__file__).resolve().parents[2]


def random_scene(shape, seed, threshold, smoothing=2.0):
    """Wetting blobs (a smoothed random field above threshold) in n between solid grains,
    on a periodic box; positions jittered by up to 0.3 dx and not wrapped, pressures and
    volumes random. Returns the particles and the lattice sites they came from."""
    rng = np.random.default_rng(seed)
    dim = len(shape)
    field = ndimage.gaussian_filter(rng.normal(size=shape), smoothing, mode="wrap")
    grains = ndimage.gaussian_filter(rng.normal(size=shape), 2.0, mode="wrap")
    phase = np.where(field > threshold * field.std(), 0, 1)
    phase[grains > 1.2 * grains.std()] = 2
    sites = np.indices(shape).reshape(dim, -1).T + 0.5
    x = (sites + rng.uniform(-0.3, 0.3, sites.shape)) * DX
    return {"x": x, "ids": rng.permutation(len(x)) * 3 + 7, "phase": phase.reshape(-1),
            "volume": DX**dim * (1 + 0.02 * rng.normal(size=len(x))),
            "pressure": 1000.0 + 50.0 * rng.normal(size=len(x)),
            "domain": Domain((0.0,) * dim, tuple(np.array(shape) * DX), (True,) * dim),
            "sites": sites * DX}


def serial_and_distributed(comm, scene, axis, reservoir, slabs=None):
    """clusters.analyse of all particles and analyse_distributed with each rank owning the
    particles whose lattice site lies in its slab (equal slabs unless given); the sample,
    whose connected volume counts, is the first 3/4 along e1."""
    dom = scene["domain"]
    sample = scene["sites"][:, 0] < 0.75 * dom.length[0]
    fluid_volume = float(np.sum(scene["volume"][(scene["phase"] != 2) & sample]))
    args = (scene["x"], scene["ids"], scene["phase"], scene["volume"], scene["pressure"])
    serial = clusters.analyse(*args, dom, DX, reservoir, fluid_volume, sample=sample)
    slabs = slabs or equal_slabs(dom, axis, comm.Get_size(), DX, 4 * DX)
    mine = slabs.owner(scene["sites"][:, axis]) == comm.Get_rank()
    parallel = analyse_distributed(comm, slabs, dom, *(a[mine] for a in args), DX,
                                   reservoir[mine], fluid_volume, sample=sample[mine])
    return serial, parallel


def periodic_difference(a, b, domain):
    d = a - b
    for k, periodic in enumerate(domain.periodic):
        if periodic:
            d[:, k] -= domain.length[k] * np.rint(d[:, k] / domain.length[k])
    return d


def assert_same(serial, parallel, domain):
    a, b = serial.table, parallel.table
    assert len(a) == len(b) > 0
    for name in ("min_id", "cls", "particles", "box_n", "box_w"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.allclose(b.volume, a.volume, rtol=1e-12, atol=0)
    finite = ~np.isnan(a.hull_volume)
    assert np.array_equal(finite, ~np.isnan(b.hull_volume))
    assert np.allclose(b.hull_volume[finite], a.hull_volume[finite], rtol=1e-9, atol=0)
    for name in ("centroid", "box_centre"):
        d = periodic_difference(getattr(a, name)[finite], getattr(b, name)[finite], domain)
        assert np.abs(d).max(initial=0) < 1e-9 * DX, name
    assert np.allclose(b.box_lengths[finite], a.box_lengths[finite], rtol=0, atol=1e-9 * DX)
    assert np.allclose(b.pc_bbox, a.pc_bbox, rtol=0, atol=1e-9, equal_nan=True)
    assert serial.euler == parallel.euler
    for key, value in serial.totals.items():
        assert parallel.totals[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize("axis", [0, 1])
def test_constructed_drainage_scene_two_ranks_equal_serial(axis):
    # slabs along e2 (periodic): the face at 40 dx cuts the film round fibre A, the periodic
    # face y = 0 (a slab face too) cuts the blob; along e1 (walled) the faces cut nothing
    comm = MPI.COMM_WORLD
    s = drainage_scene()
    scene = {"x": s.x, "ids": s.ids, "phase": s.phase, "volume": s.volume,
             "pressure": s.pressure, "domain": s.domain, "sites": s.x}
    serial, parallel = serial_and_distributed(comm, scene, axis, s.reservoir)
    assert_same(serial, parallel, s.domain)
    assert sorted(parallel.table.class_names) == ["cap", "film", "pendular", "pendular"]


@pytest.mark.mpi(min_size=2)
@pytest.mark.parametrize(("shape", "axis", "seed", "threshold", "smoothing"),
                         [((90, 60), 0, 1, 0.6, 2.0), ((90, 60), 1, 2, 0.6, 2.0),
                          ((30, 24, 20), 0, 3, 1.5, 1.3)])
def test_random_scene_cut_by_slab_and_periodic_faces_two_ranks_equal_serial(
        shape, axis, seed, threshold, smoothing):
    comm = MPI.COMM_WORLD
    scene = random_scene(shape, seed, threshold, smoothing)
    reservoir = scene["sites"][:, 0] > (shape[0] - 2) * DX
    serial, parallel = serial_and_distributed(comm, scene, axis, reservoir)
    assert_same(serial, parallel, scene["domain"])
    # the set exercises what it should: clusters on both sides of a face, several classes
    assert len(serial.table) >= 10
    assert len(set(serial.table.cls.tolist())) >= 2


@pytest.mark.mpi(min_size=2)
def test_slab_faces_off_the_lattice_two_ranks_equal_serial():
    # rebalanced faces fall between lattice columns anywhere: voxels go by their centres
    comm = MPI.COMM_WORLD
    scene = random_scene((90, 60), 4, 0.6)
    lo, hi = scene["domain"].lo[0], scene["domain"].hi[0]
    n = comm.Get_size()
    slabs = Slabs(axis=0, bounds=lo + (hi - lo) * np.r_[0.0, (np.arange(1, n) + 0.37) / n, 1.0])
    reservoir = np.zeros(len(scene["x"]), dtype=bool)
    serial, parallel = serial_and_distributed(comm, scene, 0, reservoir, slabs)
    assert_same(serial, parallel, scene["domain"])


@pytest.mark.mpi(min_size=2)
def test_band_round_the_torus_spans_on_two_ranks():
    # a diagonal band closing on itself through both periodic faces and both slab faces
    comm = MPI.COMM_WORLD
    sites = (np.indices((40, 40)).reshape(2, -1).T + 0.5) * DX
    u = (sites[:, 0] - sites[:, 1]) / DX
    phase = np.where(np.abs(u - 40 * np.rint(u / 40)) < 2.5, 0, 1)
    n = len(sites)
    scene = {"x": sites, "ids": np.arange(n), "phase": phase, "volume": np.full(n, DX**2),
             "pressure": np.full(n, 1000.0),
             "domain": Domain((0.0, 0.0), (40 * DX, 40 * DX), (True, True)), "sites": sites}
    serial, parallel = serial_and_distributed(comm, scene, 0, np.zeros(n, dtype=bool))
    assert parallel.table.class_names == serial.table.class_names == ["spanning"]
    assert parallel.totals == serial.totals
    assert parallel.euler == serial.euler == {0: 0, 1: 0}


@pytest.mark.mpi(min_size=2)
def test_live_droplet_two_ranks_equal_serial_of_the_same_particles():
    # the droplet (phase 1) is one disconnected cluster cut through its centre by the slab face
    comm = MPI.COMM_WORLD
    cfg = load(ROOT / "runs" / "droplet.toml", ["droplet.resolution=8"])
    _, sim = setup(comm, cfg)
    for _ in range(20):
        sim.advance()
    P = sim.particles
    fluid = P.kind == FLUID
    fluid_volume = comm.allreduce(float(np.sum(1.0 / sim.state_fields().number_density[fluid])))
    no_reservoir = np.zeros(P.n, dtype=bool)
    parallel = analyse_simulation(sim, no_reservoir, fluid_volume, wetting=1, non_wetting=0)
    f = sim.state_fields()
    volume = np.where(fluid, 1.0 / np.where(fluid, f.number_density, 1.0), sim.num.dx**2)
    parts = comm.allgather((P.x, P.id, P.phase, volume, f.pressure))
    x, ids, phase, volume, pressure = (np.concatenate(c) for c in zip(*parts, strict=True))
    serial = clusters.analyse(x, ids, phase, volume, pressure, sim.domain, sim.num.dx,
                              np.zeros(len(x), dtype=bool), fluid_volume, wetting=1,
                              non_wetting=0)
    assert_same(serial, parallel, sim.domain)
    assert len(parallel.table) == 1
    assert comm.allreduce(int(np.sum(P.phase == 1))) == parallel.table.particles[0]
    assert parallel.euler[1] == 1  # a disc
