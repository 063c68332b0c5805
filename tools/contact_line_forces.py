"""Where the interfacial forces (3.60)-(3.63) act at a contact line: a probe of the model on
a fixed square lattice, no time stepping.

    .venv/bin/python tools/contact_line_forces.py [--kernel quintic] [--out FILE.md]

A wall of ghost particles fills x < 0 of a lattice; in the fluid a straight w/n interface
meets the wall at the geometric angle theta (through w, w below). Two questions:

1. How much of a wall interface's pull reaches the fluid? With sigma_ns alone and the w/n
   interface normal to the wall, the n/s interface ends at the contact line and pulls it
   along the wall with sigma_ns (per unit length). The force sums over a window around the
   contact line are split into the fluid's share and the ghosts' share; the ghosts do not
   move, so their share is lost to the contact line.
2. Along the wall, which fluid columns are pulled which way at Young's balance
   (sigma_ns - sigma_ws = sigma_wn cos theta, the interface at that same theta)? Young's
   equation asks for zero in total; the table gives the tangential force summed per lattice
   column (1 = next to the wall) within the window, in units of sigma_wn.

3. The same with ghost-colour wetting (`[tension] wetting = "ghost_colour"`,
   dsph/physics/wetting.py): the w/n interface alone, continued into the ghosts at Young's
   angle; and the whole window's pull when the interface stands 10 degrees off it.

Straight interfaces at theta != 90 degrees are lattice staircases, so sums at those angles
carry a few 0.01 sigma of noise from where the staircase meets the window's edge.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from dsph.analysis.lattice_probe import Lattice
from dsph.physics import surface_stress as ss
from dsph.physics.kernels import kernel_spec

DX = 1e-5
W, N, S = 0, 1, 2
WALL_X = -20.0 * DX  # between two lattice columns
SIDE = 90  # lattice particles per side


def forces(kernel: str, theta: float, sigma_wn: float, sigma_ns: float, sigma_ws: float
           ) -> tuple[Lattice, np.ndarray, np.ndarray]:
    """Lattice, phases of its `inner` particles and their interfacial forces (3.62), reduced
    (3.63) at the fluid."""
    lat = Lattice(kernel, SIDE, DX)
    phase = lat.contact_line(WALL_X, theta, S)
    sigma = ss.tension_matrix(2, {(W, N): sigma_wn, (N, S): sigma_ns, (W, S): sigma_ws})
    grad_mid, force = lat.interfaces(phase, sigma)
    row = {int(i): k for k, i in enumerate(lat.mid)}
    grad = np.ascontiguousarray(grad_mid[[row[int(i)] for i in lat.inner]])
    ss.reduce_at_solid(force, grad, phase[lat.inner], S)
    return lat, phase[lat.inner], force


def ghost_colour_forces(kernel: str, phi: float, theta: float
                        ) -> tuple[Lattice, np.ndarray, np.ndarray]:
    """Lattice, phases of its `inner` particles and their interfacial forces with the ghosts
    coloured at Young's angle theta, the interface at phi, reduced (3.63) at the fluid."""
    lat = Lattice(kernel, SIDE, DX)
    phase = lat.contact_line(WALL_X, phi, S)
    _, force = lat.ghost_colour_interfaces(phase, 1.0, math.radians(theta))
    inner = phase[lat.inner]
    wall_normal = np.zeros((lat.inner.size, 3, 2))
    wall_normal[:, S, 0] = np.where(lat.x[lat.inner, 0] - WALL_X < lat.cut, -1.0, 0.0)
    ss.reduce_at_solid(force, wall_normal, inner, S)
    return lat, inner, force


def in_window(lat: Lattice, radius: float) -> np.ndarray:
    x = lat.x[lat.inner]
    return np.hypot(x[:, 0] - WALL_X, x[:, 1]) < radius


def wall_pull_split(kernel: str, windows: tuple[float, ...] = (4.0, 6.0)) -> list[dict]:
    lat, phase, f = forces(kernel, 90.0, 0.0, 1.0, 0.0)
    rows = []
    for k in windows:
        sel = in_window(lat, k * lat.cut)
        fluid = float(f[sel & (phase != S), 1].sum())
        ghosts = float(f[sel & (phase == S), 1].sum())
        rows.append({"window": k, "fluid": fluid, "ghosts": ghosts})
    return rows


def column_sums(kernel: str, theta: float, columns: int = 6, window: float = 5.0
                ) -> tuple[list[float], float]:
    lat, phase, f = forces(kernel, theta, 1.0, math.cos(math.radians(theta)), 0.0)
    x = lat.x[lat.inner]
    sel = in_window(lat, window * lat.cut) & (phase != S)
    col = np.floor((x[:, 0] - WALL_X) / DX).astype(int)
    sums = [float(f[sel & (col == c), 1].sum()) for c in range(columns)]
    return sums, float(f[sel, 1].sum())


def ghost_colour_column_sums(kernel: str, theta: float, columns: int = 6, window: float = 5.0
                             ) -> tuple[list[float], float, float, float]:
    """Per-column sums at Young's angle, their total, and the window's total pull with the
    interface at theta - 10 and theta + 10 degrees."""
    lat, phase, f = ghost_colour_forces(kernel, theta, theta)
    x = lat.x[lat.inner]
    sel = in_window(lat, window * lat.cut) & (phase != S)
    col = np.floor((x[:, 0] - WALL_X) / DX).astype(int)
    sums = [float(f[sel & (col == c), 1].sum()) for c in range(columns)]
    off = []
    for phi in (theta - 10.0, theta + 10.0):
        lat, phase, f = ghost_colour_forces(kernel, phi, theta)
        off.append(float(f[in_window(lat, window * lat.cut) & (phase != S), 1].sum()))
    return sums, float(sum(sums)), off[0], off[1]


def report(kernel: str) -> str:
    spec = kernel_spec(kernel)
    lines = [f"Kernel {kernel}, lattice {SIDE} x {SIDE}, k h = "
             f"{spec.support * spec.h_over_dx:.2f} dx.",
             "", "1. The n/s interface's pull on the contact line (sigma_ns = 1, all else 0):", "",
             "| window radius | on the fluid | on the ghosts | sum |", "|---|---|---|---|"]
    for r in wall_pull_split(kernel):
        lines.append(f"| {r['window']:g} k h | {r['fluid']:+.3f} | {r['ghosts']:+.3f} | "
                     f"{r['fluid'] + r['ghosts']:+.3f} |")
    lines += ["", "2. Tangential force per fluid column at Young's balance (units sigma_wn; + "
              "pulls towards n, up the wall), window 5 k h:", "",
              "| theta | col 1 | col 2 | col 3 | col 4 | col 5 | col 6 | all fluid |",
              "|---|---|---|---|---|---|---|---|"]
    for theta in (15.0, 30.0, 45.0, 60.0, 75.0):
        sums, total = column_sums(kernel, theta)
        lines.append(f"| {theta:g} | " + " | ".join(f"{s:+.3f}" for s in sums)
                     + f" | {total:+.3f} |")
    lines += ["", "3. Ghost-colour wetting: tangential force per fluid column at Young's angle "
              "(units sigma_wn, window 5 k h), and the whole window's pull with the interface "
              "10 degrees below / above Young's angle:", "",
              "| theta | col 1 | col 2 | col 3 | col 4 | col 5 | col 6 | cols 1-6 | "
              "window at theta - 10 | window at theta + 10 |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for theta in (15.0, 30.0, 45.0, 60.0, 90.0, 120.0, 150.0):
        sums, total, below, above = ghost_colour_column_sums(kernel, theta)
        lines.append(f"| {theta:g} | " + " | ".join(f"{s:+.3f}" for s in sums)
                     + f" | {total:+.3f} | {below:+.3f} | {above:+.3f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kernel", default="quintic", choices=("quintic", "wendland_c4"))
    ap.add_argument("--out", type=Path, help="also write the tables to this file")
    args = ap.parse_args()
    text = report(args.kernel)
    print(text)
    if args.out:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
