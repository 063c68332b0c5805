"""What a run will cost, before it starts: particles (counted slab by slab, so counting needs
little memory), steps to t_end, memory and wall time from measured figures; and the refusal
of a run whose particles cannot fit the memory of the machine.

Memory is a fixed part per process plus a part per particle, time perfect scaling of a
measured rate per core over the ranks (an optimistic bound).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mpi4py import MPI

from dsph.cases import Case
from dsph.config import Config

# Peak memory = BYTES_PER_PROCESS + N x the slope per particle (tools/bench.py's cases), and
# the step rates by case kind and integrator, of validation runs on a 2-vCPU machine
# (docs/performance.md, "What dsph check estimates from").
BYTES_PER_PARTICLE = {"2d": 700.0, "3d": 1700.0, "2d-two-phase": 800.0,
                      "3d-two-phase": 2000.0}
BYTES_PER_PROCESS = 300e6
STEPS_PER_SECOND_PER_CORE = {
    "2d": {"predictor_corrector": 4.2e5, "kick_drift_kick": 7.6e5},
    "3d": {"predictor_corrector": 9.0e4, "kick_drift_kick": 1.25e5},
    "2d-two-phase": {"predictor_corrector": 3.5e5, "kick_drift_kick": 6.5e5},
    "3d-two-phase": {"predictor_corrector": 5.9e4, "kick_drift_kick": 9.5e4},
}
FIGURES_FROM = "measured on a 2-vCPU machine, docs/performance.md"

COUNT_LIMIT = 100_000_000  # lattice sites beyond which particles are not counted one by one
SITES_PER_SLAB = 2_000_000  # counting builds the case in slabs of at most this many sites


class ResourceError(RuntimeError):
    """The machine cannot give the run what it needs (memory); the message says what."""


@dataclass
class Cost:
    particles: int
    counted: bool  # False: the lattice sites of the box, an upper bound
    steps: int
    kind: str  # which measured figures apply (a key of BYTES_PER_PARTICLE)
    ranks: int
    integrator: str  # [time] integrator: one or two force evaluations a step

    @property
    def rate_per_core(self) -> float:
        return STEPS_PER_SECOND_PER_CORE[self.kind][self.integrator]

    @property
    def bytes(self) -> float:
        return self.ranks * BYTES_PER_PROCESS + self.particles * BYTES_PER_PARTICLE[self.kind]

    @property
    def seconds(self) -> float:
        return self.particles * self.steps / (self.rate_per_core * self.ranks)

    def lines(self) -> list[str]:
        about = "" if self.counted else "at most "
        return [
            f"particles: {about}{self.particles:,d}"
            + ("" if self.counted else " (lattice sites of the box; too many to count)"),
            f"steps: {self.steps:,d}",
            f"memory: about {_bytes(self.bytes)} on {self.ranks} rank(s) "
            f"({BYTES_PER_PARTICLE[self.kind] / 1e3:.1f} kB per particle for a {self.kind} "
            f"case plus {_bytes(BYTES_PER_PROCESS)} per rank; {FIGURES_FROM})",
            f"time: about {_duration(self.seconds)} on {self.ranks} core(s) "
            f"({self.rate_per_core:.3g} particle-steps/s per core with {self.integrator}; "
            f"{FIGURES_FROM}; more ranks do not scale perfectly)"]


def cost_kind(cfg: Config) -> str:
    two_phase = cfg["non_wetting"]["density"] is not None
    return f"{cfg.dim}d" + ("-two-phase" if two_phase else "")


def lattice_sites(case: Case) -> int:
    """Lattice sites of the box (every particle, wall ghosts included, lies inside it)."""
    cells = np.rint(case.domain().length / case.dx)
    return int(np.prod(np.maximum(cells, 1.0)))


def count_particles(case: Case, axis: int) -> tuple[int, bool]:
    """(particles, counted): built slab by slab (serial) when the box has at most COUNT_LIMIT
    lattice sites, otherwise the sites themselves."""
    sites = lattice_sites(case)
    if sites > COUNT_LIMIT:
        return sites, False
    domain = case.domain()
    columns = max(1, int(round(domain.length[axis] / case.dx)))
    per_column = max(1, sites // columns)
    width = max(1, SITES_PER_SLAB // per_column) * case.dx
    lo, hi = domain.lo[axis], domain.hi[axis]
    n = 0
    left = lo
    while left < hi:
        right = min(hi, left + width)
        n += len(case.build(0, (left, right), axis).ids)
        left = right
    return n, True


def estimate_cost(cfg: Config, case: Case, steps: int, ranks: int) -> Cost:
    n, counted = count_particles(case, cfg["parallel"]["axis"])
    return Cost(particles=n, counted=counted, steps=steps, kind=cost_kind(cfg), ranks=ranks,
                integrator=cfg["time"]["integrator"])


def available_bytes() -> float | None:
    """Memory this node can still give: MemAvailable, or less under a cgroup limit; None
    where neither can be read."""
    found = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(float(line.split()[1]) * 1024)
    except OSError:
        pass
    for limit, usage in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                         ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                          "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            cap = Path(limit).read_text().strip()
            if cap != "max" and float(cap) < 2**60:
                found.append(float(cap) - float(Path(usage).read_text()))
        except (OSError, ValueError):
            continue
    return min(found) if found else None


def refuse_if_too_big(comm: MPI.Comm, cfg: Config, case: Case, available: float | None = None
                      ) -> None:
    """Raise ResourceError on every rank when the particles cannot fit the memory of the
    nodes (their share per node, at the measured bytes per particle); counts only when the
    box's lattice sites alone would not fit, so an ordinary run pays nothing."""
    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    share = node.Get_size() / comm.Get_size()
    problem = None
    if node.Get_rank() == 0:
        free = available_bytes() if available is None else available
        per_particle = BYTES_PER_PARTICLE[cost_kind(cfg)]
        if free is not None and lattice_sites(case) * per_particle * share > free:
            n, counted = count_particles(case, cfg["parallel"]["axis"])
            need = n * per_particle * share
            if need > free:
                problem = (f"{cfg.source}: {'' if counted else 'up to '}{n:,d} particles need "
                           f"about {_bytes(need)} on this node ({per_particle / 1e3:.1f} kB "
                           f"each) but it has {_bytes(free)} free; lower the resolution or run "
                           f"on more nodes (dsph check prints the estimate)")
    node.Free()
    problems = [p for p in comm.allgather(problem) if p]
    if problems:
        raise ResourceError(problems[0])


def _bytes(b: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 172800:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.3g} days"
