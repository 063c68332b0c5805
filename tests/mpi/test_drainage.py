"""The drainage case on two ranks: the same particles as on one, pistons handed between the
slabs as they move, and a restart in the middle that continues bit for bit."""

import numpy as np
import pytest
from mpi4py import MPI

from dsph.run import setup
from tests.mpi.test_parallel import alone, assert_same_particles, gathered
from tests.mpi.test_restart import final_state, go, shared_dir  # noqa: F401 (a fixture)
from tests.test_drainage import small, tiny


@pytest.mark.mpi(min_size=2)
def test_drainage_two_ranks_match_one():
    comm = MPI.COMM_WORLD
    cfg = small()
    case, sim = setup(comm, cfg)
    steps = 200
    for _ in range(steps):
        sim.advance()
    many = gathered(comm, sim)
    many_row = case.row(sim)
    if comm.Get_rank() == 0:
        one_case, single = alone(cfg, steps)
        assert_same_particles(single, many)
        one_row = one_case.row(single)
        for key, value in one_row.items():
            assert value == pytest.approx(many_row[key], rel=1e-10, abs=1e-12, nan_ok=True), key


@pytest.mark.mpi(min_size=2)
def test_a_piston_changes_owner_as_it_moves_and_a_fixed_wall_does_not():
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    case, sim = setup(comm, small())
    P = sim.particles
    axis = sim.slabs.axis
    assert axis == 0
    sent = np.zeros(2, dtype=np.int64)
    if rank == 0:  # the upstream piston and a fibre's ghost, put into rank 1's slab
        piston = np.flatnonzero(np.any(P.u != 0.0, axis=1))[0]
        fixed = np.flatnonzero((P.kind == 1) & ~np.any(P.u != 0.0, axis=1))[0]
        target = sim.slabs.slab(1)[0] + 0.5 * case.dx
        for k in (piston, fixed):
            P.x[k, axis] = target
        sent[:] = P.id[piston], P.id[fixed]
    sent = comm.bcast(sent, root=0)
    sim.migrate()
    here = set(sim.particles.id.tolist())
    if rank == 1:
        assert sent[0] in here  # the piston's particle moved to its new slab's owner
        assert sent[1] not in here  # a fixed wall changes owner only with the slabs
    if rank == 0:
        assert sent[1] in here and sent[0] not in here


@pytest.mark.mpi(min_size=2)
def test_drainage_restart_on_two_ranks_is_bit_for_bit(shared_dir):  # noqa: F811
    comm = MPI.COMM_WORLD
    d = shared_dir
    cfg = small(output={"progress_interval": 1000.0, "diagnostics_interval": 2e-5})
    go(comm, cfg, d / "straight", 160)
    go(comm, cfg, d / "split", 80)
    go(comm, cfg, d / "split", 160, restart=d / "split" / "checkpoints" / "ckpt_00000080.h5")
    a, b = final_state(d / "straight", 160), final_state(d / "split", 160)
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    if comm.rank == 0:
        # the same rows; the phase sums are not exactly rounded, so a restart's other storage
        # order changes their last digits
        split, straight = (np.genfromtxt(d / run / "diagnostics.csv", delimiter=",",
                                         names=True) for run in ("split", "straight"))
        assert split.dtype.names == straight.dtype.names and split.size == straight.size > 5
        for name in split.dtype.names:
            assert np.allclose(split[name], straight[name], rtol=1e-9, atol=1e-12,
                               equal_nan=True), name
        assert (d / "split" / "profiles" / "profiles_00000160.csv").read_text() == (
            d / "straight" / "profiles" / "profiles_00000160.csv").read_text()


@pytest.mark.mpi(min_size=2)
def test_a_tiny_drainage_reaches_breakthrough_on_two_ranks(shared_dir):  # noqa: F811
    """Breakthrough ends the run as a final result; S_w falls all the way; the non-wetting
    volume in the sample grows at U_P L_H, within 10 % (at Ca = 0.1 the reservoir's fluid is
    compressed by the barrier's entry pressure, 3.5 % of rho c^2, and the viscous drop)."""
    comm = MPI.COMM_WORLD
    d = shared_dir / "tiny"
    cfg = tiny(output={"progress_interval": 1000.0, "diagnostics_interval": 2e-4})
    summary = go(comm, cfg, d, None)
    assert summary["stopped_by"] == "breakthrough" and summary["final"]
    if comm.rank == 0:
        rows = np.genfromtxt(d / "diagnostics.csv", delimiter=",", names=True)
        s_w = rows["S_w"]
        assert np.all(np.diff(s_w) <= 1e-3) and s_w[-1] < 0.2 < 0.7 < s_w[0]
        # the expected drop (viscous, barrier, entry) within the sound speed's 5 % budget,
        # 1 % more for the fluctuations of (3.68)
        assert rows["max_density_error"].max() < 0.06
        pores = summary["sample"][0] * summary["sample"][1]  # no more than the sample
        v_n = (rows["S_n"] - rows["S_n"][0])
        rate = np.polyfit(rows["time"], v_n, 1)[0]
        sample_fluid = _fluid_volume_of_sample(d, summary)
        assert rate * sample_fluid == pytest.approx(
            summary["piston_velocity"] * summary["sample"][1], rel=0.10)
        assert sample_fluid < pores


def _fluid_volume_of_sample(d, summary) -> float:
    """N_f dx^2 of the sample at t = 0, from the first snapshot."""
    import h5py

    with h5py.File(d / "snapshots" / "snap_00000000.h5", "r") as f:
        x, kind = f["position"][...], f["kind"][...]
    inside = (kind == 0) & (x[:, 0] >= 0) & (x[:, 0] < summary["sample"][0])
    return float(np.sum(inside)) * summary["resolution_dx"] ** 2
