"""Case files: TOML -> a validated, fully resolved case description.

A case file has the sections of :data:`dsph.schema.CORE_SCHEMA` (``case``, ``fluid``,
``body_force``, ``sph``, ``time``, ``output``, ``parallel``, ...), the optional ones its builder
declares (``non_wetting`` and ``tension`` for two-phase builders) and one section named after
its builder (``[poiseuille]``, ``[cavity]``, ...) whose keys the builder class declares
(``Case.SCHEMA``). Every key has a type, a default and a rule; anything else (a misspelled key,
a wrong type, an impossible value, a section the builder does not read) raises
:class:`ConfigError` naming the key and what is allowed, before any particle exists.

Imports point one way: ``dsph.schema`` (leaf) <- ``dsph.cases`` (the builders and their
registry ``BUILDERS``) <- this module. No builder imports this module.
"""

from __future__ import annotations

import copy
import difflib
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from dsph.cases import BUILDERS
from dsph.physics.kernels import kernel_spec
from dsph.schema import CORE_SCHEMA, OPTIONAL_SECTIONS, REQUIRED, ConfigError, Key

__all__ = ["Config", "ConfigError", "load", "parse_override", "resolve", "restart_mismatches",
           "dump_toml", "tomllib"]

# Keys a restart may change: when and where to stop and write, not the physics. Everything
# else must match the case the checkpoint was written from.
RESTART_MUTABLE = {("time", "t_end"), ("time", "max_steps"), ("case", "name"),
                   ("parallel", "rebalance"), ("parallel", "imbalance_threshold"),
                   ("checks", "max_density_deviation"), ("steady", "window"),
                   ("steady", "tolerance"), ("steady", "stop")}
RESTART_MUTABLE_SECTIONS = {"output", "checkpoint"}
# a new run may start from another run's particles (--initial-state) with a different drive,
# time span and sound speed; the geometry, resolution, kernel and fluid must be the same
INITIAL_STATE_MUTABLE = {("sph", "density_variation"), ("sph", "pressure_density_variation"),
                         ("sph", "reference_velocity"),
                         ("sph", "reference_length"), ("parallel", "skin")}
INITIAL_STATE_MUTABLE_SECTIONS = {"body_force", "time", "steady", "checks"}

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
        """The resolved case as TOML: every section the builder reads, every key but those
        the builder derives (a case file must not set them; loading recomputes them)."""
        used = _sections_read_by(self.builder)
        return dump_toml(_without_derived(
            {name: keys for name, keys in self.data.items() if name in used}, self.builder))


def _without_derived(table: dict[str, Any], builder: str) -> dict[str, Any]:
    """The table without the keys the builder derives (older dsph wrote them)."""
    derived = BUILDERS[builder].DERIVED if builder in BUILDERS else {}
    return {name: {k: v for k, v in keys.items() if (name, k) not in derived}
            if isinstance(keys, dict) else keys for name, keys in table.items()}


def _sections_read_by(builder: str) -> list[str]:
    """The sections a case of this builder may have, in file order."""
    optional = BUILDERS[builder].SECTIONS
    return [name for name in CORE_SCHEMA
            if name not in OPTIONAL_SECTIONS or name in optional] + [builder]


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
    elif key.kind == "rows":
        value = _rows(value, where)
    if key.check is not None:
        complaint = key.check(value)
        if complaint:
            raise ConfigError(f"{where}: {complaint}, got {value!r}")
    return value


def _rows(value: Any, where: str) -> list[list[float]]:
    """A list of equal-length lists of finite numbers, like [[0.1, 0.2, 0.05], ...]."""
    ok = isinstance(value, list) and all(
        isinstance(r, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                    for v in r) for r in value)
    if not ok or len({len(r) for r in value}) > 1:
        raise ConfigError(f"{where}: expected a list of rows of numbers of one length, like "
                          f"[[0.1, 0.2, 0.05], [0.3, 0.1, 0.04]], got {value!r}")
    rows = [[float(v) for v in r] for r in value]
    if not all(math.isfinite(v) for r in rows for v in r):
        raise ConfigError(f"{where}: entries must be finite, got {value!r}")
    return rows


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
    if not isinstance(builder, str) or builder not in BUILDERS:
        raise ConfigError(f"{_where(source, 'case', 'builder')}: {builder!r} is not allowed; "
                          f"{_suggest(str(builder), list(BUILDERS))}")
    case_class = BUILDERS[builder]
    _check_sections(raw, builder, source)
    for (dsec, dkey) in case_class.DERIVED:
        if isinstance(raw.get(dsec), Mapping) and dkey in raw[dsec]:
            raise ConfigError(f"{_where(source, dsec, dkey)}: the {builder} builder derives "
                              f"this key itself; remove it (see the [{builder}] keys)")
    schema = {**CORE_SCHEMA, builder: case_class.SCHEMA}
    # every section is resolved, also those the builder does not read: their defaults (one
    # fluid, no tension) are what the solver sees
    data = {name: _resolve_section(raw.get(name, {}), keys, name, source)
            for name, keys in schema.items()}
    for (dsec, dkey), derived in case_class.DERIVED.items():
        data[dsec][dkey] = derived.value(data)
    _check_cross_keys(data, source)
    return Config(data=data, source=source, overrides=list(overrides or []))


def _check_sections(raw: Mapping[str, Any], builder: str, source: str) -> None:
    """Every section of the file is one the builder reads."""
    allowed = _sections_read_by(builder)
    for section, table in raw.items():
        if section in allowed:
            continue
        if section in OPTIONAL_SECTIONS:
            # keys at their defaults describe what the builder runs with anyway (one fluid, no
            # tension); older dsph wrote them so into every case.toml, which must still load
            keys = CORE_SCHEMA[section]
            if isinstance(table, Mapping):
                used = [name for name, value in table.items()
                        if name not in keys or value != keys[name].default]
            else:
                used = [None]
            if used:
                raise ConfigError(f"{_where(source, section, used[0])}: the {builder} builder "
                                  f"is {OPTIONAL_SECTIONS[section]}; remove the [{section}] "
                                  f"section")
            continue
        if section in BUILDERS:
            raise ConfigError(f"{source}: [{section}] holds the keys of the {section} builder, "
                              f"but [case] builder = {builder!r}; rename it [{builder}] or "
                              f"remove it")
        raise ConfigError(f"{source}: unknown section [{section}]; "
                          f"{_suggest(section, allowed)}")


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
    _check_scheme(data["sph"], source, two_phase=data["non_wetting"]["density"] is not None)
    spec = kernel_spec(data["sph"]["kernel"])
    if data["sph"]["h_over_dx"] is None:
        data["sph"]["h_over_dx"] = spec.h_over_dx
    elif data["sph"]["h_over_dx"] * spec.support <= 1.0:
        h = data["sph"]["h_over_dx"]
        raise ConfigError(f"{_where(source, 'sph', 'h_over_dx')}: {h:g} makes the support of the "
                          f"{data['sph']['kernel']} kernel k h = {spec.support * h:g} dx, which "
                          f"reaches no neighbour at dx; use more than {1 / spec.support:g} "
                          f"(default {spec.h_over_dx:g})")


# the defaults of [sph] that depend on the scheme: (background_pressure, transport_pressure)
SCHEME_PRESSURES = {"thesis": (0.1, 0.0), "transport": (0.0, 5.0)}


def _check_scheme(sph: dict[str, Any], source: str, two_phase: bool) -> None:
    p0, p_b = SCHEME_PRESSURES[sph["scheme"]]
    if sph["background_pressure"] is None:
        sph["background_pressure"] = p0
    elif sph["scheme"] == "transport" and sph["background_pressure"] != 0.0 and not two_phase:
        # a constant pressure in (3.55) pushes on every disordered pair: it dissipates
        # (docs/validation/taylor_green.md) and adds drag growing with Re (porous_media.md);
        # interfaces need one against their tension (docs/two_phase.md)
        raise ConfigError(f"{_where(source, 'sph', 'background_pressure')}: "
                          f"{sph['background_pressure']:g} puts a background pressure into the "
                          f"momentum balance, which the transport scheme keeps out of it; remove "
                          f"the key (its background is [sph] transport_pressure; two-phase runs "
                          f"may keep one), or use scheme = \"thesis\"")
    if sph["transport_pressure"] is None:
        sph["transport_pressure"] = p_b
    elif sph["scheme"] == "transport" and sph["transport_pressure"] == 0.0:
        raise ConfigError(f"{_where(source, 'sph', 'transport_pressure')}: 0 leaves the "
                          f"transport scheme without its transport velocity; set it above 0 "
                          f"(default {p_b:g}), or use scheme = \"thesis\"")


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
    if ten["colour_gradient"] is None:
        ten["colour_gradient"] = ("difference" if ten["wetting"] == "ghost_colour"
                                  else "symmetric")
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


def _without_default_sections(table: dict[str, Any]) -> dict[str, Any]:
    """An older dsph wrote [non_wetting] and [tension] at their defaults for every builder;
    such a section says nothing and is left out (also when the case no longer resolves). One
    that sets a value is kept, so that a run that had a second fluid is not taken for a
    single-phase one."""
    case = table.get("case")
    builder = case.get("builder") if isinstance(case, Mapping) else None
    if builder not in BUILDERS:
        return table
    out = dict(table)
    for section in OPTIONAL_SECTIONS:
        keys = CORE_SCHEMA[section]
        given = out.get(section)
        if section in BUILDERS[builder].SECTIONS or not isinstance(given, Mapping):
            continue
        if all(name in keys and value == keys[name].default for name, value in given.items()):
            del out[section]
    return out


def _with_current_defaults(table: dict[str, Any]) -> dict[str, Any]:
    """A case as written by an older dsph, with the keys added since at their defaults (which
    reproduce the old behaviour), so that a new key alone does not block a restart."""
    table = _without_default_sections(table)
    builder = table.get("case", {}).get("builder") if isinstance(table.get("case"), dict) else None
    if isinstance(builder, str):
        table = _without_derived(table, builder)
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
