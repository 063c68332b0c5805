"""The cluster analysis of §6.4 ((6.6)-(6.7), `clusters.py`) and the Euler characteristics
(`euler.py`) on the distributed particles of a run: every rank works on the particles it owns
and halo copies of its neighbours', nothing is gathered on one rank, and the result is the
serial analysis of the same particles (same clusters, classes and integers; volumes,
centroids, hulls and P_C^bbox to round-off).

1. Halo copies (`parallel/clusters.HaloCopies`) of all owned particles within
   max(connection + the owned particles' excess outside their slab, dx + voxel reach) of each
   slab, each with its integer periodic image shift.
2. Each rank labels the wetting particles it owns together with the wetting copies (a plain
   k-d tree: the copies sit at their image positions) and numbers its components globally
   (offsets by rank). Every copy links its component to the one its owner gave the particle,
   with the copy's image shift: the few links are gathered on every rank, and the same graph
   labelling as the serial one (`components_with_images`) merges the components into clusters,
   gives each component its image in its cluster's frame and finds the clusters that wrap
   round a periodic axis, identically on every rank.
3. Each rank sums its owned particles per cluster; the sums go to the rank owning the
   cluster (the one holding its lowest component), which decides which clusters are
   disconnected from the reservoir; their rows are gathered on every rank.
4. Each rank sends the hull candidates of its part of each disconnected cluster (the
   vertices of its part's hull, with integer images in the cluster's canonical frame) to the
   cluster's owner, which builds the hull and the minimum box; the boxes are gathered on every
   rank, which sums the pressures of its owned particles inside them; one sum over ranks
   gives P_C^bbox.
5. Euler characteristics: each rank voxelises the voxel layers whose centres lie in its slab,
   and the one below, from its owned particles and copies, and counts its cells
   (`euler.block_euler`); a sum over ranks.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from mpi4py import MPI
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from dsph.analysis import euler
from dsph.analysis.clusters import (
    CONNECTION,
    FILM_RATIO,
    ClusterAnalysis,
    ClusterSums,
    ClusterTable,
    Disconnected,
    Geometry,
    canonical_positions,
    check_inputs,
    components_with_images,
    connected_volume,
    hull_inputs,
    pressure_sums,
    totals,
    wrap_into_box,
)
from dsph.domain import Domain
from dsph.kinds import FLUID
from dsph.parallel import clusters as comm_clusters
from dsph.parallel.decomposition import Slabs
from dsph.parallel.reductions import sum_over_ranks, sums_over_ranks

if TYPE_CHECKING:
    from dsph.solver import Simulation

MARGIN = 1.01  # halo width over what the analysis reads, for round-off at the window's edge


def analyse_distributed(comm: MPI.Comm, slabs: Slabs, domain: Domain, x: np.ndarray,
                        ids: np.ndarray, phase: np.ndarray, volume: np.ndarray,
                        pressure: np.ndarray, dx: float, reservoir: np.ndarray,
                        fluid_volume: float, *, bulk: np.ndarray | None = None,
                        sample: np.ndarray | None = None,
                        wetting: int = 0, non_wetting: int = 1,
                        connection: float = CONNECTION, film_ratio: float = FILM_RATIO,
                        euler_phases: Sequence[int] | None = None,
                        reach: float = euler.REACH) -> ClusterAnalysis:
    """`clusters.analyse` and `euler.euler_characteristics` of the particles all ranks own
    (collective): the arguments are this rank's owned particles (as in clusters.analyse);
    every rank returns the whole table, totals and Euler characteristics (of the phases
    `euler_phases`: all codes present by default, none for an empty sequence)."""
    check_inputs(x, ids, phase, volume, pressure, reservoir, bulk, domain, dx, fluid_volume,
                 connection, sample)
    excess = comm_clusters.owned_excess(comm, x, slabs, domain)
    width = MARGIN * max(connection * dx + excess, (1.0 + reach) * dx)
    halo = comm_clusters.HaloCopies(comm, x, slabs, domain, width)
    halo_phase = halo.send(np.asarray(phase, dtype=np.int64))
    w = np.flatnonzero(phase == wetting)
    labelling = label_across_ranks(comm, halo, x, w, halo_phase == wetting, connection * dx)
    xw_all, k0_all = wrap_into_box(x, domain)
    xw, images = xw_all[w], k0_all[w] + labelling.images

    sums = sums_at_owners(comm, labelling, ids[w], volume[w], xw, images, reservoir[w])
    disc = Disconnected.from_rows(*comm_clusters.allgather_rows(comm, *Disconnected.of_sums(
        sums, labelling.wraps[sums.cluster], domain).to_rows()), domain.dim)
    geometry = geometry_at_owners(comm, disc, labelling, xw, images, dx, domain)
    sums_n, sums_w = pressure_sums(geometry, xw_all, volume, pressure, phase, bulk, domain,
                                   wetting, non_wetting)
    both = sums_over_ranks(comm, np.concatenate([sums_n.ravel(), sums_w.ravel()]))
    sums_n, sums_w = both[:sums_n.size].reshape(-1, 3), both[sums_n.size:].reshape(-1, 3)
    table = ClusterTable.build(disc, geometry, sums_n, sums_w, film_ratio)
    connected = sum_over_ranks(comm, connected_volume(
        labelling.cluster, volume[w], disc.cluster, None if sample is None else sample[w]))
    chis = {} if euler_phases is not None and len(euler_phases) == 0 else euler_distributed(
        comm, slabs, domain, x, phase, halo, halo_phase, dx, euler_phases, reach)
    return ClusterAnalysis(table, totals(table, labelling.clusters, connected, fluid_volume),
                           chis)


def sums_at_owners(comm: MPI.Comm, labelling: Labelling, ids: np.ndarray, volume: np.ndarray,
                   xw: np.ndarray, images: np.ndarray, reservoir: np.ndarray) -> ClusterSums:
    """The sums over every rank's particles of the clusters this rank owns."""
    parts = ClusterSums.of_particles(labelling.cluster, ids, volume, xw, images, reservoir)
    ints, floats = parts.to_rows()
    got = comm_clusters.rows_to_owners(comm, labelling.owner[parts.cluster], ints, floats)
    return ClusterSums.combine(ClusterSums.from_rows(*got, xw.shape[1]))


def geometry_at_owners(comm: MPI.Comm, disc: Disconnected, labelling: Labelling,
                       xw: np.ndarray, images: np.ndarray, dx: float, domain: Domain
                       ) -> Geometry:
    """Hull and box of every disconnected cluster (rows aligned with disc), each built by
    its owner from the hull candidates of every rank's part, then gathered on every rank."""
    cluster, cand_xw, cand_k = hull_inputs(disc, labelling.cluster, xw, images, domain)
    got_ints, got_xw = comm_clusters.rows_to_owners(
        comm, labelling.owner[cluster], np.column_stack([cluster, cand_k]), cand_xw)
    mine = Geometry.of_candidates(got_ints[:, 0],
                                  canonical_positions(got_xw, got_ints[:, 1:], domain), dx,
                                  domain)
    return Geometry.from_rows(*comm_clusters.allgather_rows(comm, *mine.to_rows()),
                              domain.dim).aligned_to(disc.cluster)


class Labelling:
    """Clusters of the owned particles of a phase, merged across ranks."""

    def __init__(self, cluster: np.ndarray, images: np.ndarray, wraps: np.ndarray,
                 owner: np.ndarray) -> None:
        self.cluster = cluster  # cluster of each owned particle of the phase
        self.images = images  # (n, dim) image of its component in the cluster's frame
        self.wraps = wraps  # per cluster: wraps round a periodic axis
        self.owner = owner  # per cluster: the rank that combines its sums

    @property
    def clusters(self) -> int:
        return len(self.wraps)


def label_across_ranks(comm: MPI.Comm, halo: comm_clusters.HaloCopies, x: np.ndarray,
                       owned_rows: np.ndarray, halo_rows_mask: np.ndarray, radius: float
                       ) -> Labelling:
    """Components of the owned particles `owned_rows` (of x) and the halo copies in
    `halo_rows_mask`, joined at most `radius` apart, merged over all ranks."""
    dim = x.shape[1]
    hr = np.flatnonzero(halo_rows_mask)
    pos = np.concatenate([x[owned_rows], halo.positions[hr]])
    ncomp, local = local_components(pos, radius)
    offsets = comm_clusters.rank_offsets(comm, ncomp)
    gid = offsets[comm.Get_rank()] + local.astype(np.int64)
    n_own = len(owned_rows)
    owner_comp = np.full(len(x), -1, dtype=np.int64)
    owner_comp[owned_rows] = gid[:n_own]
    at_owner = halo.send(owner_comp)[hr]
    links = np.unique(np.column_stack([gid[n_own:], at_owner, halo.images[hr]]), axis=0) \
        if len(hr) else np.zeros((0, 2 + dim), dtype=np.int64)
    links = comm_clusters.allgather_rows(comm, links)[0]
    labels, phi, wraps = components_with_images(int(offsets[-1]), links[:, 0], links[:, 1],
                                                links[:, 2:])
    # a cluster is owned by the rank holding its lowest component
    lowest = np.unique(labels, return_index=True)[1]
    owner = np.searchsorted(offsets, lowest, side="right") - 1
    own = gid[:n_own]
    return Labelling(labels[own], phi[own], wraps, owner.astype(np.int64))


def local_components(pos: np.ndarray, radius: float) -> tuple[int, np.ndarray]:
    """Components of positions joined at most radius apart (no periodic images: the copies
    sit at their image positions)."""
    if len(pos) == 0:
        return 0, np.zeros(0, dtype=np.int64)
    pairs = cKDTree(pos).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(pos), len(pos)))
    ncomp, labels = connected_components(graph, directed=False)
    return int(ncomp), labels.astype(np.int64)


def euler_distributed(comm: MPI.Comm, slabs: Slabs, domain: Domain, x: np.ndarray,
                      phase: np.ndarray, halo: comm_clusters.HaloCopies,
                      halo_phase: np.ndarray, dx: float, phases: Sequence[int] | None,
                      reach: float) -> dict[int, int]:
    """euler.euler_characteristics of all ranks' particles: each rank voxelises and counts
    the voxel layers of its slab (halo copies reach `reach` dx beyond the layer below)."""
    counts = euler.voxel_counts(domain, dx)
    axis = slabs.axis
    first, stop = euler.slab_layers(*slabs.slab(comm.Get_rank()), domain.lo[axis], dx)
    centres = euler.voxel_centres(domain, dx, counts, axis, first - 1, stop)
    rows = np.concatenate([x, halo.positions])
    row_phase = np.concatenate([np.asarray(phase, dtype=np.int64), halo_phase])
    block = euler.nearest_phase(cKDTree(rows), row_phase, centres, reach * dx) if len(rows) \
        else np.full(centres.shape[:-1], euler.EMPTY, dtype=np.int64)
    if first == 0 and not domain.periodic[axis]:
        np.moveaxis(block, axis, 0)[0] = euler.EMPTY  # below the box's walled end
    codes = present_phases(comm, phase) if phases is None else list(phases)
    top = (not domain.periodic[axis]) and stop == counts[axis] and first < stop
    local = np.array([euler.block_euler(block == p, domain.periodic, axis, top)
                      for p in codes], dtype=float)
    total = sums_over_ranks(comm, local)
    return {int(p): int(round(c)) for p, c in zip(codes, total, strict=True)}


def present_phases(comm: MPI.Comm, phase: np.ndarray) -> list[int]:
    """The phase codes present on any rank, in order."""
    mine = np.unique(np.asarray(phase, dtype=np.int64))
    return [int(p) for p in np.unique(np.concatenate(comm.allgather(mine)))]


def analyse_simulation(sim: Simulation, reservoir: np.ndarray, fluid_volume: float, *,
                       bulk: np.ndarray | None = None, sample: np.ndarray | None = None,
                       **options) -> ClusterAnalysis:
    """analyse_distributed on a run's current state (collective): owned positions, ids and
    phases, the pressures and number densities of `sim.state_fields()` (V = 1 / n for the
    fluid), the w phase (0) against n (1). reservoir, bulk and sample: masks over the owned
    particles (e.g. `sim.particles.x[:, 0] > x_res`); options as analyse_distributed's."""
    P = sim.particles
    fields = sim.state_fields()
    fluid = P.kind == FLUID
    volume = np.full(P.n, sim.num.dx**sim.num.dim)
    volume[fluid] = 1.0 / fields.number_density[fluid]
    return analyse_distributed(sim.comm, sim.slabs, sim.domain, P.x, P.id, P.phase, volume,
                               fields.pressure, sim.num.dx, reservoir, fluid_volume,
                               bulk=bulk, sample=sample, **options)
