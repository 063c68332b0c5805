"""Benchmark: fixed 2D and 3D periodic single-phase cases, a fixed number of steps.

    .venv/bin/python tools/bench.py [--repeat 3] [--case 2d|3d|all]
    mpiexec -n 2 .venv/bin/python tools/bench.py

Prints, per case and run: particle-steps per second per core (one step = one full
predictor-corrector step, i.e. two force evaluations), neighbour pairs per second, peak memory
per particle, and the rank count; then the median over the repeats. Not a test.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mpi4py import MPI  # noqa: E402

from dsph.config import resolve  # noqa: E402
from dsph.run import setup  # noqa: E402

CASES = {
    # 316^2 = 99,856 particles, Wendland C4
    "2d": {"cells": [316.0, 316.0], "steps": 30},
    # 58^3 = 195,112 particles, Wendland C4
    "3d": {"cells": [58.0, 58.0, 58.0], "steps": 6},
}


def case_config(name: str):
    c = CASES[name]
    dim = len(c["cells"])
    return resolve({
        "case": {"builder": "periodic_box", "dim": dim, "name": f"bench-{name}"},
        "periodic_box": {"cells": c["cells"], "dx": 0.01, "amplitude": 0.2, "noise": 0.05,
                         "mean_velocity": [0.5] + [0.0] * (dim - 1)},
        "fluid": {"density": 1000.0, "viscosity": 1e-3},
        "sph": {"kernel": "wendland_c4"},
        "time": {"t_end": 1.0},
    }, source=f"bench-{name}")


def bench(comm: MPI.Comm, name: str) -> dict[str, float]:
    cfg = case_config(name)
    _, sim = setup(comm, cfg)
    n_total = sim.global_count()
    for _ in range(2):  # compile and warm caches
        sim.advance()
    steps = CASES[name]["steps"]
    comm.Barrier()
    t0 = time.perf_counter()
    pairs = 0
    for _ in range(steps):
        sim.advance()
        pairs += 2 * sim.last.pairs  # two evaluations per step, about the same pairs
    comm.Barrier()
    elapsed = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    pairs = comm.allreduce(pairs)
    rss_kib = comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    size = comm.Get_size()
    return {
        "particles": n_total,
        "ranks": size,
        "particle_steps_per_s_per_core": n_total * steps / elapsed / size,
        "particle_steps_per_s": n_total * steps / elapsed,
        "pairs_per_s": pairs / elapsed,
        "peak_bytes_per_particle": rss_kib * 1024 / n_total,
        "seconds_per_step": elapsed / steps,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--case", choices=["2d", "3d", "all"], default="all")
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    names = list(CASES) if args.case == "all" else [args.case]
    for name in names:
        runs = [bench(comm, name) for _ in range(args.repeat)]
        if comm.Get_rank() == 0:
            for i, r in enumerate(runs):
                print(f"{name} run {i}: ranks={r['ranks']} particles={r['particles']} "
                      f"particle-steps/s/core={r['particle_steps_per_s_per_core']:.3e} "
                      f"pairs/s={r['pairs_per_s']:.3e} "
                      f"peak-bytes/particle={r['peak_bytes_per_particle']:.0f} "
                      f"s/step={r['seconds_per_step']:.4f}", flush=True)
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            print(f"{name} median: ranks={med['ranks']:.0f} "
                  f"particle-steps/s/core={med['particle_steps_per_s_per_core']:.3e} "
                  f"particle-steps/s={med['particle_steps_per_s']:.3e} "
                  f"pairs/s={med['pairs_per_s']:.3e} "
                  f"peak-bytes/particle={med['peak_bytes_per_particle']:.0f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
