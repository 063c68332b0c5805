"""Set-up: from a resolved case (or a checkpoint) to this rank's particles and the
Simulation; the derived numbers (dx, h, sound speed (3.68), time step (3.67)) on the way."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from mpi4py import MPI

from dsph.cases import Case, make_case
from dsph.config import Config, ConfigError, restart_mismatches
from dsph.domain import Domain
from dsph.integrators import make_integrator
from dsph.io.checkpoint import (
    Checkpoint,
    CheckpointError,
    read_checkpoint,
    restart_candidates,
)
from dsph.numba_startup import skip_blas_probe
from dsph.parallel.balance import Rebalancing
from dsph.parallel.decomposition import DecompositionError, Slabs, equal_slabs
from dsph.particles import CARRIED_FIELDS, FLUID, WALL, Particles
from dsph.physics import eos, surface_stress
from dsph.physics.kernels import kernel_spec
from dsph.run.outdir import owner_run_id
from dsph.solver import Numerics, Simulation

log = logging.getLogger("dsph")


def derived_numbers(cfg: Config, case: Case) -> dict[str, float]:
    """dx, h, cutoff, sound speed and the time-step bound, from the case alone."""
    spec = kernel_spec(cfg["sph"]["kernel"])
    dx = case.dx
    h = cfg["sph"]["h_over_dx"] * dx
    u_ref, l_ref = case.reference_scales()
    u_ref = cfg["sph"]["reference_velocity"] or u_ref
    l_ref = cfg["sph"]["reference_length"] or l_ref
    fluids = fluid_phases(cfg)
    sigma = cfg["tension"]["wn"]
    body = float(np.linalg.norm(cfg["body_force"]["acceleration"]))
    pressure_scale = case.pressure_scale()
    c2_phases = sound_speeds_squared(cfg, u_ref, l_ref, pressure_scale)
    c2 = max(c2_phases)
    rho_c2 = max(c * rho for c, (rho, _) in zip(c2_phases, fluids, strict=True))
    dt_stable = eos.stable_time_step(h, math.sqrt(c2), *eos.viscous_limit_pair(fluids), body,
                                     sigma, min_density=min(r for r, _ in fluids))
    dt_viscous = eos.viscous_time_step(h, *eos.viscous_limit_pair(fluids))
    dt = cfg["time"]["dt"]
    if dt is not None and dt > dt_stable * (1 + 1e-12):
        raise ConfigError(f"{cfg.source}: [time] dt: {dt:g} s exceeds the stability bound "
                          f"(3.67) of {dt_stable:g} s; remove it or choose a smaller value")
    return {"dx": dx, "h": h, "cutoff": spec.support * h, "u_ref": u_ref, "l_ref": l_ref,
            "pressure_scale": pressure_scale,
            "c2": c2, "sound_speed": math.sqrt(c2), "dt_stable": dt_stable,
            "dt_viscous": dt_viscous,
            "dt": dt if dt is not None else dt_stable,
            "rho_c2": rho_c2, "p0": cfg["sph"]["background_pressure"] * rho_c2,
            "p_b": cfg["sph"]["transport_pressure"] * rho_c2}


def sound_speeds_squared(cfg: Config, u_ref: float, l_ref: float,
                         pressure_scale: float = 0.0) -> list[float]:
    """c^2 of (3.68) for each fluid phase, in phase order, from the reference scales, and at
    least pressure_scale / (rho_0 [sph] pressure_density_variation): the case's expected
    pressure difference (Case.pressure_scale) within that density budget."""
    body = float(np.linalg.norm(cfg["body_force"]["acceleration"]))
    budget = cfg["sph"]["pressure_density_variation"]
    return [max(eos.sound_speed_squared(u_ref, l_ref, mu, rho, body,
                                        cfg["sph"]["density_variation"], cfg["tension"]["wn"]),
                pressure_scale / (rho * budget))
            for rho, mu in fluid_phases(cfg)]


def fluid_phases(cfg: Config) -> list[tuple[float, float]]:
    """(rho_0, mu) of each fluid phase: [fluid] (the wetting phase w, or the only fluid) and,
    for two-phase flow, [non_wetting] (n)."""
    phases = [(cfg["fluid"]["density"], cfg["fluid"]["viscosity"])]
    nw = cfg["non_wetting"]
    if nw["density"] is not None:
        phases.append((nw["density"], nw["viscosity"]))
    return phases


def tension_matrix(cfg: Config) -> np.ndarray | None:
    """σ between the phases w, n and the solid (surface_stress numbering), or None when no
    interfacial tension acts (single phase, or all σ zero)."""
    fluids = fluid_phases(cfg)
    t = cfg["tension"]
    if len(fluids) < 2 or not any((t["wn"], t["ws"], t["ns"])):
        return None
    return surface_stress.tension_matrix(2, {(0, 1): t["wn"], (0, 2): t["ws"],
                                             (1, 2): t["ns"]})


def loop_flags(comm: MPI.Comm, P: Particles) -> dict[str, bool]:
    """The pair-loop flags of Numerics from the particles of all ranks (collective: the same
    answer on every rank): uniform_viscosity when every fluid particle has the same mu (then
    mu_ij = mu_i, 3.59; wall ghosts never enter the mean), walls when any rank holds a wall
    particle. Taken from the particles, not the case, so that a run from a checkpoint gets
    the flags of the data its loops read."""
    fluid = P.kind == FLUID
    mu = P.mu[fluid]
    low = comm.allreduce(float(mu.min()) if mu.size else math.inf, op=MPI.MIN)
    high = comm.allreduce(float(mu.max()) if mu.size else -math.inf, op=MPI.MAX)
    walls = comm.allreduce(int(not fluid.all()), op=MPI.MAX) == 1
    return {"uniform_viscosity": low == high, "walls": walls}


def numerics(cfg: Config, derived: dict[str, float], domain: Domain) -> Numerics:
    spec = kernel_spec(cfg["sph"]["kernel"])
    num = Numerics(
        dim=cfg.dim, dx=derived["dx"], h=derived["h"], kernel_id=spec.kernel_id,
        support=spec.support, body=np.array(cfg["body_force"]["acceleration"], dtype=float),
        p0=derived["p0"], dt=derived["dt"], skin=cfg["parallel"]["skin"],
        transport_pressure=derived["p_b"], extra_stress=cfg["sph"]["scheme"] == "transport",
        n_phases=len(fluid_phases(cfg)) + 1,
        tension=tension_matrix(cfg),
        symmetric_colour_gradient=cfg["tension"]["colour_gradient"] == "symmetric",
        wetting=cfg["tension"]["wetting"])
    if num.rehome_margin < 0.5 * num.list_skin:
        least = num.list_skin * (1 + 0.5 / 0.9) / num.cutoff
        raise ConfigError(f"{cfg.source}: [parallel] skin: {num.skin:g} leaves the halo no "
                          f"room for particles to move between neighbour-list rebuilds; use "
                          f"at least {math.ceil(least * 100) / 100:g}")
    for a in range(domain.dim):
        if domain.periodic[a] and domain.length[a] < num.halo_width:
            need = math.ceil(num.halo_width / num.dx)
            raise DecompositionError(
                f"the periodic length along axis {a} ({domain.length[a]:g} m) is shorter than "
                f"the halo width k h (1 + skin) = {num.halo_width:g} m; make the box at least "
                f"{need} particle spacings long along that axis, or lower [sph] h_over_dx "
                f"({cfg['sph']['h_over_dx']:g}) or [parallel] skin ({num.skin:g})")
    return num


def setup(comm: MPI.Comm, cfg: Config, restart: Checkpoint | None = None,
          initial: InitialState | None = None, case: Case | None = None
          ) -> tuple[Case, Simulation]:
    """Build this rank's particles (or take them from a checkpoint, to continue that run or,
    as `initial`, to start a new one from its particles) and the simulation; `case`: the
    case of cfg if the caller made it already (a porous geometry takes long to build)."""
    skip_blas_probe()
    case = make_case(cfg) if case is None else case
    domain = case.domain()
    derived = derived_numbers(cfg, case)
    num = numerics(cfg, derived, domain)
    axis = cfg["parallel"]["axis"]
    source = restart if restart is not None else (initial.checkpoint if initial else None)
    if source is not None and len(source.bounds) == comm.Get_size() + 1:
        slabs = Slabs(axis=axis, bounds=np.asarray(source.bounds, dtype=float))
    else:
        slabs = equal_slabs(domain, axis, comm.Get_size(), num.dx, min_width=num.cutoff)
    if source is not None:
        P = particles_from_checkpoint(cfg.dim, source)
    else:
        P = build_particles(comm, cfg, case, slabs, num, derived)
    if initial is not None:
        initial.apply(P, phase_properties(cfg, derived)[2])
    num = replace(num, **loop_flags(comm, P))
    rebalancing = Rebalancing(enabled=cfg["parallel"]["rebalance"],
                              threshold=cfg["parallel"]["imbalance_threshold"])
    sim = Simulation(comm, P, domain, slabs, num, rebalancing,
                     max_density_deviation=cfg["checks"]["max_density_deviation"],
                     integrator=make_integrator(cfg["time"]["integrator"], num,
                                                derived["dt_viscous"]))
    if source is not None:
        sim.migrate(walls_too=True)  # rows were read in blocks; send each to its owner
    if restart is not None:
        sim.step = int(restart.attrs["step"])
        sim.restore_lists(restart.state["lists"])
        sim.integrator.restore(restart.state.get("integrator", {}))
        case.restore(restart.state["case"])
    return case, sim


def build_particles(comm: MPI.Comm, cfg: Config, case: Case, slabs: Slabs, num: Numerics,
                    derived: dict[str, float]) -> Particles:
    init = case.build(comm.Get_rank(), slabs.slab(comm.Get_rank()), slabs.axis)
    n = len(init.ids)
    P = Particles.empty(cfg.dim, n)
    fluids = fluid_phases(cfg)
    phase = np.where(init.kind == FLUID, 0 if init.phase is None else init.phase, len(fluids))
    bad = (init.kind == FLUID) & ((phase < 0) | (phase >= len(fluids)))
    if bad.any():
        raise ConfigError(f"{cfg.source}: the {cfg.builder} builder places particles of fluid "
                          f"phase {int(phase[bad][0])}, but the case has {len(fluids)} fluid "
                          f"phase(s); set [non_wetting] density and viscosity for two")
    rho0, mu, c2 = phase_properties(cfg, derived)
    P.arrays["id"][:] = init.ids
    P.arrays["x"][:] = init.x
    P.arrays["x_ref"][:] = init.x
    P.arrays["u"][:] = np.where(init.kind[:, None] == FLUID, init.u, 0.0)
    if init.moving is not None:  # a piston's particles move with the surface they represent
        pistons = init.moving & (init.kind == WALL)
        P.arrays["u"][pistons] = init.wall_u[pistons]
    P.arrays["kind"][:] = init.kind
    P.arrays["phase"][:] = phase
    P.arrays["m"][:] = rho0[phase] * num.dx**cfg.dim
    P.arrays["rho0"][:] = rho0[phase]
    P.arrays["mu"][:] = mu[phase]
    P.arrays["c2"][:] = c2[phase]
    P.arrays["wall_u"][:] = init.wall_u
    P.check()
    n_fluid = comm.allreduce(int(np.sum(P.kind == FLUID)))
    if n_fluid == 0:
        raise ConfigError(f"{cfg.source}: the geometry holds no fluid particles; check the "
                          f"[{cfg.builder}] keys")
    return P


def phase_properties(cfg: Config, derived: dict[str, float]
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rho_0, mu and c^2 indexed by phase (fluids, then the solid, whose wall ghosts take the
    first fluid's values for their equation of state)."""
    fluids = fluid_phases(cfg)
    rho0 = np.array([r for r, _ in fluids] + [fluids[0][0]])
    mu = np.array([m for _, m in fluids] + [fluids[0][1]])
    c2_by_phase = sound_speeds_squared(cfg, derived["u_ref"], derived["l_ref"],
                                       derived["pressure_scale"])
    c2 = np.array(c2_by_phase + [c2_by_phase[0]])
    return rho0, mu, c2


def particles_from_checkpoint(dim: int, ckpt: Checkpoint) -> Particles:
    P = Particles.empty(dim, len(ckpt.rows["id"]))
    missing = sorted(set(P.arrays) - set(ckpt.rows) - set(CARRIED_FIELDS))
    if missing:
        raise CheckpointError(f"{ckpt.path}: checkpoint lacks particle fields {missing}")
    for name in P.arrays:
        if name in ckpt.rows:
            P.arrays[name] = np.ascontiguousarray(ckpt.rows[name]).astype(P.arrays[name].dtype)
    P.check()
    return P


@dataclass
class InitialState:
    """Another run's particles as the start of a new run (time 0): positions and densities as
    they were, fluid velocities times `velocity_scale`, the sound speed of this case. Used to
    step through a sweep of drives from the previous, developed flow instead of from rest."""

    checkpoint: Checkpoint
    velocity_scale: float = 1.0

    def apply(self, P: Particles, c2_by_phase: np.ndarray) -> None:
        fluid = P.kind == FLUID
        P.arrays["u"][fluid] *= self.velocity_scale
        P.arrays["c2"][:] = c2_by_phase[P.phase]
        P.arrays["x_ref"][:] = P.arrays["x"]


def load_initial_state(comm: MPI.Comm, cfg: Config, path: Path, velocity_scale: float
                       ) -> InitialState:
    """Read a checkpoint as the initial state of a new run of this case: the geometry,
    resolution, kernel and fluid must be those it was written with."""
    if not (math.isfinite(velocity_scale) and velocity_scale >= 0):
        raise ConfigError(f"--velocity-scale: must be a finite number >= 0, got "
                          f"{velocity_scale}")
    ckpt = read_newest_good(comm, path, owner_run=False)
    diffs = restart_mismatches(cfg, str(ckpt.attrs.get("case_toml", "")), initial_state=True)
    if diffs:
        shown = "; ".join(diffs[:3]) + (f"; and {len(diffs) - 3} more" if len(diffs) > 3
                                        else "")
        raise CheckpointError(f"{ckpt.path}: cannot start from this checkpoint, it was "
                              f"written by a case with other particles ({shown}); only the "
                              f"body force, time, steady-state, checks and sound-speed keys "
                              f"may differ")
    return InitialState(ckpt, velocity_scale)


def load_restart(comm: MPI.Comm, cfg: Config, path: Path) -> Checkpoint:
    """Read and verify a checkpoint and make sure it belongs to this case (given a directory:
    its newest checkpoint of the run that owns the directory)."""
    ckpt = read_newest_good(comm, path, owner_run=True)
    diffs = restart_mismatches(cfg, str(ckpt.attrs.get("case_toml", "")))
    if diffs:
        shown = "; ".join(diffs[:3]) + (f"; and {len(diffs) - 3} more" if len(diffs) > 3
                                        else "")
        raise CheckpointError(f"{ckpt.path}: written by a different case ({shown}); restart "
                              f"with the case file it was written from")
    return ckpt


def read_newest_good(comm: MPI.Comm, path: Path, owner_run: bool) -> Checkpoint:
    """Read the checkpoint `path` names (a file, or a directory's newest; with owner_run only
    checkpoints of the run whose run.json owns the directory). One that cannot be used is
    refused naming the newest older one of the same run that can (collective)."""
    candidates, problem = None, None
    if comm.Get_rank() == 0:
        try:
            owner = owner_run_id(path if Path(path).is_dir() else Path(path).parent)
            candidates = restart_candidates(Path(path), owner if owner_run else None)
        except CheckpointError as err:
            problem = str(err)
    candidates, problem = comm.bcast((candidates, problem))
    if problem:
        raise CheckpointError(problem)
    try:
        return read_checkpoint(candidates[0], comm)
    except CheckpointError as err:
        first = err
    for older in candidates[1:]:
        try:
            read_checkpoint(older, comm)
        except CheckpointError:
            continue
        raise CheckpointError(f"{first}; the newest good checkpoint of this run is {older}: "
                              f"--restart {older}") from None
    raise first


def warn_tensile(cfg: Config, num: Numerics, case: Case) -> None:
    """The interfacial stress (3.61) is a tension of about sigma / (k h) along an interface;
    a background pressure p_0 below a few times that lets it pull the particles there into
    clumps (tensile instability), which drives spurious currents (docs/validation/droplet.md).
    The transport scheme keeps p_0 out of the momentum balance unless the case gives one."""
    if num.tension is None:
        return
    stress = float(num.tension.max()) / num.cutoff
    if num.p0 < 4.0 * stress:
        need = 4.0 * stress / derived_numbers(cfg, case)["rho_c2"]
        transport = (" (with scheme = \"transport\" also transport_pressure = 1: "
                     "docs/two_phase.md)" if cfg["sph"]["scheme"] == "transport" else "")
        log.warning("[sph] background_pressure: p_0 = %.3g Pa is below 4 sigma / (k h) = %.3g "
                    "Pa; interfaces may clump and drive spurious currents. Use "
                    "background_pressure >= %.2g%s", num.p0, 4.0 * stress, need, transport)
