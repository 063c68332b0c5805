"""``dsph run CASE.toml``, ``dsph check CASE.toml`` and ``dsph plot OUT``; works under
``mpiexec -n N``.

Exit status (also in ``dsph --help``): 0 done, or stopped by a signal with a checkpoint
written; 2 bad input (case file, option, checkpoint, output directory, a case too big for the
memory); 3 the simulation stopped (NaN, density bound, ...); 4 the output could not be
written mid-run or the machine ran out of memory; 130 a second Ctrl-C (aborted, nothing
written).
"""

from __future__ import annotations

import argparse
import atexit
import gc
import logging
import sys
import time as wallclock
from pathlib import Path

from dsph import __version__

EXIT_DONE, EXIT_BAD_INPUT, EXIT_SIMULATION, EXIT_RESOURCES, EXIT_ABORTED = 0, 2, 3, 4, 130

EXIT_TEXT = """exit status: 0 done (t_end, steady state or --max-steps) or stopped by a signal
(SIGINT/Ctrl-C, SIGTERM, SIGUSR1) after writing a checkpoint; 2 bad input (case file, option,
checkpoint, output directory, a case that cannot fit the memory); 3 the simulation stopped
(NaN/Inf, density bound, particle too fast); 4 writing the output failed mid-run (disk full,
read-only directory) or the machine ran out of memory; 130 aborted by a second Ctrl-C"""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dsph", description="MPI-parallel SPH for pore-scale flow",
                                epilog=EXIT_TEXT)
    p.add_argument("--version", action="version", version=f"dsph {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for name, text in (("run", "run a case"),
                       ("check", "validate a case and print it fully resolved, with its "
                                 "particles, steps, memory and time, without running")):
        s = sub.add_parser(name, help=text, epilog=EXIT_TEXT)
        s.add_argument("case", help="case file (TOML)")
        s.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a case-file key (repeatable)")
        s.add_argument("--max-steps", type=int, help="stop after this many steps")
        s.add_argument("--t-end", type=float, help="stop at this simulated time [s]")
        if name == "check":
            s.add_argument("--ranks", type=int, default=None,
                           help="ranks to estimate memory and time for (default: this run's)")
        if name == "run":
            s.add_argument("--out", help="output directory (overrides output.directory)")
            s.add_argument("--overwrite", action="store_true",
                           help="replace the run an output directory holds (its snapshots, "
                                "checkpoints, diagnostics and records are removed first)")
            s.add_argument("--restart", metavar="CHECKPOINT",
                           help="continue from OUT/checkpoints/ckpt_<step>.h5 (or the newest "
                                "checkpoint of the run owning a directory); --max-steps and "
                                "--t-end still count from step 0")
            s.add_argument("--initial-state", metavar="CHECKPOINT",
                           help="start a new run (time 0) from the particles of another run's "
                                "checkpoint of the same geometry, e.g. the previous point of "
                                "a sweep over body forces")
            s.add_argument("--velocity-scale", type=float, default=1.0, metavar="S",
                           help="with --initial-state: multiply the fluid velocities by S")
    s = sub.add_parser("plot", help="draw OUT's diagnostics, last snapshot and (porous cases) "
                                    "permeability to PNG files in OUT", epilog=EXIT_TEXT)
    s.add_argument("out", help="output directory of a run")
    return p


def _setup_logging(rank: int) -> None:
    logging.basicConfig(
        level=logging.INFO if rank == 0 else logging.WARNING,
        format=f"[dsph rank {rank}] %(levelname)s %(message)s", stream=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    started = wallclock.perf_counter()
    # at exit, Python's last garbage collection would walk every object numba, h5py and
    # matplotlib made, to free memory the OS takes back anyway: exempt them
    atexit.unregister(gc.freeze)
    atexit.register(gc.freeze)
    args = _parser().parse_args(argv)
    if args.command == "plot":
        return _plot(args.out)
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    _setup_logging(rank)
    from dsph.config import ConfigError
    from dsph.io.checkpoint import CheckpointError
    from dsph.parallel.decomposition import DecompositionError
    from dsph.run import OutputError, OutputIOError, ResourceError
    from dsph.run.loop import hms
    from dsph.solver import SimulationError

    def say(prefix: str, err: object, everywhere: bool = False) -> None:
        if rank == 0 or everywhere:
            print(f"dsph: {prefix}{err}", file=sys.stderr)

    try:
        summary = _command(comm, args, argv)
        if args.command == "run" and rank == 0:
            logging.getLogger("dsph").info(
                "finished (%s) in %s wall time, set-up and compile included",
                summary["stopped_by"], hms(wallclock.perf_counter() - started))
        return EXIT_DONE
    except (ConfigError, DecompositionError, OutputError, CheckpointError,
            ResourceError) as err:
        say("error: ", err)
        return EXIT_BAD_INPUT
    except SimulationError as err:
        say("simulation stopped: ", err, everywhere=not err.collective)
        if comm.Get_size() > 1 and not err.collective:
            comm.Abort(EXIT_SIMULATION)  # the other ranks do not know; they would wait forever
        return EXIT_SIMULATION
    except (OutputIOError, MemoryError) as err:
        if isinstance(err, MemoryError):
            err = (f"out of memory (rank {rank}); lower the resolution or run on more nodes; "
                   "checkpoints written before are intact")
        say("stopped: ", err, everywhere=True)
        if comm.Get_size() > 1:
            comm.Abort(EXIT_RESOURCES)  # one rank failing leaves the others in a collective
        return EXIT_RESOURCES
    except KeyboardInterrupt:
        say("interrupted before the time loop started; nothing to checkpoint", "")
        return EXIT_ABORTED


def _command(comm, args, argv: list[str] | None) -> dict | None:
    from dsph.config import ConfigError
    from dsph.run import RunLimits, run

    overrides = list(args.set)
    if args.max_steps is not None and args.max_steps < 0:
        raise ConfigError(f"--max-steps: must be >= 0, got {args.max_steps}")
    if args.t_end is not None:
        if not args.t_end > 0:
            raise ConfigError(f"--t-end: must be > 0, got {args.t_end}")
        overrides.append(f"time.t_end={args.t_end!r}")
    cfg = _load(args.case, overrides)
    max_steps = args.max_steps if args.max_steps is not None else cfg["time"]["max_steps"]
    limits = RunLimits(cfg["time"]["t_end"], max_steps)
    if args.command == "check":
        _check(comm, cfg, limits, args.ranks)
        return None
    if args.out is not None and not args.out.strip():
        raise ConfigError("--out: empty; give an output directory")
    outdir = Path(args.out or cfg["output"]["directory"])
    restart = Path(args.restart) if args.restart else None
    if args.velocity_scale != 1.0 and not args.initial_state:
        raise ConfigError("--velocity-scale needs --initial-state")
    initial = Path(args.initial_state) if args.initial_state else None
    return run(comm, cfg, outdir, limits, restart=restart,
               argv=["dsph"] + list(argv if argv is not None else sys.argv[1:]),
               initial_state=initial, velocity_scale=args.velocity_scale,
               overwrite=args.overwrite)


def _load(path: str, overrides: list[str]):
    from dsph.config import ConfigError, load

    try:
        return load(path, overrides)
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{err.object[err.start]:02x} at "
                          f"offset {err.start}); save the case file as UTF-8") from None


def _check(comm, cfg, limits, ranks: int | None) -> None:
    from dsph.cases import make_case
    from dsph.config import ConfigError
    from dsph.run import derived_numbers, estimate_cost

    if ranks is not None and ranks < 1:
        raise ConfigError(f"--ranks: must be >= 1, got {ranks}")
    case = make_case(cfg)
    derived = derived_numbers(cfg, case)
    if comm.Get_rank() != 0:
        return
    print(cfg.to_toml())
    print("# derived")
    for k, v in derived.items():
        print(f"# derived {k} = {v:.6g}")
    cost = estimate_cost(cfg, case, limits.last_step(derived["dt"]), ranks or comm.Get_size())
    print("# cost")
    for line in cost.lines():
        print(f"# {line}")


def _plot(out: str) -> int:
    from dsph.io.plots import PlotError, plot_run

    try:
        for path in plot_run(Path(out)):
            print(path)
    except PlotError as err:
        print(f"dsph: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_DONE


if __name__ == "__main__":
    sys.exit(main())
