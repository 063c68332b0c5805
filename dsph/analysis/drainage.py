"""What a drainage run's outputs give after the run (§6.3.3): its saturation profiles over
time and the width L_C(t) of the capillary dispersion zone,

    L_C(t) = X_u(t) - X_l(t),

X_l the end of the run of slices from the inlet at which S_w,dX1(X1, t) has come down to the
residual profile at breakthrough S^B_w,dX1(X1) (within `tolerance`), X_u the start of the run
of slices up to the outlet at which it is still 1 (within `tolerance`): the two points where
the sigmoidal profile meets its asymptotes. The thesis writes it as the difference of argmin
(S - S^B) and argmax (S - 1); on the discrete, noisy profiles of slices L_W / 20 wide the
asymptotes are reached only within a tolerance, which is stated with every result. Counting
only the runs that touch the inlet and the outlet keeps a saturated slice trapped upstream
from being taken for the upper asymptote, and the saturated slices downstream of a run
stopped before breakthrough for the lower one. Its time average is taken over
0.3 < S_w(t) < 0.7, while the zone lies wholly inside the sample.

Also the composition of the reservoir-disconnected wetting phase (Fig. 6.17): the shares
S^F / S_w,D, S^C / S_w,D, S^P / S_w,D of films, caps and pendular clusters (6.6), (6.7), from
a snapshot's cluster totals.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class Profiles:
    """Saturation profiles of one run: times [s], steps, slice centres [m], S_w per slice."""

    time: np.ndarray
    step: np.ndarray
    centres: np.ndarray
    saturation: np.ndarray  # (snapshots, slices)


def read_profiles(outdir: Path) -> Profiles:
    """The saturation rows of every profiles/profiles_<step>.csv, in step order."""
    files = sorted(Path(outdir, "profiles").glob("profiles_*.csv"))
    if not files:
        raise FileNotFoundError(f"{outdir}/profiles holds no profiles_<step>.csv: is it the "
                                f"output directory of a drainage run?")
    times, steps, rows = [], [], []
    centres = None
    for f in files:
        head = f.open().readline()
        times.append(float(head.split("=")[1].split()[0]))
        steps.append(int(f.stem.split("_")[1]))
        data = np.genfromtxt(f, delimiter=",", skip_header=1, names=True, dtype=None,
                             encoding="utf-8")
        sat = data[data["profile"] == "saturation"]
        centres = 0.5 * (sat["x1_lo"] + sat["x1_hi"])
        rows.append(sat["S_w"].astype(float))
    return Profiles(np.array(times), np.array(steps), centres, np.array(rows))


def dispersion_width(profile: np.ndarray, residual: np.ndarray, centres: np.ndarray,
                     tolerance: float) -> float:
    """L_C of one profile (module docstring); NaN where the profile does not reach both
    asymptotes with the zone between them (the zone is not wholly inside the sample)."""
    at_residual = profile - residual <= tolerance
    saturated = profile >= 1.0 - tolerance
    lower = _leading_run(at_residual)
    upper = saturated.size - _leading_run(saturated[::-1])
    if lower == 0 or upper == saturated.size or upper < lower:
        return math.nan
    return float(centres[upper] - centres[lower - 1])


def _leading_run(flags: np.ndarray) -> int:
    """How many of the first entries of `flags` are all true."""
    false = np.flatnonzero(~flags)
    return int(false[0]) if false.size else int(flags.size)


def dispersion_widths(profiles: Profiles, tolerance: float = 0.05) -> np.ndarray:
    """L_C(t) at every snapshot, against the last profile as the residual one (the snapshot
    at breakthrough); NaN at that last one, which has no zone of its own against itself."""
    residual = profiles.saturation[-1]
    widths = [dispersion_width(p, residual, profiles.centres, tolerance)
              for p in profiles.saturation[:-1]]
    return np.array(widths + [math.nan])


def mean_dispersion_width(profiles: Profiles, sample_saturation: np.ndarray,
                          tolerance: float = 0.05, window: tuple[float, float] = (0.3, 0.7)
                          ) -> float:
    """The time average of L_C(t) over the snapshots with window[0] < S_w < window[1]
    (sample_saturation: S_w of the sample at each snapshot)."""
    widths = dispersion_widths(profiles, tolerance)
    inside = (sample_saturation > window[0]) & (sample_saturation < window[1])
    inside &= np.isfinite(widths)
    if not inside.any():
        return math.nan
    return float(np.mean(widths[inside]))


COMPOSITION_CLASSES = ("film", "cap", "pendular", "unresolved", "spanning")


def disconnected_composition(totals: dict[str, float]) -> dict[str, float]:
    """S_w,D and each class' share of it (Fig. 6.17) from a snapshot's cluster totals
    (`clusters/totals_*.json`); the shares are NaN when nothing is disconnected."""
    disconnected = float(totals["saturation_w_disconnected"])
    out = {"S_w_D": disconnected}
    for name in COMPOSITION_CLASSES:
        share = float(totals[f"saturation_{name}"]) / disconnected if disconnected > 0 else math.nan
        out[f"share_{name}"] = share
    return out


def last_cluster_totals(outdir: Path) -> dict[str, float]:
    """The cluster totals of a run's last snapshot (at breakthrough when it broke through)."""
    files = sorted((outdir / "clusters").glob("totals_*.json"))
    if not files:
        raise FileNotFoundError(f"{outdir / 'clusters'}: no totals_*.json; the run wrote no "
                                "snapshot with the cluster analysis")
    return json.loads(files[-1].read_text())["totals"]
