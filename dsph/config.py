"""Case files: TOML -> a validated, fully resolved case description.

A case file has fixed sections (``case``, ``fluid``, ``non_wetting``, ``tension``,
``body_force``, ``sph``, ``time``, ``output``, ``parallel``, ...) and one section named after
its builder (``[poiseuille]``, ``[cavity]``, ...) whose keys the builder declares. Every key
has a type, a default and a rule; anything else (a misspelled key, a wrong type, an impossible
value) raises :class:`ConfigError` naming the key and what is allowed, before any particle
exists.
"""

from __future__ import annotations

import copy
import difflib
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(ValueError):
    """A case description that cannot be run. The message says which key and what to do."""


REQUIRED = object()


@dataclass(frozen=True)
class Key:
    """One case-file key: its type, default, rule, and the sentence that documents it."""

    kind: str  # "float", "int", "str", "bool", "floats" (list of numbers)
    default: Any
    doc: str
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], str | None] | None = None  # returns a complaint or None
    optional: bool = False  # default None allowed (key may stay unset)


def positive(v: Any) -> str | None:
    return None if v > 0 else "must be > 0"


def non_negative(v: Any) -> str | None:
    return None if v >= 0 else "must be >= 0"


def fraction(v: Any) -> str | None:
    return None if 0 < v < 1 else "must lie strictly between 0 and 1"


def unit_interval(v: Any) -> str | None:
    return None if 0 < v <= 1 else "must lie in (0, 1]"


BUILDERS = ("poiseuille", "cavity", "periodic_box", "sphere_packing", "fibres", "image",
            "plane_channel", "droplet", "layered_flow", "capillary_rise")

CORE_SCHEMA: dict[str, dict[str, Key]] = {
    "case": {
        "builder": Key("str", REQUIRED, "which geometry and initial state to build",
                       choices=BUILDERS),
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
        "colour_gradient": Key("str", "symmetric", "form of the phase-indicator gradient: "
                               "symmetric, (3.60) as printed, which also gives bulk "
                               "particles of the phase with C = 1 the discrete gradient of a "
                               "constant (nonzero on disordered particles); or difference, "
                               "which leaves that term out (zero away from the interfaces, "
                               "the same on a lattice)", choices=("symmetric", "difference")),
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
        "background_pressure": Key("float", 0.1, "p_0 as a fraction of max c^2 rho_0 (3.69)",
                                   check=non_negative),
        "transport_pressure": Key("float", 0.0, "p_b of the transport-velocity correction "
                                  "(Adami et al. 2013) as a fraction of max c^2 rho_0: "
                                  "particles move with u + du, which keeps their distribution "
                                  "regular in long runs; 0 = off (the thesis's scheme)",
                                  check=non_negative),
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

# Keys a restart may change: when and where to stop and write, not the physics. Everything
# else must match the case the checkpoint was written from.
RESTART_MUTABLE = {("time", "t_end"), ("time", "max_steps"), ("case", "name"),
                   ("parallel", "rebalance"), ("parallel", "imbalance_threshold"),
                   ("checks", "max_density_deviation"), ("steady", "window"),
                   ("steady", "tolerance"), ("steady", "stop")}
RESTART_MUTABLE_SECTIONS = {"output", "checkpoint"}
# a new run may start from another run's particles (--initial-state) with a different drive,
# time span and sound speed; the geometry, resolution, kernel and fluid must be the same
INITIAL_STATE_MUTABLE = {("sph", "density_variation"), ("sph", "reference_velocity"),
                         ("sph", "reference_length"), ("parallel", "skin")}
INITIAL_STATE_MUTABLE_SECTIONS = {"body_force", "time", "steady", "checks"}

BUILDER_SCHEMAS: dict[str, dict[str, Key]] = {}
# builder hooks that set keys which follow from others (e.g. viscosity from Reynolds number)
BUILDER_DERIVED: dict[str, tuple[tuple[str, str], Callable[[dict], None]]] = {}


def register_builder_schema(name: str, schema: dict[str, Key]) -> None:
    BUILDER_SCHEMAS[name] = schema


def register_derived_key(builder: str, section: str, key: str,
                         derive: Callable[[dict], None]) -> None:
    """`builder` computes [section] key itself; a case file must not set it."""
    BUILDER_DERIVED[builder] = ((section, key), derive)


@dataclass
class Config:
    """A resolved case: every section and key present, defaults filled in."""

    data: dict[str, dict[str, Any]]
    source: str = "<memory>"
    overrides: list[str] = field(default_factory=list)

    def __getitem__(self, section: str) -> dict[str, Any]:
        return self.data[section]

    @property
    def builder(self) -> str:
        return self.data["case"]["builder"]

    @property
    def dim(self) -> int:
        return self.data["case"]["dim"]

    def to_toml(self) -> str:
        return dump_toml(self.data)


def _where(source: str, section: str, key: str | None = None) -> str:
    return f"{source}: [{section}]" + (f" {key}" if key else "")


def _suggest(word: str, options: list[str]) -> str:
    close = difflib.get_close_matches(word, options, n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return f"{hint}allowed: {', '.join(sorted(options))}"


def _coerce(value: Any, key: Key, where: str) -> Any:
    if key.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
    elif key.kind == "int":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected a whole number, got {value!r}")
    elif key.kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        if key.choices and value not in key.choices:
            raise ConfigError(f"{where}: {value!r} is not allowed; "
                              f"{_suggest(value, list(key.choices))}")
    elif key.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
    elif key.kind == "floats":
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise ConfigError(f"{where}: expected a list of numbers like [0.1, 0.0], "
                              f"got {value!r}")
        value = [float(v) for v in value]
        if not all(math.isfinite(v) for v in value):
            raise ConfigError(f"{where}: entries must be finite, got {value!r}")
    if key.check is not None:
        complaint = key.check(value)
        if complaint:
            raise ConfigError(f"{where}: {complaint}, got {value!r}")
    return value


def _resolve_section(
    raw: Mapping[str, Any], schema: dict[str, Key], section: str, source: str
) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{_where(source, section)}: must be a table of keys")
    for name in raw:
        if name not in schema:
            raise ConfigError(
                f"{_where(source, section, name)}: unknown key; {_suggest(name, list(schema))}"
            )
    out: dict[str, Any] = {}
    for name, key in schema.items():
        where = _where(source, section, name)
        if name in raw:
            out[name] = _coerce(raw[name], key, where)
        elif key.default is REQUIRED:
            raise ConfigError(f"{where}: required key is missing ({key.doc})")
        else:
            out[name] = copy.deepcopy(key.default)
    return out


def parse_override(text: str) -> tuple[str, str, Any]:
    """``section.key=value`` with a TOML value; a bare word is taken as a string."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    lhs, rhs = text.split("=", 1)
    parts = lhs.strip().split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"--set {text!r}: the name must be section.key, e.g. time.t_end=5")
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return parts[0], parts[1], value


def resolve(raw: Mapping[str, Any], source: str = "<memory>",
            overrides: list[str] | None = None) -> Config:
    """Validate a raw mapping (as read from TOML) and fill in every default."""
    raw = copy.deepcopy(dict(raw))
    for text in overrides or []:
        section, key, value = parse_override(text)
        raw.setdefault(section, {})
        if not isinstance(raw[section], dict):
            raise ConfigError(f"--set {text!r}: [{section}] is not a table")
        raw[section][key] = value
    case = raw.get("case", {})
    builder = case.get("builder") if isinstance(case, Mapping) else None
    if builder is None:
        raise ConfigError(f"{_where(source, 'case', 'builder')}: required key is missing; "
                          f"allowed: {', '.join(BUILDERS)}")
    if builder not in BUILDERS:
        raise ConfigError(f"{_where(source, 'case', 'builder')}: {builder!r} is not allowed; "
                          f"{_suggest(str(builder), list(BUILDERS))}")
    _ensure_builders_loaded()
    schema = dict(CORE_SCHEMA)
    schema[builder] = BUILDER_SCHEMAS[builder]
    for section in raw:
        if section not in schema:
            raise ConfigError(f"{source}: unknown section [{section}]; "
                              f"{_suggest(section, list(schema))}")
    if builder in BUILDER_DERIVED:
        (dsec, dkey), _ = BUILDER_DERIVED[builder]
        if isinstance(raw.get(dsec), Mapping) and dkey in raw[dsec]:
            raise ConfigError(f"{_where(source, dsec, dkey)}: the {builder} builder derives "
                              f"this key itself; remove it (see the [{builder}] keys)")
    data = {name: _resolve_section(raw.get(name, {}), keys, name, source)
            for name, keys in schema.items()}
    if builder in BUILDER_DERIVED:
        BUILDER_DERIVED[builder][1](data)
    _check_cross_keys(data, source)
    return Config(data=data, source=source, overrides=list(overrides or []))


def _check_cross_keys(data: dict[str, dict[str, Any]], source: str) -> None:
    dim = data["case"]["dim"]
    acc = data["body_force"]["acceleration"]
    if acc is None:
        data["body_force"]["acceleration"] = [0.0] * dim
    elif len(acc) != dim:
        raise ConfigError(f"{_where(source, 'body_force', 'acceleration')}: needs {dim} "
                          f"entries for a {dim}D case, got {len(acc)}")
    if data["parallel"]["axis"] >= dim:
        raise ConfigError(f"{_where(source, 'parallel', 'axis')}: must be below dim = {dim}, "
                          f"got {data['parallel']['axis']}")
    _check_phases(data, source)
    if data["sph"]["h_over_dx"] is None:
        from dsph.physics.kernels import kernel_spec

        data["sph"]["h_over_dx"] = kernel_spec(data["sph"]["kernel"]).h_over_dx


def _check_phases(data: dict[str, dict[str, Any]], source: str) -> None:
    nw, ten = data["non_wetting"], data["tension"]
    if (nw["density"] is None) != (nw["viscosity"] is None):
        missing = "viscosity" if nw["viscosity"] is None else "density"
        raise ConfigError(f"{_where(source, 'non_wetting', missing)}: a non-wetting phase needs "
                          f"both density and viscosity; set it, or remove [non_wetting] for "
                          f"single-phase flow")
    two_phase = nw["density"] is not None
    if not two_phase:
        given = [k for k in ("wn", "ws") if ten[k] != 0.0] + [
            k for k in ("ns", "contact_angle") if ten[k] is not None]
        if given:
            raise ConfigError(f"{_where(source, 'tension', given[0])}: interfacial tensions "
                              f"need a second fluid; set [non_wetting] density and viscosity, "
                              f"or remove [tension]")
        return
    if ten["contact_angle"] is not None:
        ns = ten["ws"] + ten["wn"] * math.cos(math.radians(ten["contact_angle"]))
        if ten["ns"] is not None and not math.isclose(ten["ns"], max(ns, 0.0), rel_tol=1e-12,
                                                      abs_tol=1e-15 * ten["wn"]):
            raise ConfigError(f"{_where(source, 'tension', 'ns')}: give either ns or "
                              f"contact_angle, not both (Young's equation (2.86) links them: "
                              f"this contact angle means ns = {ns:g} N/m)")
        if ns < -1e-15 * max(ten["wn"], 1e-300):
            raise ConfigError(f"{_where(source, 'tension', 'contact_angle')}: "
                              f"{ten['contact_angle']:g} degrees with ws = {ten['ws']:g} N/m "
                              f"needs a negative sigma_ns ({ns:g} N/m); raise ws to at least "
                              f"{-ten['wn'] * math.cos(math.radians(ten['contact_angle'])):g}")
        ten["ns"] = max(ns, 0.0)  # cos(90 deg) is 6e-17, not 0
    elif ten["ns"] is None:
        ten["ns"] = 0.0


def load(path: str | Path, overrides: list[str] | None = None) -> Config:
    """Read and resolve a case file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: case file not found") from None
    except OSError as err:
        raise ConfigError(f"{path}: cannot read case file ({err.strerror})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    return resolve(raw, source=str(path), overrides=overrides)


def _ensure_builders_loaded() -> None:
    import dsph.cases  # noqa: F401  (registers builder schemas)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def dump_toml(data: Mapping[str, Mapping[str, Any]]) -> str:
    """Write a two-level mapping as TOML; unset optional keys appear as comments."""
    lines: list[str] = []
    for section, keys in data.items():
        lines.append(f"[{section}]")
        for name, value in keys.items():
            if value is None:
                lines.append(f"# {name} = (unset)")
            else:
                lines.append(f"{name} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


def _with_current_defaults(table: dict[str, Any]) -> dict[str, Any]:
    """A case as written by an older dsph, with the keys added since at their defaults (which
    reproduce the old behaviour), so that a new key alone does not block a restart."""
    try:
        return tomllib.loads(resolve(table, source="checkpoint").to_toml())
    except ConfigError:
        return table


def restart_mismatches(current: Config, written_toml: str, *, initial_state: bool = False
                       ) -> list[str]:
    """Keys whose value differs between this case and the one a checkpoint was written from,
    as '[section] key: checkpoint <a>, case <b>', ignoring the keys a restart may change (with
    initial_state: also those a new run started from another run's particles may change)."""
    then = _with_current_defaults(tomllib.loads(written_toml))
    now = tomllib.loads(current.to_toml())
    free_sections = RESTART_MUTABLE_SECTIONS | (INITIAL_STATE_MUTABLE_SECTIONS if initial_state
                                                else set())
    free_keys = RESTART_MUTABLE | (INITIAL_STATE_MUTABLE if initial_state else set())
    out = []
    for section in sorted(set(then) | set(now)):
        if section in free_sections:
            continue
        a, b = then.get(section, {}), now.get(section, {})
        for key in sorted(set(a) | set(b)):
            if (section, key) in free_keys:
                continue
            if a.get(key) != b.get(key):
                out.append(f"[{section}] {key}: checkpoint {a.get(key, '(unset)')!r}, "
                           f"case {b.get(key, '(unset)')!r}")
    return out
