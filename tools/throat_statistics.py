"""Table 6.1 of the thesis (§6.2.2) measured on the drainage microstructures: pore-throat
sizes from the Delaunay triangulation of the fibre centres, fibre diameters, their Gaussian
fits (m_N, v_N, m_F, v_F) and the porosity, beside the thesis' values (k_I needs a flow run
and is not measured here).

    .venv/bin/python tools/throat_statistics.py                  # presets A, B, C
    .venv/bin/python tools/throat_statistics.py B                # one preset
    .venv/bin/python tools/throat_statistics.py C15              # a reduced sample
    .venv/bin/python tools/throat_statistics.py my_packing.npz   # a packing file
    .venv/bin/python tools/throat_statistics.py --write          # + the doc's table and PNG
    .venv/bin/python tools/throat_statistics.py --scan 30        # seeds 0..29 of each preset
                                                    # (with --write: into the doc)
    .venv/bin/python tools/throat_statistics.py --save out/      # the presets as .npz files

A packing file is what `dsph.geometry.packing.save_packing` writes (centres, diameters, box,
periodic; 2D or 3D). --write replaces the table between the markers in
docs/validation/drainage_microstructures.md and writes drainage_microstructures.png beside it
(fibre layout with the Delaunay edges that count as throats, throat histogram and fit,
diameter histogram and fit, as the thesis' Fig. 6.2). --scan reports, for every preset, how
many seeds put all five quantities within 10 % of the thesis and which do best (with
--write, into the doc's scan block).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from dsph.analysis.references import THESIS_TABLE_6_1
from dsph.analysis.throats import PackingStatistics, packing_statistics
from dsph.geometry.fibres import DRAINAGE, DRAINAGE_REDUCED, drainage_sample
from dsph.geometry.packing import GrainPacking, load_packing, save_packing

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs/validation/drainage_microstructures.md"
QUANTITIES = (("m_N", "m_N [mm]", 1e3), ("v_N", "v_N [mm]", 1e3), ("m_F", "m_F [mm]", 1e3),
              ("v_F", "v_F [mm]", 1e3), ("porosity", "porosity [%]", 1e2))
DIGITS = {"porosity": 2}  # the others 3
TOLERANCE = 0.10  # the acceptance: Table 6.1 within 10 %


def load_sample(name: str) -> GrainPacking:
    """A preset name (A, B, C, or a reduced sample: C30, C15) or the path of a packing file."""
    presets = {**DRAINAGE, **DRAINAGE_REDUCED}
    if name in presets:
        return drainage_sample(name)
    path = Path(name)
    if not path.exists():
        raise SystemExit(f"{name}: neither a preset ({', '.join(presets)}) nor a packing "
                         f"file; give one of the two")
    return load_packing(path)


def measure(name: str, packing: GrainPacking) -> PackingStatistics:
    try:
        return packing_statistics(packing)
    except ValueError as err:  # e.g. a histogram piled up at the gap, which no Gaussian fits
        raise SystemExit(f"{name}: {err}") from None


def value(stats: PackingStatistics, key: str) -> float:
    return stats.porosity if key == "porosity" else getattr(stats, key)


def deviations(name: str, stats: PackingStatistics) -> dict[str, float]:
    """Relative deviation from Table 6.1 of each quantity (presets only)."""
    ref = THESIS_TABLE_6_1[name]
    return {k: value(stats, k) / ref[k] - 1.0 for k, _, _ in QUANTITIES}


def table(samples: dict[str, PackingStatistics]) -> str:
    """Markdown: one row per quantity, for every sample measured | thesis | deviation."""
    head = ["quantity"]
    for name in samples:
        head += [f"{name} measured"] + ([f"{name} thesis", f"{name} dev."]
                                        if name in THESIS_TABLE_6_1 else [])
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, label, unit in QUANTITIES:
        cells = [label]
        for name, s in samples.items():
            n = DIGITS.get(key, 3)
            cells.append(f"{value(s, key) * unit:.{n}f}")
            if name in THESIS_TABLE_6_1:
                ref = THESIS_TABLE_6_1[name][key]
                cells += [f"{ref * unit:.{n}f}", f"{100 * (value(s, key) / ref - 1):+.1f} %"]
        rows.append("| " + " | ".join(cells) + " |")
    extra = [("fibre count", lambda n, s: s.count, lambda n: THESIS_TABLE_6_1[n]["count"]),
             ("throats (Delaunay edges)", lambda n, s: len(s.throats.sizes), None)]
    for label, measured, thesis in extra:
        cells = [label]
        for name, s in samples.items():
            cells.append(str(measured(name, s)))
            if name in THESIS_TABLE_6_1:
                cells += [str(thesis(name)) if thesis else "", ""]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def plot(samples: dict[str, tuple[GrainPacking, PackingStatistics]], path: Path) -> None:
    """Fig. 6.2 layout: per sample the fibres with their throat edges, the throat histogram
    and the diameter histogram, each with its Gaussian fit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection, LineCollection

    fig, axes = plt.subplots(len(samples), 3, figsize=(10, 2.9 * len(samples)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.3, 1, 1]})
    for row, (name, (p, s)) in zip(axes, samples.items(), strict=True):
        ax = row[0]
        c, d = p.centres[:, :2] * 1e3, p.diameters * 1e3
        for shift in images(p):  # fibres cut by a periodic boundary show on both sides
            ax.add_collection(EllipseCollection(d, d, 0, units="xy", offsets=c + shift,
                                                offset_transform=ax.transData,
                                                facecolors="0.3"))
        segs = c[s.throats.pairs]
        ax.add_collection(LineCollection(segs, colors="tab:red", linewidths=0.6))
        ax.set_xlim(0, p.box[0] * 1e3)
        ax.set_ylim(0, p.box[1] * 1e3)
        ax.set_aspect("equal")
        ax.set_title(f"{name}: fibres and throat edges", fontsize=9)
        ax.set_xlabel("X1 [mm]", fontsize=8)
        for ax, fit, label in ((row[1], s.throat_fit, "pore-throat size [mm]"),
                               (row[2], s.diameter_fit, "fibre diameter [mm]")):
            edges = fit.edges * 1e3
            ax.stairs(fit.counts, edges, fill=True, color="0.75")
            x = np.linspace(edges[0], edges[-1], 200)
            ax.plot(x, fit(x / 1e3), color="tab:red",
                    label=f"m = {fit.mean * 1e3:.3f}\nv = {fit.std * 1e3:.3f} mm")
            ax.set_xlabel(label, fontsize=8)
            ax.legend(fontsize=7, frameon=False)
        for ax in row:
            ax.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=72)
    plt.close(fig)
    # a palette of 64 colours keeps the figure small enough for the repository
    from PIL import Image

    Image.open(path).convert("RGB").quantize(64).save(path, optimize=True)


def images(p: GrainPacking) -> list[np.ndarray]:
    """In-plane shifts [mm] of the periodic images worth drawing (e1, e2 only)."""
    shifts = [np.zeros(2)]
    for a in range(2):
        if p.periodic[a]:
            step = np.eye(2)[a] * p.box[a] * 1e3
            shifts += [s + k * step for s in list(shifts) for k in (-1, 1)]
    return shifts


def write_doc(text: str, doc: Path, block: str = "table") -> None:
    """Replace the block (table or scan) between the doc's markers."""
    page = doc.read_text()
    begin, end = f"<!-- {block}:begin -->", f"<!-- {block}:end -->"
    if begin not in page or end not in page:
        raise SystemExit(f"{doc}: the markers {begin} and {end} are missing; put them where "
                         f"the table goes")
    page = re.sub(f"{begin}.*?{end}", lambda _: f"{begin}\n{text}\n{end}", page, flags=re.S)
    doc.write_text(page)


def scan(seeds: int) -> list[str]:
    """For every preset, the seeds 0..seeds-1 with its other settings: how many keep all five
    quantities within TOLERANCE, and the best few (largest deviation)."""
    lines = []
    for name in DRAINAGE:
        worst = []
        for seed in range(seeds):
            try:
                dev = deviations(name, packing_statistics(drainage_sample(name, seed=seed)))
                worst.append((max(abs(v) for v in dev.values()), seed))
            except ValueError:  # a histogram the Gaussian cannot fit counts as a miss
                worst.append((np.inf, seed))
        passed = sum(w < TOLERANCE for w, _ in worst)
        best = ", ".join(f"{s} ({100 * w:.1f} %)" for w, s in sorted(worst)[:5])
        lines.append(f"{name}: {passed}/{seeds} seeds within {100 * TOLERANCE:.0f} %; best "
                     f"(largest deviation): {best}; preset seed {DRAINAGE[name]['seed']}")
        print(lines[-1], flush=True)
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("samples", nargs="*", default=list(DRAINAGE),
                    help="preset names (A, B, C) or packing files (.npz)")
    ap.add_argument("--write", action="store_true",
                    help=f"write the table into {DOC.relative_to(ROOT)} and the PNG beside it")
    ap.add_argument("--doc", type=Path, default=DOC)
    ap.add_argument("--scan", type=int, metavar="N", help="scan seeds 0..N-1 of each preset")
    ap.add_argument("--save", type=Path, metavar="DIR", help="write the samples as .npz")
    args = ap.parse_args()
    if args.scan:
        lines = scan(args.scan)
        if args.write:
            command = f"tools/throat_statistics.py --scan {args.scan} --write"
            write_doc("\n".join([f"`{command}`:", "", *(f"- {x}" for x in lines)]), args.doc,
                      "scan")
        return 0
    packings = {Path(n).stem if n not in DRAINAGE else n: load_sample(n) for n in args.samples}
    stats = {n: measure(n, p) for n, p in packings.items()}
    text = table(stats)
    print(text)
    failed = [n for n, s in stats.items() if n in THESIS_TABLE_6_1
              and max(abs(v) for v in deviations(n, s).values()) >= TOLERANCE]
    for n, s in stats.items():
        t = s.throats
        print(f"{n}: {len(t.sizes)} throats, {t.crossing} edges across boundaries left out, "
              f"min throat {t.sizes.min() * 1e3:.3f} mm; P_C^ref / sigma_wn = 2 cos(30 deg) / "
              f"m_N = {s.reference_capillary_pressure(1.0, 30.0):.4g} 1/m")
    if args.save:
        args.save.mkdir(parents=True, exist_ok=True)
        for n, p in packings.items():
            save_packing(p, args.save / f"drainage_{n}.npz")
    if args.write:
        write_doc(text, args.doc)
        plot({n: (packings[n], stats[n]) for n in packings if packings[n].dim == 2},
             args.doc.with_suffix(".png"))
        print(f"wrote {args.doc} and {args.doc.with_suffix('.png')}")
    if failed:
        print(f"outside {100 * TOLERANCE:.0f} % of Table 6.1: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
