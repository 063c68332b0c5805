"""Benchmark: fixed 2D and 3D periodic single-phase cases and a 2D two-phase droplet case, a
fixed number of steps.

    .venv/bin/python tools/bench.py [--repeat 3] [--case 2d|3d|2d-two-phase|all]
    .venv/bin/python tools/bench.py --two-phase-ratio    # two-phase / single-phase speed
    .venv/bin/python tools/bench.py --colour-gradient-ratio  # difference / symmetric (3.60)
    mpiexec -n 2 .venv/bin/python tools/bench.py
    mpiexec -n 2 .venv/bin/python tools/bench.py --scaling
    mpiexec -n 2 .venv/bin/python tools/bench.py --costs
    .venv/bin/python tools/bench.py --baseline REV [--case 2d] [--pairs 5] [--ranks 2]

--costs times one checkpoint of each case (seconds per million particles) and, on more than
one rank, the share of the run spent rebalancing a channel whose fluid drifts.
--scaling alternates runs on one rank (the other ranks sleep) and on all ranks, and prints the
speed-up of each pair and their median: on a shared machine whose speed drifts by a factor of
two within minutes, only a ratio measured in the same run means anything. Each pair also
measures the machine's capacity for the case: N independent copies at once against one alone,
the ceiling of any speed-up on N ranks (below N when vCPUs share physical cores).
--baseline REV runs the cases (and 2d-3000, a run of 3,000 particles whose time is mostly the
fixed cost of a process) on this tree and on a temporary worktree of REV, each run a separate
`python -m dsph.cli run` process, in alternated pairs, and prints the speed-up of each pair and
the median (tools/bench_baseline.py).

Prints, per case and run: particle-steps per second per core (one step = one full
predictor-corrector step, i.e. two force evaluations), neighbour pairs per second, peak memory
per particle, and the rank count; then the median over the repeats. Not a test.
"""

from __future__ import annotations

import argparse
import resource
import shutil
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import bench_baseline
from mpi4py import MPI

from dsph.config import Config, resolve
from dsph.io.checkpoint import write_checkpoint
from dsph.run import setup

CASES = {
    # 316^2 = 99,856 particles, Wendland C4
    "2d": {"cells": [316.0, 316.0], "steps": 30},
    # 58^3 = 195,112 particles, Wendland C4
    "3d": {"cells": [58.0, 58.0, 58.0], "steps": 6},
    # a circular droplet (no corners to start from) in a walled box: 312^2 = 97,344 fluid
    # particles of two phases and 5,056 wall ghosts (102,400 in all), interfacial forces on

    "2d-two-phase": {"resolution": 78, "steps": 30},
    # 60 x 50 = 3,000 particles: a run whose time is mostly the fixed cost of a process (only
    # for --baseline, where the whole process is timed)
    "2d-3000": {"cells": [60.0, 50.0], "steps": 100},
}
RATE_CASES = ("2d", "3d", "2d-two-phase")  # the in-process modes time the step alone


def two_phase_table(colour_gradient: str = "symmetric") -> dict[str, dict[str, Any]]:
    """The two-phase case as a case file would give it (keys every revision since the
    droplet builder reads)."""
    return {
        "case": {"builder": "droplet", "dim": 2, "name": "bench-2d-two-phase"},
        "droplet": {"radius": 5.641895835477563e-4, "resolution":
                    CASES["2d-two-phase"]["resolution"], "box": 4.0, "shape": "circle"},
        "fluid": {"density": 1000.0, "viscosity": 1e-3},
        "non_wetting": {"density": 1000.0, "viscosity": 1e-3},
        "tension": {"wn": 0.01, "colour_gradient": colour_gradient},
        "sph": {"kernel": "wendland_c4", "background_pressure": 0.5},
        "time": {"t_end": 1.0},
    }


def two_phase_config(colour_gradient: str = "symmetric") -> Config:
    return resolve(two_phase_table(colour_gradient), source="bench-2d-two-phase")


def case_table(name: str, colour_gradient: str = "symmetric") -> dict[str, dict[str, Any]]:
    """A bench case as a case file would give it."""
    if name == "2d-two-phase":
        return two_phase_table(colour_gradient)
    c = CASES[name]
    dim = len(c["cells"])
    return {
        "case": {"builder": "periodic_box", "dim": dim, "name": f"bench-{name}"},
        "periodic_box": {"cells": c["cells"], "dx": 0.01, "amplitude": 0.2, "noise": 0.05,
                         "mean_velocity": [0.5] + [0.0] * (dim - 1)},
        "fluid": {"density": 1000.0, "viscosity": 1e-3},
        "sph": {"kernel": "wendland_c4"},
        "time": {"t_end": 1.0},
    }


# SECTION.KEY=VALUE settings of --set for the in-process modes (with --baseline they go to
# this tree's runs only, through the command line)
SETTINGS: list[str] = []


def case_config(name: str, colour_gradient: str = "symmetric") -> Config:
    table = case_table(name, colour_gradient)
    for setting in SETTINGS:
        key, value = setting.split("=", 1)
        section, option = key.split(".", 1)
        table.setdefault(section, {})[option] = value
    return resolve(table, source=f"bench-{name}")


def bench(comm: MPI.Comm, name: str, colour_gradient: str = "symmetric") -> dict[str, float]:
    cfg = case_config(name, colour_gradient)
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
        pairs += 2 * sim.last_evaluation.pairs  # two evaluations per step, about the same pairs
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


class SoloCopies:
    """The same case on every rank, each on its own (COMM_SELF): how many cores' worth of
    this very workload the machine gives N processes at once. On a host whose vCPUs share
    physical cores (SMT siblings, oversubscription) this is well below N, and no
    decomposition can beat it."""

    def __init__(self, name: str, steps: int = 10) -> None:
        _, self.sim = setup(MPI.COMM_SELF, case_config(name))
        self.steps = steps
        self._run()  # compile and warm caches

    def _run(self) -> float:
        t0 = time.perf_counter()
        for _ in range(self.steps):
            self.sim.advance()
        return time.perf_counter() - t0

    def capacity(self, comm: MPI.Comm) -> float:
        """N x (one copy alone) / (N copies at once, slowest)."""
        t_one = 0.0
        if comm.Get_rank() == 0:
            t_one = self._run()
            comm.Ibarrier().Wait()
        else:
            idle_until_released(comm)
        comm.Barrier()
        t_all = comm.allreduce(self._run(), op=MPI.MAX)
        return comm.Get_size() * comm.bcast(t_one) / t_all


def idle_until_released(comm: MPI.Comm) -> None:
    """Wait for rank 0 without spinning: MPI's busy-wait would occupy the core we want free."""
    req = comm.Ibarrier()
    while not req.Test():
        time.sleep(0.005)


def scaling(comm: MPI.Comm, name: str, repeat: int) -> None:
    solo = comm.Split(0 if comm.Get_rank() == 0 else MPI.UNDEFINED, 0)
    copies = SoloCopies(name)
    speedups, capacities = [], []
    for i in range(repeat):
        if comm.Get_rank() == 0:
            one = bench(solo, name)
            comm.Ibarrier().Wait()
        else:
            idle_until_released(comm)
        many = bench(comm, name)
        capacity = copies.capacity(comm)
        if comm.Get_rank() == 0:
            s = one["seconds_per_step"] / many["seconds_per_step"]
            speedups.append(s)
            capacities.append(capacity)
            print(f"{name} pair {i}: 1 rank {one['seconds_per_step']:.4f} s/step, "
                  f"{comm.Get_size()} ranks {many['seconds_per_step']:.4f} s/step, "
                  f"speed-up {s:.3f}; machine capacity for this case {capacity:.2f} cores "
                  f"(speed-up / capacity {s / capacity:.2f})", flush=True)
    if comm.Get_rank() == 0:
        ratio = [s / c for s, c in zip(speedups, capacities, strict=True)]
        print(f"{name} median speed-up on {comm.Get_size()} ranks: "
              f"{statistics.median(speedups):.3f} (min {min(speedups):.3f}, "
              f"max {max(speedups):.3f}, {repeat} pairs); median capacity "
              f"{statistics.median(capacities):.2f} cores (the same case run as {comm.Get_size()} "
              f"independent copies at once vs one alone); median speed-up / capacity "
              f"{statistics.median(ratio):.2f}", flush=True)


def checkpoint_cost(comm: MPI.Comm, name: str, repeat: int) -> None:
    """Seconds to write one checkpoint of the bench case, per million particles, and the
    fraction of the run it costs at the default cadence (one every 30 wall-clock minutes)."""
    cfg = case_config(name)
    _, sim = setup(comm, cfg)
    sim.advance()
    directory = Path(comm.bcast(tempfile.mkdtemp(prefix="dsph-bench-") if comm.rank == 0
                                else None))
    times = []
    for i in range(repeat):
        comm.Barrier()
        t0 = time.perf_counter()
        write_checkpoint(directory, comm, i, {"step": i}, {}, sim.slabs.bounds,
                         dict(sim.particles.arrays), keep=1)
        times.append(comm.allreduce(time.perf_counter() - t0, op=MPI.MAX))
    n = sim.global_count()
    if comm.rank == 0:
        t = statistics.median(times)
        size = sum(f.stat().st_size for f in directory.glob("ckpt_*.h5"))
        shutil.rmtree(directory, ignore_errors=True)
        every = cfg["checkpoint"]["interval_minutes"] * 60.0
        print(f"{name} checkpoint: ranks={comm.Get_size()} particles={n} "
              f"seconds={t:.3f} (median of {repeat}) seconds-per-million-particles="
              f"{t / n * 1e6:.3f} file-bytes-per-particle={size / n:.0f} "
              f"fraction-of-run-at-default-cadence={t / every:.2e}", flush=True)


def drifting_channel_config():
    """Fluid in the lower half of a periodic channel, drifting along the slab axis."""
    return resolve({
        "case": {"builder": "periodic_box", "dim": 2, "name": "bench-drift"},
        "periodic_box": {"cells": [400.0, 125.0], "dx": 0.01, "fill": [0.5, 1.0],
                         "mean_velocity": [1.0, 0.0], "noise": 0.02},
        "fluid": {"density": 1000.0, "viscosity": 1e-3},
        "sph": {"kernel": "wendland_c4", "background_pressure": 0.0},
        "checks": {"max_density_deviation": 0.5},
        "time": {"t_end": 10.0},
    }, source="bench-drift")


def rebalance_cost(comm: MPI.Comm, steps: int = 300) -> None:
    """Share of the run time spent deciding and doing rebalances, in a channel whose fluid
    starts in one half and drifts (25,000 particles)."""
    _, sim = setup(comm, drifting_channel_config())
    spent = [0.0]
    decide = sim._maybe_rebalance

    def timed() -> bool:
        t0 = time.perf_counter()
        moved = decide()  # histogram, decision, and (if moved) the migration to new slabs
        spent[0] += time.perf_counter() - t0
        return moved

    sim._maybe_rebalance = timed
    sim.advance()
    comm.Barrier()
    t0 = time.perf_counter()
    worst = 1.0
    for _ in range(steps):
        sim.advance()
        if sim.rebalances:  # the start (all fluid in one slab) is the case's premise
            worst = max(worst, sim.imbalance())
    total = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
    spent_max = comm.allreduce(spent[0], op=MPI.MAX)
    n = sim.global_count()
    if comm.rank == 0:
        print(f"rebalance: ranks={comm.Get_size()} particles={n} "
              f"steps={steps} rebalances={len(sim.rebalances)} "
              f"seconds-in-rebalancing={spent_max:.3f} of {total:.2f} "
              f"fraction-of-run={spent_max / total:.2e} worst-imbalance-after-first-rebalance="
              f"{worst:.3f}", flush=True)


def speed_ratio(comm: MPI.Comm, repeat: int, what: str,
                first: tuple[str, Callable[[], dict[str, float]]],
                second: tuple[str, Callable[[], dict[str, float]]]) -> None:
    """second / first in particle-steps per second per core, pairs of runs back to back (a
    ratio within one pair is what a drifting shared machine still allows to compare)."""
    ratios = []
    for i in range(repeat):
        a, b = first[1](), second[1]()
        ratio = b["particle_steps_per_s_per_core"] / a["particle_steps_per_s_per_core"]
        ratios.append(ratio)
        if comm.Get_rank() == 0:
            print(f"pair {i}: ranks={a['ranks']} {first[0]} "
                  f"{a['particle_steps_per_s_per_core']:.3e} {second[0]} "
                  f"{b['particle_steps_per_s_per_core']:.3e} particle-steps/s/core, "
                  f"ratio {ratio:.3f}", flush=True)
    if comm.Get_rank() == 0:
        print(f"{what} median ratio: {statistics.median(ratios):.3f}", flush=True)


def two_phase_ratio(comm: MPI.Comm, repeat: int) -> None:
    """Two-phase against single-phase speed."""
    speed_ratio(comm, repeat, "two-phase / single-phase",
                ("single-phase", lambda: bench(comm, "2d")),
                ("two-phase", lambda: bench(comm, "2d-two-phase")))


def colour_gradient_ratio(comm: MPI.Comm, repeat: int) -> None:
    """The two-phase case with (3.60) in its difference form against (3.60) as printed."""
    speed_ratio(comm, repeat, "difference / symmetric",
                ("symmetric", lambda: bench(comm, "2d-two-phase", "symmetric")),
                ("difference", lambda: bench(comm, "2d-two-phase", "difference")))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--case", choices=[*CASES, "all"], default="all")
    ap.add_argument("--two-phase-ratio", action="store_true",
                    help="alternate the 2d single-phase and the 2d two-phase case and print "
                    "the ratio of their particle-steps per second per core")
    ap.add_argument("--colour-gradient-ratio", action="store_true",
                    help="alternate the 2d two-phase case with the two forms of (3.60) and "
                    "print the ratio of their speeds")
    ap.add_argument("--scaling", action="store_true",
                    help="alternate 1-rank and all-rank runs and print the speed-up")
    ap.add_argument("--costs", action="store_true",
                    help="cost of a checkpoint and of rebalancing instead of the step rate")
    ap.add_argument("--baseline", metavar="REV",
                    help="compare with revision REV (a git worktree of it), each run a "
                    "separate dsph.cli process, in alternated pairs")
    ap.add_argument("--pairs", type=int, default=5, help="with --baseline: pairs per case")
    ap.add_argument("--ranks", type=int, default=1,
                    help="with --baseline: run each side under mpiexec -n RANKS")
    ap.add_argument("--steps", type=int,
                    help="with --baseline: steps per run (default: the case's own)")
    ap.add_argument("--t-end", type=float,
                    help="with --baseline: run to this simulated time instead of a number "
                    "of steps (for revisions whose time steps differ)")
    ap.add_argument("--json", type=Path, help="with --baseline: write every number here")
    ap.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                    help="a case setting, e.g. time.integrator=kick_drift_kick (string values "
                         "only); with --baseline for this tree's runs only; repeatable")
    args = ap.parse_args()
    SETTINGS.extend(args.settings)
    if args.baseline:
        return baseline(args)
    comm = MPI.COMM_WORLD
    if args.costs:
        for name in (RATE_CASES if args.case == "all" else [args.case]):
            checkpoint_cost(comm, name, args.repeat)
        if comm.Get_size() > 1:
            rebalance_cost(comm)
        return 0
    if args.two_phase_ratio:
        two_phase_ratio(comm, args.repeat)
        return 0
    if args.colour_gradient_ratio:
        colour_gradient_ratio(comm, args.repeat)
        return 0
    for name in (RATE_CASES if args.case == "all" else [args.case]):
        if args.scaling:
            scaling(comm, name, args.repeat)
            continue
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


def baseline(args: argparse.Namespace) -> int:
    """--baseline REV: every case (or --case) on this tree and on REV, side by side."""
    if args.pairs < 1 or args.ranks < 1 or (args.steps is not None and args.steps < 1):
        sys.exit("bench.py: --pairs, --ranks and --steps must be >= 1")
    if args.steps is not None and args.t_end is not None:
        sys.exit("bench.py: give --steps or --t-end, not both")
    names = list(CASES) if args.case == "all" else [args.case]
    try:
        bench_baseline.compare(
            Path(__file__).resolve().parents[1], args.baseline,
            {name: case_table(name) for name in names},
            {name: args.steps or CASES[name]["steps"] for name in names},
            args.pairs, ranks=args.ranks, t_end=args.t_end, json_path=args.json,
            this_settings=tuple(args.settings))
    except bench_baseline.BenchError as err:
        print(f"bench.py: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
