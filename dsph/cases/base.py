"""What every case builder provides."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from dsph.domain import Domain
from dsph.physics.kernels import kernel_spec
from dsph.schema import Derived, Key

if TYPE_CHECKING:  # config imports the builders; a builder only receives a Config
    from dsph.config import Config


@dataclass
class InitialParticles:
    """Particles of one slab as a builder makes them."""

    ids: np.ndarray
    x: np.ndarray
    kind: np.ndarray
    u: np.ndarray
    wall_u: np.ndarray
    phase: np.ndarray | None = None  # fluid phase of each particle (0 = w, 1 = n); None: all 0
    moving: np.ndarray | None = None  # walls that translate at their wall_u (pistons); None: none


class Case:
    """Base class: a geometry, initial state, reference scales and validation hooks."""

    # a mask of fluid positions: the region whose viscous forces the two-phase sums add as
    # `viscous_region` (for two_phase_diagnostics); None: none
    viscous_region: ClassVar[Callable[[np.ndarray], np.ndarray] | None] = None
    # the keys of the builder's own section [<builder>]
    SCHEMA: ClassVar[dict[str, Key]] = {}
    # the optional sections (dsph.schema.OPTIONAL_SECTIONS) it reads; a case file of this
    # builder that sets one of the others is refused
    SECTIONS: ClassVar[frozenset[str]] = frozenset()
    # keys of other sections that follow from the builder's keys: (section, key) -> Derived
    DERIVED: ClassVar[dict[tuple[str, str], Derived]] = {}

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.dim = cfg.dim
        self.params: dict[str, Any] = cfg[cfg.builder]
        spec = kernel_spec(cfg["sph"]["kernel"])
        self.support = spec.support

    # geometry ---------------------------------------------------------------
    @property
    def dx(self) -> float:
        raise NotImplementedError

    def wall_layers(self) -> int:
        """Wall ghost layers: enough to fill the kernel support k h (§4.1)."""
        h = self.cfg["sph"]["h_over_dx"]
        return int(math.ceil(self.support * h - 1e-9))

    def domain(self) -> Domain:
        raise NotImplementedError

    def reference_scales(self) -> tuple[float, float]:
        """(U_ref, L_ref) for the sound speed (3.68)."""
        raise NotImplementedError

    def pressure_scale(self) -> float:
        """A pressure difference [Pa] the case expects across its fluid that the reference
        scales of (3.68) do not foresee (the drainage's viscous drop across its sample); the
        sound speed keeps it within [sph] pressure_density_variation. None by default."""
        return 0.0

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        raise NotImplementedError

    def sample_volume(self, sim) -> float:
        """V of the specific interfacial areas a_ab = A_ab / V: here the fluid volume
        (collective call); porous samples give their bulk volume."""
        from dsph.parallel.reductions import sum_over_ranks
        from dsph.particles import FLUID

        n = sum_over_ranks(sim.comm, float(np.sum(sim.particles.kind == FLUID)))
        return n * self.dx**self.dim

    # diagnostics and validation ----------------------------------------------
    def on_step(self, sim) -> None:
        """Called collectively before the first step and after every step."""

    def on_snapshot(self, sim, outdir: Path) -> None:
        """Called collectively after each snapshot is written: the case's own per-snapshot
        outputs (profiles, pictures)."""

    def stop_flags(self, sim) -> np.ndarray:
        """This rank's numbers for the case's own stop, reduced (maximum over ranks) with the
        step's checks, so that deciding costs no collective of its own; none by default."""
        return np.zeros(0)

    def stop_reason(self, flags: np.ndarray) -> str | None:
        """The `stopped_by` of a case's own stop, from the reduced stop_flags, or None."""
        return None

    def two_phase_diagnostics(self, sim, sums: dict[str, Any]) -> dict[str, float]:
        """Case-specific two-phase columns from this rank's part of the two-phase sums
        (`analysis.measures.phase_sums`, computed once per row for the run's own two-phase
        columns too; collective call)."""
        return {}

    def diagnostics(self, sim) -> dict[str, float]:
        """Case-specific columns of diagnostics.csv (global values, collective call)."""
        return {}

    def state(self) -> dict[str, Any]:
        """What the case accumulates during a run (JSON-serialisable), for checkpoints."""
        return {}

    def restore(self, state: dict[str, Any]) -> None:
        """Take back what state() returned, after a restart."""

    def finish(self, sim, outdir: Path) -> dict[str, Any]:
        """Called collectively at the end of a run; returns a summary (rank 0 writes it)."""
        return {}
