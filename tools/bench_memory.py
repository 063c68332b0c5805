"""Peak memory (VmHWM) of one in-process run of a bench case at a scaled size: what grows with
the particles is the difference between two sizes.

    .venv/bin/python tools/bench_memory.py 2d 1 && .venv/bin/python tools/bench_memory.py 2d 2

prints case, scale, particles and peak MiB. Scale multiplies the box's cells (periodic cases)
or the droplet's resolution along each axis, so 2 gives 4x the particles in 2D. Another
revision: run this file with PYTHONPATH and the working directory set to its worktree.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from mpi4py import MPI

from dsph.config import resolve
from dsph.run import setup

sys.path.insert(0, str(Path.cwd() / "tools"))
import bench  # noqa: E402  (the bench cases of the tree this runs in)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", choices=["2d", "3d", "2d-two-phase"])
    ap.add_argument("scale", type=float)
    ap.add_argument("--set", dest="settings", action="append", default=[],
                    metavar="SECTION.KEY=VALUE", help="e.g. time.integrator=kick_drift_kick")
    args = ap.parse_args()
    table = json.loads(json.dumps(bench.case_table(args.case)))
    for section in table.values():
        if "cells" in section:
            section["cells"] = [float(round(c * args.scale)) for c in section["cells"]]
    if "droplet" in table:
        table["droplet"]["resolution"] = int(round(table["droplet"]["resolution"] * args.scale))
    for setting in args.settings:
        key, value = setting.split("=", 1)
        section, name = key.split(".", 1)
        table.setdefault(section, {})[name] = value
    _, sim = setup(MPI.COMM_SELF, resolve(table))
    for _ in range(2 + (8 if args.case == "3d" else 12)):  # lists rebuilt on the way
        sim.advance()
    peak = int(re.search(r"VmHWM:\s+(\d+)", Path("/proc/self/status").read_text()).group(1))
    print(args.case, args.scale, sim.particles.n, round(peak / 1024, 1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
