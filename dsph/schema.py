"""The vocabulary of case files: :class:`Key` (type, default, rule, doc string), the checks,
:class:`ConfigError` and the sections every case has (:data:`CORE_SCHEMA`).

A leaf: it imports nothing of dsph. Builders (``dsph.cases``) declare their own section with
these keys; ``dsph.config`` resolves a case file against both; ``dsph.schema_doc`` writes
docs/cases.md from the doc strings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


class ConfigError(ValueError):
    """A case description that cannot be run. The message says which key and what to do."""


class _Required:
    """The default of a key a case file must set."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Key:
    """One case-file key: its type, default, rule, and the sentence that documents it."""

    kind: str  # "float", "int", "str", "bool", "floats" (list of numbers),
    # "rows" (list of equal-length lists of numbers)
    default: Any
    doc: str
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], str | None] | None = None  # returns a complaint or None
    optional: bool = False  # default None allowed (key may stay unset)


# checks: each returns a complaint ("must be > 0") or None
def positive(v: Any) -> str | None:
    return None if v > 0 else "must be > 0"


def at_least(least: float) -> Callable[[Any], str | None]:
    """The check "must be >= least"."""
    def check(v: Any) -> str | None:
        return None if v >= least else f"must be >= {least:g}"
    return check


def non_negative(v: Any) -> str | None:
    return None if v >= 0 else "must be >= 0"


def fraction(v: Any) -> str | None:
    return None if 0 < v < 1 else "must lie strictly between 0 and 1"


def unit_interval(v: Any) -> str | None:
    return None if 0 < v <= 1 else "must lie in (0, 1]"


def non_negative_entries(v: list[float]) -> str | None:
    return None if all(x >= 0 for x in v) else "entries must be >= 0"


@dataclass(frozen=True)
class Derived:
    """A key of another section that a builder computes from its own keys (a case file must
    not set it): `value(data)` on the resolved sections, documented by `doc`."""

    doc: str
    value: Callable[[dict[str, dict[str, Any]]], Any]


# The sections every builder has. [non_wetting] and [tension] (OPTIONAL_SECTIONS) are read only
# by the builders that declare them in Case.SECTIONS; the others keep them at their defaults
# (one fluid, no tension) and refuse them in a case file.
CORE_SCHEMA: dict[str, dict[str, Key]] = {
    "case": {
        "builder": Key("str", REQUIRED, "which geometry and initial state to build: one of "
                       "the builders below"),
        "name": Key("str", "", "free text naming the run (written to outputs)"),
        "dim": Key("int", 2, "spatial dimension", check=lambda v: None if v in (2, 3)
                   else "must be 2 or 3"),
    },
    "fluid": {
        "density": Key("float", 1.0, "rest density rho_0 [kg/m^3]", check=positive),
        "viscosity": Key("float", 0.01, "dynamic viscosity mu [Pa s]", check=positive),
    },
    "non_wetting": {
        "density": Key("float", None, "rest density of the non-wetting phase n [kg/m^3]; set "
                       "it (and viscosity) for two-phase flow, where [fluid] is the wetting "
                       "phase w", optional=True, check=positive),
        "viscosity": Key("float", None, "dynamic viscosity of the non-wetting phase [Pa s]",
                         optional=True, check=positive),
    },
    "tension": {
        "wn": Key("float", 0.0, "interfacial tension sigma_wn between the fluids [N/m]",
                  check=non_negative),
        "ws": Key("float", 0.0, "interfacial tension sigma_ws, wetting fluid - solid [N/m]",
                  check=non_negative),
        "ns": Key("float", None, "interfacial tension sigma_ns, non-wetting fluid - solid "
                  "[N/m]; default 0, or from contact_angle", optional=True,
                  check=non_negative),
        "contact_angle": Key("float", None, "static contact angle theta [degrees], measured "
                             "in the wetting phase; sets sigma_ns = sigma_ws + sigma_wn "
                             "cos(theta) by Young's equation (2.86)", optional=True,
                             check=lambda v: None if 0 <= v <= 180
                             else "must lie in [0, 180] degrees"),
        "colour_gradient": Key("str", None, "form of the phase-indicator gradient: "
                               "symmetric, (3.60) as printed, which also gives bulk "
                               "particles of the phase with C = 1 the discrete gradient of a "
                               "constant (nonzero on disordered particles and where walls "
                               "cut the support); or difference, which leaves that term out "
                               "(zero away from the interfaces, the same on a lattice); "
                               "default symmetric with wetting = interface_stresses, "
                               "difference with ghost_colour", optional=True,
                               choices=("symmetric", "difference")),
        "wetting": Key("str", "interface_stresses", "how the solid sets the contact angle: "
                       "interface_stresses, the thesis' w/s and n/s interfacial stresses "
                       "(3.61) on fluid and wall ghosts; or ghost_colour, the w/n interface "
                       "continued into the wall ghosts at Young's angle (2.86) "
                       "(dsph/physics/wetting.py; not yet within 2 degrees of Young's at "
                       "every angle: docs/limitations.md)", choices=("interface_stresses",
                                                              "ghost_colour")),
    },
    "body_force": {
        "acceleration": Key("floats", None, "body acceleration b [m/s^2], one entry per "
                            "axis; default zero", optional=True),
    },
    "sph": {
        "kernel": Key("str", "quintic", "smoothing kernel (§3.3)",
                      choices=("quintic", "wendland_c4")),
        "h_over_dx": Key("float", None, "smoothing length h / dx_0; default 1.45 (quintic) "
                         "or 1.7 (wendland_c4)", optional=True, check=positive),
        "density_variation": Key("float", 0.01, "target relative density fluctuation "
                                 "Delta rho in the sound speed (3.68)", check=fraction),
        "pressure_density_variation": Key("float", 0.05, "relative density change allowed "
                                          "for the pressure difference a case expects beyond "
                                          "(3.68)'s scales (drainage: the viscous drop across "
                                          "the sample); the thesis keeps density fluctuations "
                                          "of two-phase runs below 5 % (§2.3)",
                                          check=fraction),
        "scheme": Key("str", "thesis", "how the particles move and what the momentum balance "
                      "holds: thesis (§3.5: particles move with u) or transport (Adami et al. "
                      "2013: particles move with u + du, du from the background pressure p_b "
                      "of transport_pressure, and the momentum balance holds the extra stress "
                      "rho u (u~ - u)); docs/integrators.md",
                      choices=("thesis", "transport")),
        "background_pressure": Key("float", None, "p_0 as a fraction of max c^2 rho_0 (3.69); "
                                   "default 0.1 (scheme thesis); 0 with scheme transport, "
                                   "which refuses any other value (its background pressure "
                                   "is transport_pressure, in the particles' motion only)",
                                   optional=True, check=non_negative),
        "transport_pressure": Key("float", None, "p_b of the transport velocity (Adami et al. "
                                  "2013) as a fraction of max c^2 rho_0: particles move with "
                                  "u + du, which keeps their distribution regular; default 0 "
                                  "(scheme thesis: off; > 0 moves the particles so without "
                                  "the extra stress) or 5 (transport)",
                                  optional=True, check=non_negative),
        "reference_velocity": Key("float", None, "U_ref in (3.68); default from the builder",
                                  optional=True, check=positive),
        "reference_length": Key("float", None, "L_ref in (3.68); default from the builder",
                                optional=True, check=positive),
    },
    "time": {
        "t_end": Key("float", REQUIRED, "simulated end time [s]", check=positive),
        "max_steps": Key("int", None, "stop after this many steps (counted from step 0)",
                         optional=True, check=positive),
        "dt": Key("float", None, "fixed time step [s]; default: the stability bound (3.67). "
                  "A larger value than (3.67) allows is refused", optional=True,
                  check=positive),
        "integrator": Key("str", "predictor_corrector", "time integrator: "
                          "predictor_corrector, the thesis' (3.64)-(3.66), two force "
                          "evaluations per step; or kick_drift_kick, velocity Verlet (Adami "
                          "et al. 2013), one evaluation per step",
                          choices=("predictor_corrector", "kick_drift_kick")),
    },
    "output": {
        "directory": Key("str", "out", "output directory (created)"),
        "snapshot_interval": Key("float", None, "simulated time between HDF5 snapshots [s]; "
                                 "default: one at the start and one at the end only",
                                 optional=True, check=positive),
        "diagnostics_interval": Key("float", None, "simulated time between rows of "
                                    "diagnostics.csv [s]; default t_end / 200",
                                    optional=True, check=positive),
        "progress_interval": Key("float", 10.0, "wall-clock seconds between progress lines",
                                 check=positive),
    },
    "parallel": {
        "axis": Key("int", 0, "axis along which the domain is cut into slabs",
                    check=lambda v: None if v in (0, 1, 2) else "must be 0, 1 or 2"),
        "skin": Key("float", 0.25, "halo skin, fraction of the kernel support k h, that "
                    "particles may move within one step", check=unit_interval),
        "rebalance": Key("bool", True, "move slab boundaries when the work per rank becomes "
                         "uneven"),
        "imbalance_threshold": Key("float", 1.1, "rebalance when max / mean of the work per "
                                   "rank (neighbour pairs) exceeds this",
                                   check=lambda v: None if v > 1 else "must be > 1"),
    },
    "checkpoint": {
        "directory": Key("str", "checkpoints", "where checkpoints go, relative to the output "
                         "directory"),
        "interval_steps": Key("int", None, "steps between checkpoints; default: none by "
                              "step count", optional=True, check=positive),
        "interval_minutes": Key("float", 30.0, "wall-clock minutes between checkpoints",
                                check=positive),
        "keep": Key("int", 3, "how many of the newest checkpoints to keep", check=positive),
    },
    "steady": {
        "window": Key("float", None, "steady-state detection: simulated time W over which the "
                      "kinetic energy E may change by at most `tolerance` relative to E; "
                      "default: no detection", optional=True, check=positive),
        "tolerance": Key("float", 1e-4, "largest |E(t) - E(t - W)| / E(t) of a steady flow",
                         check=positive),
        "stop": Key("bool", True, "end the run when the flow is steady"),
    },
    "checks": {
        "max_density_deviation": Key("float", 0.1, "stop when |rho / rho_0 - 1| of any fluid "
                                     "particle exceeds this (WCSPH aims at 0.01)",
                                     check=positive),
    },
}

# sections only some builders read (Case.SECTIONS), with what a builder without them is
OPTIONAL_SECTIONS: dict[str, str] = {"non_wetting": "single-phase", "tension": "single-phase"}
