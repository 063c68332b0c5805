"""From a resolved case to a running simulation, and the output cadence around the time loop."""

from __future__ import annotations

import datetime
import json
import logging
import math
import platform
import signal
import subprocess
import sys
import time as wallclock
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mpi4py import MPI

from dsph import __version__
from dsph.analysis import measures, two_phase
from dsph.analysis.steady import SteadyState
from dsph.cases import Case, make_case
from dsph.config import Config, ConfigError, restart_mismatches
from dsph.domain import Domain
from dsph.io.checkpoint import (
    Checkpoint,
    CheckpointError,
    read_checkpoint,
    resolve_restart_path,
    write_checkpoint,
)
from dsph.io.diagnostics import DiagnosticsFile
from dsph.io.snapshots import write_snapshot, write_xdmf
from dsph.parallel.balance import Rebalancing
from dsph.parallel.decomposition import DecompositionError, Slabs, equal_slabs
from dsph.particles import FLUID, Particles
from dsph.physics import eos, surface_stress
from dsph.physics.kernels import kernel_spec
from dsph.solver import Numerics, Simulation, SimulationError

log = logging.getLogger("dsph")


class OutputError(RuntimeError):
    """The output directory cannot be used."""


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
    c2_phases = sound_speeds_squared(cfg, u_ref, l_ref)
    c2 = max(c2_phases)
    rho_c2 = max(c * rho for c, (rho, _) in zip(c2_phases, fluids, strict=True))
    dt_stable = eos.stable_time_step(h, math.sqrt(c2), *eos.viscous_limit_pair(fluids), body,
                                     sigma, min_density=min(r for r, _ in fluids))
    dt = cfg["time"]["dt"]
    if dt is not None and dt > dt_stable * (1 + 1e-12):
        raise ConfigError(f"{cfg.source}: [time] dt: {dt:g} s exceeds the stability bound "
                          f"(3.67) of {dt_stable:g} s; remove it or choose a smaller value")
    return {"dx": dx, "h": h, "cutoff": spec.support * h, "u_ref": u_ref, "l_ref": l_ref,
            "c2": c2, "sound_speed": math.sqrt(c2), "dt_stable": dt_stable,
            "dt": dt if dt is not None else dt_stable,
            "p0": cfg["sph"]["background_pressure"] * rho_c2,
            "p_b": cfg["sph"]["transport_pressure"] * rho_c2}


def sound_speeds_squared(cfg: Config, u_ref: float, l_ref: float) -> list[float]:
    """c^2 of (3.68) for each fluid phase, in phase order, from the reference scales."""
    body = float(np.linalg.norm(cfg["body_force"]["acceleration"]))
    return [eos.sound_speed_squared(u_ref, l_ref, mu, rho, body,
                                    cfg["sph"]["density_variation"], cfg["tension"]["wn"])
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


def numerics(cfg: Config, derived: dict[str, float], domain: Domain) -> Numerics:
    spec = kernel_spec(cfg["sph"]["kernel"])
    num = Numerics(
        dim=cfg.dim, dx=derived["dx"], h=derived["h"], kernel_id=spec.kernel_id,
        support=spec.support, body=np.array(cfg["body_force"]["acceleration"], dtype=float),
        p0=derived["p0"], dt=derived["dt"], skin=cfg["parallel"]["skin"],
        transport_pressure=derived["p_b"], n_phases=len(fluid_phases(cfg)) + 1,
        tension=tension_matrix(cfg),
        symmetric_colour_gradient=cfg["tension"]["colour_gradient"] == "symmetric")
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
                f"{need} particle spacings long along that axis")
    return num


def setup(comm: MPI.Comm, cfg: Config, restart: Checkpoint | None = None,
          initial: InitialState | None = None) -> tuple[Case, Simulation]:
    """Build this rank's particles (or take them from a checkpoint, to continue that run or,
    as `initial`, to start a new one from its particles) and the simulation."""
    case = make_case(cfg)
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
    rebalancing = Rebalancing(enabled=cfg["parallel"]["rebalance"],
                              threshold=cfg["parallel"]["imbalance_threshold"])
    sim = Simulation(comm, P, domain, slabs, num, rebalancing,
                     max_density_deviation=cfg["checks"]["max_density_deviation"])
    if source is not None:
        sim.migrate(walls_too=True)  # rows were read in blocks; send each to its owner
    if restart is not None:
        sim.step = int(restart.attrs["step"])
        sim.restore_lists(restart.state["lists"])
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
    c2_by_phase = sound_speeds_squared(cfg, derived["u_ref"], derived["l_ref"])
    c2 = np.array(c2_by_phase + [c2_by_phase[0]])
    return rho0, mu, c2


def particles_from_checkpoint(dim: int, ckpt: Checkpoint) -> Particles:
    P = Particles.empty(dim, len(ckpt.rows["id"]))
    missing = sorted(set(P.arrays) - set(ckpt.rows))
    if missing:
        raise CheckpointError(f"{ckpt.path}: checkpoint lacks particle fields {missing}")
    for name in P.arrays:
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
    ckpt = read_checkpoint(resolve_restart_path(path), comm)
    diffs = restart_mismatches(cfg, str(ckpt.attrs.get("case_toml", "")), initial_state=True)
    if diffs:
        shown = "; ".join(diffs[:3]) + (f"; and {len(diffs) - 3} more" if len(diffs) > 3
                                        else "")
        raise CheckpointError(f"{ckpt.path}: cannot start from this checkpoint, it was "
                              f"written by a case with other particles ({shown}); only the "
                              f"body force, time, steady-state, checks and sound-speed keys "
                              f"may differ")
    return InitialState(ckpt, velocity_scale)


@dataclass
class RunLimits:
    t_end: float
    max_steps: int | None

    def last_step(self, dt: float) -> int:
        n = math.ceil(self.t_end / dt - 1e-9)
        return n if self.max_steps is None else min(n, self.max_steps)


class Output:
    """Snapshots, XDMF index and diagnostics at their cadence."""

    def __init__(self, outdir: Path, sim: Simulation, case: Case, cfg: Config) -> None:
        self.outdir = outdir
        self.sim = sim
        self.case = case
        o = cfg["output"]
        t_end = cfg["time"]["t_end"]
        self.snap_every = o["snapshot_interval"]
        self.diag_every = o["diagnostics_interval"] or t_end / 200.0
        self.next_snap = 0.0
        self.next_diag = 0.0
        self.snapshots: list[tuple[float, str, int, int]] = []
        self.diag = DiagnosticsFile(outdir / "diagnostics.csv", sim.rank)
        self.kernel = cfg["sph"]["kernel"]
        self.tension_wn = cfg["tension"]["wn"]
        st = cfg["steady"]
        self.steady = None if st["window"] is None else SteadyState(st["tolerance"], st["window"])

    def state(self) -> dict[str, Any]:
        return {"next_snap": self.next_snap, "next_diag": self.next_diag,
                "snapshots": self.snapshots,
                "steady": None if self.steady is None else self.steady.state()}

    def restore(self, state: dict[str, Any]) -> None:
        """Continue the cadence of an interrupted run; its rows after the checkpoint go."""
        self.next_snap = state["next_snap"]
        self.next_diag = state["next_diag"]
        self.snapshots = [tuple(e) for e in state["snapshots"]]
        if self.steady is not None and state.get("steady"):
            self.steady.restore(state["steady"])
        self.diag.resume(self.sim.step)

    def due(self, final: bool = False) -> None:
        t = self.sim.time
        eps = 1e-9 * self.sim.num.dt
        if final or t >= self.next_diag - eps:
            row: dict[str, Any] = measures.diagnostics(self.sim)
            if self.steady is not None:
                row["energy_change"] = self.steady.update(t, row["kinetic_energy"])
            if self.sim.num.n_phases > 2:
                row.update(two_phase.measures(
                    self.sim.comm, measures.phase_sums(self.sim, self.tension_wn),
                    self.case.sample_volume(self.sim), self.sim.num.dim))
            row.update(self.case.diagnostics(self.sim))
            self.diag.write(row)
            while self.next_diag <= t + eps:
                self.next_diag += self.diag_every
        snap_due = self.snap_every is not None and t >= self.next_snap - eps
        if final or self.sim.step == 0 or snap_due:
            self.snapshot()
            if self.snap_every is not None:
                while self.next_snap <= t + eps:
                    self.next_snap += self.snap_every

    def snapshot(self) -> None:
        sim = self.sim
        if self.snapshots and self.snapshots[-1][1].endswith(f"{sim.step:08d}.h5"):
            return
        f = sim.current_fields()
        rel = f"snapshots/snap_{sim.step:08d}.h5"
        self._write(rel, f.pressure, f.number_density)
        n = sim.global_count()
        self.snapshots.append((sim.time, rel, n, sim.num.dim))
        if sim.rank == 0:
            write_xdmf(self.outdir / "snapshots.xdmf", self.snapshots)

    def failure_snapshot(self) -> Path:
        """The state the run stopped in, fields of the failing evaluation where they exist
        (collective; no force evaluation, which may be what failed)."""
        sim = self.sim
        n = sim.particles.n
        last = sim.last_evaluation
        ok = last is not None and last.pressure.shape[0] == n
        rel = f"snapshots/failure_{sim.step + 1:08d}.h5"
        self._write(rel, last.pressure if ok else np.full(n, np.nan),
                    last.number_density if ok else np.full(n, np.nan))
        return self.outdir / rel

    def _write(self, rel: str, pressure: np.ndarray, number_density: np.ndarray) -> None:
        sim = self.sim
        P = sim.particles
        attrs = {"time": sim.time, "step": sim.step, "dim": sim.num.dim, "dx": sim.num.dx,
                 "h": sim.num.h, "kernel": self.kernel}
        position = P.x.copy()
        sim.domain.wrap(position)  # wrapping in the time loop is lazy (Simulation.wrap_lazily)
        cols = {"id": P.id, "position": position, "velocity": P.u, "pressure": pressure,
                "density": P.m * number_density, "kind": P.kind.astype(np.int8),
                "phase": P.phase.astype(np.int8)}
        write_snapshot(self.outdir / rel, sim.comm, attrs, cols)


class Checkpointing:
    """When to write checkpoints (every N steps, every M wall-clock minutes, on SIGTERM or
    SIGUSR1, at the end) and writing them."""

    SIGNALS = (signal.SIGTERM, signal.SIGUSR1)

    def __init__(self, outdir: Path, cfg: Config, comm: MPI.Comm) -> None:
        c = cfg["checkpoint"]
        self.directory = outdir / c["directory"]
        self.every_steps = c["interval_steps"]
        self.every_seconds = 60.0 * c["interval_minutes"]
        self.keep = c["keep"]
        self.case_toml = cfg.to_toml()
        self.comm = comm
        self.last_write = wallclock.perf_counter()
        self.signal_name: str | None = None
        self.written: list[Path] = []
        self._previous = {}
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame: Any) -> None:
        self.signal_name = signal.Signals(signum).name

    def restore_signals(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def local_flags(self) -> np.ndarray:
        """(a signal arrived here, the wall-clock interval is up here): reduced over ranks with
        the step's own checks (Simulation.advance), so every rank decides the same whichever
        received the signal, at no collective of its own."""
        wall_due = wallclock.perf_counter() - self.last_write >= self.every_seconds
        return np.array([self.signal_name is not None, wall_due], dtype=np.float64)

    def decide(self, step: int, flags: np.ndarray) -> tuple[bool, bool]:
        """(checkpoint now, stop after it) from the flags reduced over ranks."""
        by_steps = self.every_steps is not None and step % self.every_steps == 0
        return bool(flags[0] or flags[1] or by_steps), bool(flags[0])

    def write(self, sim: Simulation, out: Output, case: Case) -> Path:
        state = {"lists": sim.list_state(), "output": out.state(), "case": case.state()}
        attrs = {"step": sim.step, "time": sim.time, "dt": sim.num.dt,
                 "case_toml": self.case_toml, "dsph_version": __version__}
        path = write_checkpoint(self.directory, self.comm, sim.step, attrs, state,
                                sim.slabs.bounds, dict(sim.particles.arrays), self.keep)
        self.last_write = wallclock.perf_counter()
        self.written.append(path)
        log.info("step %d: checkpoint %s", sim.step, path)
        return path


def load_restart(comm: MPI.Comm, cfg: Config, path: Path) -> Checkpoint:
    """Read and verify a checkpoint and make sure it belongs to this case."""
    ckpt = read_checkpoint(resolve_restart_path(path), comm)
    diffs = restart_mismatches(cfg, str(ckpt.attrs.get("case_toml", "")))
    if diffs:
        shown = "; ".join(diffs[:3]) + (f"; and {len(diffs) - 3} more" if len(diffs) > 3
                                        else "")
        raise CheckpointError(f"{ckpt.path}: written by a different case ({shown}); restart "
                              f"with the case file it was written from")
    return ckpt


def write_run_record(outdir: Path, comm: MPI.Comm, cfg: Config, restart: Checkpoint | None,
                     argv: list[str], initial: InitialState | None = None) -> None:
    """OUT/run.json: what produced this output, to reproduce it (rank 0 writes)."""
    if comm.Get_rank() != 0:
        return
    import h5py
    import mpi4py
    import numba

    record = {
        "dsph_version": __version__,
        "git_commit": _git_commit(),
        "command_line": argv,
        "ranks": comm.Get_size(),
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "host": platform.node(),
        "restarted_from": None if restart is None else {
            "path": str(restart.path), "step": int(restart.attrs["step"]),
            "ranks": int(restart.attrs["nranks"])},
        "initial_state": None if initial is None else {
            "path": str(initial.checkpoint.path),
            "step": int(initial.checkpoint.attrs["step"]),
            "velocity_scale": initial.velocity_scale},
        "case": cfg.data,
        "case_source": cfg.source,
        "overrides": cfg.overrides,
        "libraries": {
            "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__,
            "mpi4py": mpi4py.__version__, "h5py": h5py.__version__,
            "hdf5": h5py.version.hdf5_version, "h5py_mpi": bool(h5py.get_config().mpi),
            "mpi": MPI.Get_library_version().strip().splitlines()[0],
        },
    }
    (outdir / "run.json").write_text(json.dumps(record, indent=2) + "\n")


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--", "."],
                           capture_output=True, text=True, timeout=10).stdout.strip()
    return out.stdout.strip() + ("-dirty" if dirty else "")


def prepare_outdir(comm: MPI.Comm, path: Path) -> None:
    err = None
    if comm.Get_rank() == 0:
        try:
            (path / "snapshots").mkdir(parents=True, exist_ok=True)
            probe = path / ".write_test"
            probe.write_text("")
            probe.unlink()
        except OSError as e:
            err = f"cannot write to output directory {path}: {e.strerror}; choose another " \
                  f"with --out or output.directory"
    err = comm.bcast(err)
    if err:
        raise OutputError(err)


def run(comm: MPI.Comm, cfg: Config, outdir: Path, limits: RunLimits,
        restart: Path | None = None, argv: list[str] | None = None,
        initial_state: Path | None = None, velocity_scale: float = 1.0) -> dict[str, Any]:
    """Run a case (or continue it from a checkpoint, or start it from another run's
    particles) to its end, to a stop signal, or to a failure; a checkpoint is written
    whenever it stops. Returns the case's summary."""
    if restart is not None and initial_state is not None:
        raise ConfigError("--restart and --initial-state exclude each other: continue a run "
                          "from its own checkpoint, or start a new one from another's")
    prepare_outdir(comm, outdir)
    ckpt = load_restart(comm, cfg, restart) if restart is not None else None
    initial = (load_initial_state(comm, cfg, initial_state, velocity_scale)
               if initial_state is not None else None)
    case, sim = setup(comm, cfg, ckpt, initial)
    write_run_record(outdir, comm, cfg, ckpt, argv if argv is not None else sys.argv,
                     initial)
    if sim.rank == 0:
        (outdir / "case.toml").write_text(cfg.to_toml())
    last = limits.last_step(sim.num.dt)
    n_total = sim.global_count()
    log.info("%s: %d particles on %d rank(s), dx = %.4g m, h = %.4g m, dt = %.4g s, "
             "%d steps to t = %.4g s%s", cfg.source, n_total, comm.Get_size(), sim.num.dx,
             sim.num.h, sim.num.dt, last, last * sim.num.dt,
             f", continuing from {ckpt.path} (step {sim.step})" if ckpt else
             f", starting from the particles of {initial.checkpoint.path} (velocities x "
             f"{initial.velocity_scale:.4g})" if initial else "")
    if sim.rank == 0:
        _warn_tensile(cfg, sim.num)
    out = Output(outdir, sim, case, cfg)
    if ckpt is not None:
        out.restore(ckpt.state["output"])
    else:
        out.due()
    checkpoints = Checkpointing(outdir, cfg, comm)
    try:
        stopped_by = _time_loop(sim, case, out, checkpoints, cfg, last, n_total)
    except SimulationError as err:
        if err.collective:
            path = out.failure_snapshot()
            if sim.rank == 0:
                log.error("%s; final diagnostic snapshot %s; last checkpoint %s", err, path,
                          checkpoints.written[-1] if checkpoints.written else "none")
        raise
    finally:
        checkpoints.restore_signals()
    checkpoints.write(sim, out, case)
    summary = case.finish(sim, outdir)
    summary.update(stopped_by)
    if sim.rank == 0:
        (outdir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        log.info("done: %d steps in %.1f s; %s", stopped_by["steps_this_run"],
                 stopped_by["wall_seconds"], json.dumps(
                     {k: v for k, v in summary.items() if isinstance(v, (int, float))}))
    return summary


def _warn_tensile(cfg: Config, num: Numerics) -> None:
    """The interfacial stress (3.61) is a tension of about sigma / (k h) along an interface;
    a background pressure p_0 below a few times that lets it pull the particles there into
    clumps (tensile instability), which drives spurious currents (measured, droplet R/dx = 16:
    p_0 = 2.1 sigma / (k h) gave max|u| ~ 0.02 m/s, 10.5 sigma / (k h) 7e-4 m/s)."""
    if num.tension is None:
        return
    stress = float(num.tension.max()) / num.cutoff
    if num.p0 < 4.0 * stress:
        need = 4.0 * stress / (num.p0 / cfg["sph"]["background_pressure"])
        log.warning("[sph] background_pressure: p_0 = %.3g Pa is below 4 sigma / (k h) = %.3g "
                    "Pa; interfaces may clump and drive spurious currents. Use "
                    "background_pressure >= %.2g", num.p0, 4.0 * stress, need)


def _time_loop(sim: Simulation, case: Case, out: Output, checkpoints: Checkpointing,
               cfg: Config, last: int, n_total: int) -> dict[str, Any]:
    progress_every = cfg["output"]["progress_interval"]
    start = wallclock.perf_counter()
    last_report = start
    on_step = getattr(case, "on_step", None)
    if on_step:
        on_step(sim)
    first_step = sim.step
    stop_reason = "end"
    while sim.step < last:
        flags = sim.advance(checkpoints.local_flags())
        if sim.step % 100 == 0 and sim.global_count() != n_total:
            raise SimulationError(f"step {sim.step}: the global particle count changed from "
                                  f"{n_total} to {sim.global_count()}")
        if on_step:
            on_step(sim)
        out.due(final=sim.step == last)
        if out.steady is not None and out.steady.steady and cfg["steady"]["stop"]:
            stop_reason = "steady"
            if sim.rank == 0:
                log.info("step %d: steady at t = %.5g s (kinetic energy changed by less than "
                         "%g over %g s)", sim.step, sim.time, cfg["steady"]["tolerance"],
                         cfg["steady"]["window"])
            out.snapshot()
            break
        write_now, stop = checkpoints.decide(sim.step, flags)
        if stop:
            stop_reason = f"signal {checkpoints.signal_name or 'on another rank'}"
            if sim.rank == 0:
                log.warning("step %d: stop requested (%s); writing a final checkpoint",
                            sim.step, stop_reason)
            break
        if write_now and sim.step < last:
            checkpoints.write(sim, out, case)
        now = wallclock.perf_counter()
        if now - last_report >= progress_every and sim.rank == 0:
            last_report = now
            rate = (sim.step - first_step) / (now - start)
            eta = (last - sim.step) / rate if rate > 0 else float("inf")
            log.info("step %d/%d  t = %.5g s  dt = %.3g s  ETA %s  (%.3g particle-steps/s)",
                     sim.step, last, sim.time, sim.num.dt, _hms(eta), rate * n_total)
    elapsed = wallclock.perf_counter() - start
    steps = sim.step - first_step
    return {"steps": sim.step, "steps_this_run": steps, "stopped_by": stop_reason,
            "steady_at": None if out.steady is None else out.steady.reached_at,
            "wall_seconds": elapsed,
            "particle_steps_per_second": steps * n_total / elapsed if elapsed > 0 else 0.0}


def completed(outdir: Path) -> bool:
    """Did the run in outdir end at steady state or at its end time (not by a signal or a
    failure)? Drivers that run many cases use it to skip finished ones and to continue the
    others from their checkpoints."""
    summary = Path(outdir) / "summary.json"
    if not (summary.exists() and (Path(outdir) / "validation.json").exists()):
        return False
    return json.loads(summary.read_text()).get("stopped_by") in ("steady", "end")


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = int(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"
