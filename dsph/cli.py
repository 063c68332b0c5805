"""``dsph run CASE.toml`` and ``dsph check CASE.toml``; works under ``mpiexec -n N``."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from dsph import __version__


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dsph", description="MPI-parallel SPH for pore-scale flow")
    p.add_argument("--version", action="version", version=f"dsph {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for name, text in (("run", "run a case"), ("check", "validate a case and print it "
                                                         "fully resolved, without running")):
        s = sub.add_parser(name, help=text)
        s.add_argument("case", help="case file (TOML)")
        s.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a case-file key (repeatable)")
        if name == "run":
            s.add_argument("--out", help="output directory (overrides output.directory)")
            s.add_argument("--max-steps", type=int, help="stop after this many steps")
            s.add_argument("--t-end", type=float, help="stop at this simulated time [s]")
            s.add_argument("--restart", metavar="CHECKPOINT",
                           help="continue from OUT/checkpoints/ckpt_<step>.h5 (or the newest "
                                "checkpoint in a directory); --max-steps and --t-end still "
                                "count from step 0")
            s.add_argument("--initial-state", metavar="CHECKPOINT",
                           help="start a new run (time 0) from the particles of another run's "
                                "checkpoint of the same geometry, e.g. the previous point of "
                                "a sweep over body forces")
            s.add_argument("--velocity-scale", type=float, default=1.0, metavar="S",
                           help="with --initial-state: multiply the fluid velocities by S")
    return p


def _setup_logging(rank: int) -> None:
    logging.basicConfig(
        level=logging.INFO if rank == 0 else logging.WARNING,
        format=f"[dsph rank {rank}] %(levelname)s %(message)s", stream=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    _setup_logging(rank)
    from dsph.config import ConfigError, load
    from dsph.io.checkpoint import CheckpointError
    from dsph.parallel.decomposition import DecompositionError
    from dsph.run import OutputError, RunLimits, derived_numbers, run
    from dsph.solver import SimulationError

    try:
        overrides = list(args.set)
        if getattr(args, "max_steps", None) is not None:
            if args.max_steps < 0:
                raise ConfigError(f"--max-steps: must be >= 0, got {args.max_steps}")
        if getattr(args, "t_end", None) is not None:
            if not args.t_end > 0:
                raise ConfigError(f"--t-end: must be > 0, got {args.t_end}")
            overrides.append(f"time.t_end={args.t_end!r}")
        cfg = load(args.case, overrides)
        if args.command == "check":
            from dsph.cases import make_case

            derived = derived_numbers(cfg, make_case(cfg))
            if rank == 0:
                print(cfg.to_toml())
                print("# derived")
                for k, v in derived.items():
                    print(f"# derived {k} = {v:.6g}")
            return 0
        outdir = Path(args.out or cfg["output"]["directory"])
        max_steps = args.max_steps if args.max_steps is not None else cfg["time"]["max_steps"]
        restart = Path(args.restart) if args.restart else None
        if args.velocity_scale != 1.0 and not args.initial_state:
            raise ConfigError("--velocity-scale needs --initial-state")
        initial = Path(args.initial_state) if args.initial_state else None
        run(comm, cfg, outdir, RunLimits(cfg["time"]["t_end"], max_steps), restart=restart,
            argv=["dsph"] + list(argv if argv is not None else sys.argv[1:]),
            initial_state=initial, velocity_scale=args.velocity_scale)
        return 0
    except (ConfigError, DecompositionError, OutputError, CheckpointError) as err:
        if rank == 0:
            print(f"dsph: error: {err}", file=sys.stderr)
        return 2
    except SimulationError as err:
        if rank == 0 or not err.collective:
            print(f"dsph: simulation stopped: {err}", file=sys.stderr)
        if comm.Get_size() > 1 and not err.collective:
            comm.Abort(3)  # the other ranks do not know; they would wait forever
        return 3


if __name__ == "__main__":
    sys.exit(main())
