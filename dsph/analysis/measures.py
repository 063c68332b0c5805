"""Measurements at a simulation's current state, from the pair loops of `physics/`: the wall
forces behind the drag (5.4), this rank's part of the two-phase measures (§4.4, §6.2.3), and the
global diagnostics every run writes. Each is a collective call (every rank calls it together)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from dsph.kinds import FLUID
from dsph.parallel import reductions
from dsph.physics import eos, single_phase, surface_stress
from dsph.schemes import InterfacialForces
from dsph.solver import Simulation


def wall_forces(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """(pressure, viscous) force of the walls on this rank's fluid at the current state;
    the drag on the solid (5.4) is minus their sum over ranks."""
    fields = sim.current_fields()
    nb, num = sim.neighbourhood, sim.num
    pressure, viscous = np.zeros(num.dim), np.zeros(num.dim)
    single_phase.wall_forces.specialised(num.loop_key)(
        nb.fluid_t, nb.fluid_starts, nb.nbr, fields.pair_state, num.h, num.alpha, pressure,
        viscous)
    return pressure, viscous


def phase_sums(sim: Simulation, tension_wn: float,
               region: Callable[[np.ndarray], np.ndarray] | None = None
               ) -> dict[str, np.ndarray]:
    """This rank's part of the two-phase measures at the current state (the caller
    reduces): per owned particle phase, number density, pressure, velocity, position; colour
    gradients of fluid and wall particles; the reduced interfacial force of the wn interface
    alone (3.62, 3.63) on the fluid; viscous forces summed by phase pair; which fluid particles
    are interfacial (another fluid within k h). With a `region` (a mask of fluid positions):
    also `viscous_region`, the viscous forces summed over the fluid particles in it (a
    sample's F^V, §6.2.3)."""
    sim.current_fields()  # valid lists at the current positions
    num, nb, P = sim.num, sim.neighbourhood, sim.particles
    pf = sim.scheme.pair_fields(P, P.x, P.u, nb)
    wn = np.zeros((num.n_phases, num.n_phases))
    wn[0, 1] = wn[1, 0] = tension_wn
    force_wn, grad = InterfacialForces(num)(nb, pf.x, pf.number_density, wn)
    nf = nb.fluid_t.size
    state = single_phase.pack_pair_state(pf.x, pf.v, pf.pressure, pf.number_density, nb.mus,
                                         nb.kinds)
    by_phase = single_phase.viscous_by_phase.specialised(num.loop_key)
    viscous = np.zeros((num.n_phases, num.n_phases, num.dim))
    by_phase(nb.fluid_t, nb.fluid_starts, nb.nbr, state, nb.phases,
             np.zeros(0, dtype=np.bool_), num.h, num.alpha, viscous)
    extra = {}
    if region is not None:
        extra["viscous_region"] = np.zeros_like(viscous)
        inside = np.ascontiguousarray(region(pf.x[nb.fluid_t]), dtype=np.bool_)
        by_phase(nb.fluid_t, nb.fluid_starts, nb.nbr, state, nb.phases, inside, num.h,
                 num.alpha, extra["viscous_region"])
    interfacial = np.empty(nf, dtype=np.bool_)
    surface_stress.within_reach_of_other_fluid(
        nb.fluid_t, nb.fluid_starts, nb.nbr, pf.x, nb.phases, num.solid, num.cutoff,
        interfacial)
    targets = nb.targets
    return {"phase": nb.phases[targets], "number_density": pf.number_density[targets],
            "position": pf.x[targets],
            "interfacial": interfacial,
            "pressure": pf.pressure[targets], "velocity": pf.v[targets], "grad": grad,
            "force_wn": force_wn, "viscous": viscous, "fluid_rows": nf, **extra}


def diagnostics(sim: Simulation) -> dict[str, float]:
    """step, time, dt, kinetic_energy, max_speed, max_density_error (global)."""
    P = sim.particles
    f = sim.state_fields()
    fluid = P.kind == FLUID
    u = P.u[fluid]
    # exactly rounded, so the row does not depend on the storage order (which a restart
    # changes)
    ke = 0.5 * math.fsum(P.m[fluid] * np.sum(u * u, axis=1))
    speed = float(np.sqrt(np.max(np.sum(u * u, axis=1), initial=0.0)))
    derr = eos.density_error(f.number_density[fluid], P.m[fluid], P.rho0[fluid])
    speed, derr = reductions.max_over_ranks(sim.comm, np.array([speed, derr]))
    return {
        "step": sim.step,
        "time": sim.time,
        "dt": sim.num.dt,
        "kinetic_energy": reductions.sum_over_ranks(sim.comm, ke),
        "max_speed": float(speed),
        "max_density_error": float(derr),
    }
