"""``dsph plot OUT``: a quick look at a run without ParaView. Draws OUT/diagnostics.png (the
time series of diagnostics.csv: kinetic energy, max speed, density error and the case's own
columns), OUT/snapshot.png (the last snapshot's particles coloured by phase for two-phase
runs or by speed otherwise, the solid grey; a slice through the middle in 3D) and, for porous
cases, OUT/permeability.png (permeability against time, with validation.json's exact value
when the case has one). Serial; matplotlib (Agg) is imported only here."""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np

from dsph.io.diagnostics import Diagnostics, read_diagnostics
from dsph.io.validation import pyplot
from dsph.kinds import FLUID

FIRST_COLUMNS = ("kinetic_energy", "max_speed", "max_density_error")
NOT_PLOTTED = ("step", "time", "dt")
SOLID_GREY = "0.6"


class PlotError(RuntimeError):
    """The directory holds nothing to plot; the message says what is missing."""


def plot_run(outdir: Path) -> list[Path]:
    """Draw the PNGs of one run's output directory; returns their paths."""
    outdir = Path(outdir)
    if not (outdir / "diagnostics.csv").exists():
        raise PlotError(f"{outdir}: no diagnostics.csv; give the output directory of a run "
                        f"(--out of dsph run)")
    diag = read_diagnostics(outdir)
    if not len(diag):
        raise PlotError(f"{outdir}/diagnostics.csv has no rows yet")
    plt = pyplot()
    written = []
    for name, fig in _figures(outdir, diag):
        path = outdir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def _figures(outdir: Path, diag: Diagnostics):
    yield "diagnostics.png", draw_diagnostics(diag)
    snaps = sorted((outdir / "snapshots").glob("snap_*.h5"))
    if snaps:
        yield "snapshot.png", draw_snapshot(snaps[-1])
    if "permeability" in diag:
        yield "permeability.png", draw_permeability(diag, _reference(outdir))


def plotted_columns(diag: Diagnostics) -> list[str]:
    """The columns drawn, in panel order: the common ones first, then the case's."""
    first = [c for c in FIRST_COLUMNS if c in diag]
    rest = [c for c in diag.names if c not in NOT_PLOTTED and c not in first]
    return first + rest


def draw_diagnostics(diag: Diagnostics):
    plt = pyplot()
    columns = plotted_columns(diag)
    ncols = min(3, max(1, len(columns)))
    nrows = max(1, math.ceil(len(columns) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 2.6 * nrows), squeeze=False)
    for ax, name in zip(axes.flat, columns, strict=False):
        ax.plot(diag["time"], diag[name], "-", lw=1)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.tick_params(labelsize=7)
        positive = diag[name][np.isfinite(diag[name])]
        if name in FIRST_COLUMNS[:2] and positive.size and positive.min() > 0 \
                and positive.max() > 100 * positive.min():
            ax.set_yscale("log")
    for ax in list(axes.flat)[len(columns):]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig


def draw_snapshot(path: Path):
    """Particles of a snapshot in the x-y plane (3D: those within one dx of the middle z)."""
    plt = pyplot()
    with h5py.File(path, "r") as f:
        x = f["position"][...]
        u = f["velocity"][...]
        kind = f["kind"][...]
        phase = f["phase"][...]
        fluids = int(f.attrs.get("fluid_phases", 1))
        solid_phase = int(f.attrs.get("solid_phase", fluids))
        dx = float(f.attrs["dx"])
        t = float(f.attrs["time"])
    if x.shape[1] == 3:
        mid = 0.5 * (x[:, 2].min() + x[:, 2].max())
        keep = np.abs(x[:, 2] - mid) <= dx
        x, u, kind, phase = x[keep], u[keep], kind[keep], phase[keep]
    solid = (phase == solid_phase) | (kind != FLUID)
    span = np.ptp(x[:, :2], axis=0) if len(x) else np.ones(2)
    aspect = float(span[1] / span[0]) if span[0] > 0 else 1.0
    width = 6.0
    fig, ax = plt.subplots(figsize=(width, max(2.0, min(10.0, width * aspect)) + 0.6))
    dot = max(0.05, min(4.0, (72 * width / max(1.0, span[0] / dx)) ** 2 * 0.6))
    ax.scatter(x[solid, 0], x[solid, 1], s=dot, c=SOLID_GREY, marker="s", linewidths=0,
               label="solid")
    f = ~solid
    if fluids > 1:
        for k, colour in zip(range(fluids), ("tab:blue", "tab:red"), strict=False):
            sel = f & (phase == k)
            ax.scatter(x[sel, 0], x[sel, 1], s=dot, c=colour, marker="s", linewidths=0,
                       label=f"phase {k}")
        ax.legend(fontsize=7, loc="upper right", markerscale=max(1.0, 4 / math.sqrt(dot)))
    else:
        speed = np.linalg.norm(u[f], axis=1)
        sc = ax.scatter(x[f, 0], x[f, 1], s=dot, c=speed, cmap="viridis", marker="s",
                        linewidths=0)
        fig.colorbar(sc, ax=ax, label="|u| [m/s]")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{path.name}, t = {t:.4g} s", fontsize=9)
    fig.tight_layout()
    return fig


def draw_permeability(diag: Diagnostics, reference: float | None):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(diag["time"], diag["permeability"], "-", label="SPH")
    if reference is not None:
        ax.axhline(reference, color="k", ls="--", lw=0.8, label="exact")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("permeability [m^2]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _reference(outdir: Path) -> float | None:
    try:
        value = json.loads((outdir / "validation.json").read_text()).get("permeability_exact")
    except (OSError, ValueError):
        return None
    return float(value) if isinstance(value, (int, float)) else None
