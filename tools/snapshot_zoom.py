"""A window of one snapshot at particle scale: each particle coloured by its phase (left) and
by its speed (right), to see what a picture on a grid hides (a meniscus' particles, mixing
of the phases, a jet through a throat).

    .venv/bin/python tools/snapshot_zoom.py OUT/snapshots/snap_00071514.h5 \
        --centre 4.8e-3 4.0e-3 --half 1.0e-3 0.6e-3 --out zoom.png

2D snapshots, or a slab |x3 - centre| < dx / 2 of a 3D one (with a third --centre value).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dsph.io.snapshots import read_snapshot

PHASE_COLOURS = ("tab:blue", "tab:red", "0.55")  # w, n, solid


def window(x: np.ndarray, centre: np.ndarray, half: np.ndarray, dx: float) -> np.ndarray:
    """Particles inside the box centre +- half (in 3D also within dx / 2 of centre's x3)."""
    inside = np.all(np.abs(x[:, :2] - centre[:2]) <= half, axis=1)
    if x.shape[1] == 3:
        if len(centre) < 3:
            raise SystemExit("a 3D snapshot: give --centre x1 x2 x3 (the slice's x3)")
        inside &= np.abs(x[:, 2] - centre[2]) <= 0.5 * dx
    return inside


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("snapshot", type=Path)
    ap.add_argument("--centre", type=float, nargs="+", required=True, help="x1 x2 [x3] [m]")
    ap.add_argument("--half", type=float, nargs=2, required=True, help="half widths [m]")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--dpi", type=int, default=100)
    args = ap.parse_args()
    snap = read_snapshot(args.snapshot)
    x, phase, speed = snap["position"], snap["phase"], np.linalg.norm(snap["velocity"], axis=1)
    dx = float(snap["attrs"]["dx"])
    on = window(x, np.asarray(args.centre), np.asarray(args.half), dx)
    if not on.any():
        raise SystemExit(f"{args.snapshot}: no particle in the window; check --centre/--half")
    fluid = on & (snap["kind"] == 0)
    from dsph.io.validation import pyplot

    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    size = 4.0 * (1.2e-3 / max(args.half)) ** 2 * (dx / 4e-5) ** 2
    for p, colour in enumerate(PHASE_COLOURS):
        sel = on & (phase == p)
        left.scatter(1e3 * x[sel, 0], 1e3 * x[sel, 1], s=size, c=colour, lw=0)
    dots = right.scatter(1e3 * x[fluid, 0], 1e3 * x[fluid, 1], s=size, c=speed[fluid], lw=0)
    fig.colorbar(dots, ax=right, label="|u| [m/s]")
    for ax, title in ((left, "w blue, n red, solid grey"), (right, "fluid speed")):
        ax.set_aspect("equal")
        ax.set_xlabel("x1 [mm]")
        ax.set_ylabel("x2 [mm]")
        ax.set_title(f"{title}; t = {float(snap['attrs']['time']):.4g} s", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out, dpi=args.dpi)
    print(f"{args.out}: {int(on.sum())} particles, max fluid speed {speed[fluid].max():.3g} m/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
