"""Time of the cluster analysis (dsph/analysis/clusters.py, distributed_clusters.py) on a
random two-phase particle set with grains, serial and on the ranks it is started on.

    .venv/bin/python tools/bench_clusters.py [--dim 2] [--particles 100000]
    mpiexec -n 2 .venv/bin/python tools/bench_clusters.py [--dim 2] [--particles 100000]

Wetting blobs are a smoothed random field above 1.5 of its standard deviation (a few hundred
disconnected clusters), on a periodic box, positions jittered by 0.3 dx. Prints the
particles, clusters, and the wall time of the serial analysis (rank 0, all particles) and of
the distributed one (each rank its slab), each the best of --repeat runs; checks that both
give the same table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from mpi4py import MPI
from scipy import ndimage

from dsph.analysis.clusters import analyse
from dsph.analysis.distributed_clusters import analyse_distributed
from dsph.domain import Domain
from dsph.parallel.decomposition import equal_slabs

DX = 1e-4


def scene(dim: int, particles: int, seed: int = 1) -> dict:
    side = round(particles ** (1.0 / dim))
    shape = (side,) * dim
    rng = np.random.default_rng(seed)
    field = ndimage.gaussian_filter(rng.normal(size=shape), 1.5, mode="wrap")
    grains = ndimage.gaussian_filter(rng.normal(size=shape), 2.0, mode="wrap")
    phase = np.where(field > 1.5 * field.std(), 0, 1)
    phase[grains > 1.2 * grains.std()] = 2
    sites = (np.indices(shape).reshape(dim, -1).T + 0.5) * DX
    n = len(sites)
    return {"x": sites + rng.uniform(-0.3, 0.3, sites.shape) * DX, "sites": sites,
            "ids": np.arange(n), "phase": phase.reshape(-1), "volume": np.full(n, DX**dim),
            "pressure": 1000.0 + rng.normal(size=n),
            "domain": Domain((0.0,) * dim, tuple(np.array(shape) * DX), (True,) * dim)}


def best_of(repeat: int, run, comm: MPI.Comm) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        comm.Barrier()
        t0 = time.perf_counter()
        result = run()
        times.append(comm.allreduce(time.perf_counter() - t0, op=MPI.MAX))
    return min(times), result


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--particles", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    s = scene(args.dim, args.particles)
    n = len(s["x"])
    reservoir = np.zeros(n, dtype=bool)
    fluid_volume = float(np.sum(s["volume"][s["phase"] != 2]))
    cols = (s["x"], s["ids"], s["phase"], s["volume"], s["pressure"])
    serial_time, serial = best_of(
        args.repeat, lambda: analyse(*cols, s["domain"], DX, reservoir, fluid_volume)
        if comm.Get_rank() == 0 else None, comm)
    slabs = equal_slabs(s["domain"], 0, comm.Get_size(), DX, 4 * DX)
    mine = slabs.owner(s["sites"][:, 0]) == comm.Get_rank()
    dist_time, dist = best_of(
        args.repeat, lambda: analyse_distributed(
            comm, slabs, s["domain"], *(c[mine] for c in cols), DX, reservoir[mine],
            fluid_volume), comm)
    if comm.Get_rank() == 0:
        same = (np.array_equal(serial.table.min_id, dist.table.min_id)
                and np.array_equal(serial.table.cls, dist.table.cls)
                and serial.euler == dist.euler)
        print(f"{n} particles ({args.dim}D), {serial.totals['clusters']} clusters of w, "
              f"{len(serial.table)} disconnected; serial {serial_time:.3f} s, "
              f"{comm.Get_size()} rank(s) {dist_time:.3f} s; same table: {same}")


if __name__ == "__main__":
    main()
