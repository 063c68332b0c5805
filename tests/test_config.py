"""Case-file validation: every bad input stops before step 0 with a message naming the key."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from dsph.cases import BUILDERS, make_case
from dsph.config import ConfigError, dump_toml, load, parse_override, resolve, restart_mismatches
from dsph.schema import CORE_SCHEMA, OPTIONAL_SECTIONS

ROOT = Path(__file__).resolve().parents[1]
POIS = ROOT / "runs" / "poiseuille.toml"


def base():
    return {"case": {"builder": "poiseuille"}, "time": {"t_end": 1.0},
            "body_force": {"acceleration": [0.1, 0.0]}}


def bad(raw, match, overrides=None):
    with pytest.raises(ConfigError, match=match):
        resolve(raw, source="case.toml", overrides=overrides)


def test_defaults_are_filled_and_kernel_sets_h():
    cfg = resolve(base())
    assert cfg["sph"]["kernel"] == "quintic"
    assert cfg["sph"]["h_over_dx"] == 1.45
    assert cfg["poiseuille"]["resolution"] == 20
    cfg = resolve(base(), overrides=["sph.kernel=wendland_c4"])
    assert cfg["sph"]["h_over_dx"] == 1.7


def test_the_scheme_sets_pressure_defaults_and_refuses_transport_without_p_b_or_with_p0():
    thesis = resolve(base())["sph"]
    assert (thesis["scheme"], thesis["background_pressure"], thesis["transport_pressure"]) == (
        "thesis", 0.1, 0.0)
    transport = resolve(base(), overrides=['sph.scheme="transport"'])["sph"]
    assert (transport["background_pressure"], transport["transport_pressure"]) == (0.0, 5.0)
    chosen = resolve(base(), overrides=['sph.scheme="transport"', "sph.transport_pressure=2.0",
                                        "sph.background_pressure=0.0"])["sph"]
    assert (chosen["background_pressure"], chosen["transport_pressure"]) == (0.0, 2.0)
    bad(base(), r"\[sph\] transport_pressure: 0 leaves the transport scheme without",
        overrides=['sph.scheme="transport"', "sph.transport_pressure=0.0"])
    bad(base(), r"\[sph\] background_pressure: 0.01 puts a background pressure into the "
        r"momentum balance, which the transport scheme keeps out",
        overrides=['sph.scheme="transport"', "sph.background_pressure=0.01"])
    bad(base(), "scheme", overrides=['sph.scheme="adami"'])
    # interfaces need a background pressure against their tension: two-phase runs may keep one
    two = resolve(tomllib.loads((ROOT / "runs/droplet.toml").read_text()),
                  overrides=['sph.scheme="transport"', "sph.background_pressure=0.5"])["sph"]
    assert (two["background_pressure"], two["transport_pressure"]) == (0.5, 5.0)


def test_misspelled_key_names_key_and_suggests():
    raw = base()
    raw["fluid"] = {"viscocity": 0.1}
    bad(raw, r"\[fluid\] viscocity: unknown key; did you mean 'viscosity'\?")


def test_unknown_section():
    raw = base()
    raw["fluids"] = {}
    bad(raw, r"unknown section \[fluids\]; did you mean 'fluid'\?")


def test_wrong_type():
    raw = base()
    raw["fluid"] = {"density": "heavy"}
    bad(raw, r"\[fluid\] density: expected a number, got 'heavy'")


def test_impossible_value():
    raw = base()
    raw["fluid"] = {"viscosity": -1.0}
    bad(raw, r"\[fluid\] viscosity: must be > 0, got -1.0")


def test_bad_choice():
    raw = base()
    raw["sph"] = {"kernel": "quintik"}
    bad(raw, r"\[sph\] kernel: 'quintik' is not allowed; did you mean 'quintic'\?")


def test_missing_required_key():
    raw = base()
    del raw["time"]
    bad(raw, r"\[time\] t_end: required key is missing")


def test_unknown_builder():
    bad({"case": {"builder": "poiseuile"}}, r"\[case\] builder: 'poiseuile' is not allowed; "
        r"did you mean 'poiseuille'\?")


def test_vector_length_must_match_dimension():
    raw = base()
    raw["body_force"] = {"acceleration": [0.1, 0.0, 0.0]}
    bad(raw, r"\[body_force\] acceleration: needs 2 entries for a 2D case, got 3")


def test_slab_axis_beyond_dimension():
    raw = base()
    raw["parallel"] = {"axis": 2}
    bad(raw, r"\[parallel\] axis: must be below dim = 2")


def test_builder_keys_are_checked():
    raw = base()
    raw["poiseuille"] = {"resolution": 2}
    bad(raw, r"\[poiseuille\] resolution: must be >= 4, got 2")


def test_cavity_viscosity_is_derived_and_cannot_be_set():
    cfg = resolve({"case": {"builder": "cavity"}, "time": {"t_end": 1.0},
                   "cavity": {"reynolds": 400.0}})
    assert cfg["fluid"]["viscosity"] == pytest.approx(1.0 / 400.0)
    bad({"case": {"builder": "cavity"}, "time": {"t_end": 1.0},
         "fluid": {"viscosity": 0.01}}, r"\[fluid\] viscosity: the cavity builder derives")


def test_overrides():
    assert parse_override("time.t_end=5") == ("time", "t_end", 5)
    assert parse_override("sph.kernel=wendland_c4") == ("sph", "kernel", "wendland_c4")
    assert parse_override("body_force.acceleration=[1, 2]") == (
        "body_force", "acceleration", [1, 2])
    bad(base(), r"--set 'nonsense': expected section.key=value", overrides=["nonsense"])
    bad(base(), r"must be section.key", overrides=["t_end=3"])
    bad(base(), r"\[time\] t_ed: unknown key; did you mean 't_end'\?",
        overrides=["time.t_ed=3"])


def test_load_errors(tmp_path):
    with pytest.raises(ConfigError, match="case file not found"):
        load(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[case\nbuilder = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load(broken)


# run-control keys a case file may repeat at their default because they are the point of
# the case; everywhere else a default is left to docs/cases.md
KEPT_DEFAULTS: set[tuple[str, str, str]] = set()
# sections that describe the case itself: a default there still says what the case is
DESCRIBING = {"fluid", "non_wetting", "tension", "body_force"}


def test_every_key_of_a_run_file_is_a_key_its_builder_reads():
    files = sorted((ROOT / "runs").glob("*.toml"))
    assert len(files) >= 8
    for path in files:
        raw = tomllib.loads(path.read_text())
        builder = raw["case"]["builder"]
        case_class = BUILDERS[builder]
        for section, keys in raw.items():
            if section == builder:
                schema = case_class.SCHEMA
            else:
                assert section in CORE_SCHEMA, f"{path.name}: unknown section [{section}]"
                assert (section not in OPTIONAL_SECTIONS
                        or section in case_class.SECTIONS), f"{path.name}: [{section}]"
                schema = CORE_SCHEMA[section]
            for key in keys:
                assert key in schema, f"{path.name}: [{section}] {key} is not a known key"
        load(path)  # and every value is allowed


def test_run_files_repeat_no_run_control_default():
    """A case file carries what matters for its case: run-control keys (time step, output,
    parallel, checkpoint, steady, checks, and the numerics of [sph] other than the kernel)
    appear only when they differ from the default."""
    for path in sorted((ROOT / "runs").glob("*.toml")):
        raw = tomllib.loads(path.read_text())
        builder = raw["case"]["builder"]
        for section, keys in raw.items():
            if section in DESCRIBING or section == builder:
                continue
            for key, value in keys.items():
                if (section, key) in {("case", "builder"), ("case", "dim"), ("sph", "kernel")}:
                    continue
                default = CORE_SCHEMA[section][key].default
                assert value != default or (path.name, section, key) in KEPT_DEFAULTS, (
                    f"{path.name}: [{section}] {key} = {value!r} is the default; leave it out")


def test_run_files_state_size_cost_command_and_reference():
    for path in sorted((ROOT / "runs").glob("*.toml")):
        header = [line for line in path.read_text().splitlines() if line.startswith("#")]
        text = "\n".join(header)
        assert re.search(r"^# Size: [\d,]+ particles, [\d,]+ steps to t_end; cost: about .+ "
                         r"on 2 (shared )?cores", text, re.M), f"{path.name}: no size line"
        assert f"dsph run runs/{path.name}" in text, f"{path.name}: no run command"
        assert "docs/cases.md" in text, f"{path.name}: no pointer to the key reference"


def run_cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "dsph.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_cli_check_prints_resolved_case():
    res = run_cli("check", str(POIS), "--set", "poiseuille.resolution=10")
    assert res.returncode == 0, res.stderr
    assert "resolution = 10" in res.stdout
    assert "h_over_dx = 1.2" in res.stdout
    assert "background_pressure = 0.02" in res.stdout
    assert "# derived dt = " in res.stdout


def test_cli_bad_key_is_one_line_error():
    res = run_cli("run", str(POIS), "--set", "fluid.viscocity=1")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert lines[-1].startswith("dsph: error: ")
    assert "viscocity: unknown key; did you mean 'viscosity'?" in lines[-1]
    assert "Traceback" not in res.stderr


def test_cli_refuses_too_large_dt():
    res = run_cli("run", str(POIS), "--set", "time.dt=1.0", "--max-steps", "1")
    assert res.returncode == 2
    assert "[time] dt: 1 s exceeds the stability bound (3.67)" in res.stderr


def test_cli_unwritable_output(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = run_cli("run", str(POIS), "--out", str(blocker / "sub"), "--max-steps", "1")
    assert res.returncode == 2
    assert "cannot write to output directory" in res.stderr


def test_cli_more_ranks_than_slabs_allow(tmp_path):
    res = subprocess.run(["mpiexec", "-n", "2", sys.executable, "-m", "dsph.cli", "run",
                          str(POIS), "--set", "poiseuille.columns=6", "--max-steps", "1",
                          "--out", str(tmp_path / "out")], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 2
    assert "run on at most 1 rank(s)" in res.stderr
    assert res.stderr.count("dsph: error:") == 1  # one line, from rank 0 only


@pytest.mark.parametrize("args, message", [
    (["--max-steps", "-3"], "--max-steps: must be >= 0, got -3"),
    (["--t-end", "0"], "--t-end: must be > 0, got 0.0"),
    (["--set", "parallel.skin=0.05"], "[parallel] skin: 0.05 leaves the halo no room"),
    (["--set", "parallel.imbalance_threshold=0.9"],
     "[parallel] imbalance_threshold: must be > 1, got 0.9"),
    (["--set", "checkpoint.keep=0"], "[checkpoint] keep: must be > 0, got 0"),
    (["--set", "checkpoint.interval_minutes=-1"],
     "[checkpoint] interval_minutes: must be > 0, got -1.0"),
    (["--set", "checkpoint.every=5"], "[checkpoint] every: unknown key; allowed:"),
    (["--set", "checks.max_density_deviaton=0.2"],
     "max_density_deviaton: unknown key; did you mean 'max_density_deviation'?"),
    (["--set", "time.t_end=five"], "[time] t_end: expected a number, got 'five'"),
    (["--set", "sph.kernel=wendland"], "[sph] kernel: 'wendland' is not allowed; did you mean"),
    (["--restart", "/nonexistent/ckpt_00000010.h5"],
     "--restart /nonexistent/ckpt_00000010.h5: no such file"),
    (["--restart", str(ROOT / "tests")], "the directory holds no checkpoint"),
    (["--restart", str(ROOT / "runs" / "cavity.toml")], "not a readable HDF5 checkpoint"),
    (["--set", "poiseuille.resolution=0"], "[poiseuille] resolution:"),
])
def test_cli_bad_input_is_one_line_naming_what_to_change(args, message, tmp_path):
    res = run_cli("run", str(POIS), "--out", str(tmp_path), *args)
    assert res.returncode == 2, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("dsph: error: ") and message in last, last
    assert "Traceback" not in res.stderr


def test_cli_missing_case_file_is_named():
    res = run_cli("run", "runs/no_such_case.toml")
    assert res.returncode == 2
    assert "runs/no_such_case.toml: case file not found" in res.stderr


def test_a_key_added_since_the_checkpoint_does_not_block_its_restart():
    cfg = load(Path(__file__).resolve().parents[1] / "runs" / "poiseuille.toml")
    # as an older dsph wrote it: without [sph] transport_pressure
    old = "\n".join(line for line in cfg.to_toml().splitlines()
                    if not line.startswith("transport_pressure"))
    assert "transport_pressure" not in old
    assert restart_mismatches(cfg, old) == []
    # a key that really differs is still named
    changed = resolve(tomllib.loads(cfg.to_toml()), overrides=["sph.transport_pressure=1.0"])
    assert restart_mismatches(changed, old) == [
        "[sph] transport_pressure: checkpoint 0.0, case 1.0"]


# --- sections a builder does not read ---------------------------------------------------

@pytest.mark.parametrize("section, table, key", [
    ("non_wetting", {"density": 1000.0}, "density"),
    ("tension", {"ws": 0.0, "wn": 0.01}, "wn"),
    ("tension", {"colour_gradient": "difference"}, "colour_gradient"),
    ("tension", {"wm": 0.0}, "wm")])
def test_a_single_phase_builder_refuses_two_phase_keys_naming_them(section, table, key):
    raw = base()
    raw[section] = table
    bad(raw, rf"^case.toml: \[{section}\] {key}: the poiseuille builder is single-phase; "
        rf"remove the \[{section}\] section$")


def test_a_case_toml_of_an_older_dsph_with_default_two_phase_sections_still_loads():
    """Older dsph wrote [non_wetting] (unset) and [tension] at their defaults into every
    OUT/case.toml (tools/reynolds_sweep.py loads them again): keys at their defaults change
    nothing and are accepted."""
    cfg = load(POIS)
    old = dump_toml(cfg.data)  # every section, as an older dsph wrote it
    assert "[tension]\nwn = 0.0" in old and "# density = (unset)" in old
    assert resolve(tomllib.loads(old)).data == cfg.data


def test_a_two_phase_section_given_by_set_is_refused_too():
    bad(base(), r"\[non_wetting\] viscosity: the poiseuille builder is single-phase",
        overrides=["non_wetting.viscosity=1e-3"])


def test_a_single_phase_case_keeps_one_fluid_and_writes_no_two_phase_section():
    cfg = resolve(base())
    assert cfg["non_wetting"]["density"] is None and cfg["tension"]["wn"] == 0.0
    written = tomllib.loads(cfg.to_toml())
    assert "non_wetting" not in written and "tension" not in written
    assert resolve(written).data == cfg.data  # OUT/case.toml runs again as it is


def test_two_phase_builders_read_the_two_phase_sections():
    cfg = load(ROOT / "runs" / "droplet.toml")
    assert cfg["non_wetting"]["density"] == 1000.0
    assert {"non_wetting", "tension"} <= set(tomllib.loads(cfg.to_toml()))


def test_another_builders_section_is_named_as_such():
    raw = base()
    raw["cavity"] = {"reynolds": 100.0}
    bad(raw, r"\[cavity\] holds the keys of the cavity builder, but \[case\] builder = "
        r"'poiseuille'")


def test_a_checkpoint_of_an_older_dsph_with_default_two_phase_sections_restarts():
    """A checkpoint's case as an older dsph wrote it (all sections) still restarts, while one
    whose [non_wetting] set a second fluid does not."""
    cfg = load(POIS)
    old = dump_toml(cfg.data)
    assert restart_mismatches(cfg, old) == []
    two_phase = old.replace("[non_wetting]\n# density = (unset)\n# viscosity = (unset)",
                            "[non_wetting]\ndensity = 1000.0\nviscosity = 0.001")
    assert restart_mismatches(cfg, two_phase) == [
        "[non_wetting] density: checkpoint 1000.0, case '(unset)'",
        "[non_wetting] viscosity: checkpoint 0.001, case '(unset)'"]


def test_every_builder_declares_only_known_optional_sections_and_derived_keys():
    for name, case_class in BUILDERS.items():
        assert case_class.SECTIONS <= set(OPTIONAL_SECTIONS), name
        for section, key in case_class.DERIVED:
            assert key in CORE_SCHEMA[section], (name, section, key)


# --- small ones -------------------------------------------------------------------------

@pytest.mark.parametrize("kernel, h, least", [("quintic", 0.3, "0.333333"),
                                              ("wendland_c4", 0.5, "0.5")])
def test_a_smoothing_length_that_reaches_no_neighbour_is_named(kernel, h, least):
    raw = base()
    raw["sph"] = {"kernel": kernel, "h_over_dx": h}
    bad(raw, rf"\[sph\] h_over_dx: {h:g} makes the support of the {kernel} kernel .* use "
        rf"more than {least}")


def test_negative_check_times_are_refused():
    raw = base()
    raw["poiseuille"] = {"check_times": [2.0, -1.0]}
    bad(raw, r"\[poiseuille\] check_times: entries must be >= 0, got \[2.0, -1.0\]")


def test_an_image_path_that_is_a_directory_says_so(tmp_path):
    cfg = resolve({"case": {"builder": "image"}, "time": {"t_end": 1.0},
                   "body_force": {"acceleration": [0.01, 0.0]},
                   "image": {"path": str(tmp_path)}}, source="case.toml")
    with pytest.raises(ConfigError, match=rf"^case.toml: \[image\] path: {re.escape(str(tmp_path))}"
                       r" is a directory; name the image file in it \(.png"):
        make_case(cfg)


def test_a_builder_may_derive_any_number_of_keys(monkeypatch):
    from dsph.cases.poiseuille import Poiseuille
    from dsph.schema import Derived

    class TwoDerived(Poiseuille):
        DERIVED = {("fluid", "viscosity"): Derived("mu = rho / 100", lambda d:
                                                   d["fluid"]["density"] / 100),
                   ("sph", "reference_length"): Derived("L_ref = width", lambda d:
                                                        d["poiseuille"]["width"])}

    monkeypatch.setitem(BUILDERS, "poiseuille", TwoDerived)
    cfg = resolve(base(), overrides=["fluid.density=3", "poiseuille.width=2"])
    assert cfg["fluid"]["viscosity"] == 0.03 and cfg["sph"]["reference_length"] == 2.0
    for given in ("fluid.viscosity=1", "sph.reference_length=1"):
        section, key = given.split("=")[0].split(".")
        bad(base(), rf"\[{section}\] {key}: the poiseuille builder derives this key itself",
            overrides=[given])


@pytest.mark.parametrize("case", ["cavity.toml", "drainage_entry.toml"])
def test_a_written_case_toml_loads_again_and_matches_with_or_without_derived_keys(case):
    """case.toml leaves out the keys the builder derives (a case file must not set them), so
    `dsph run out/case.toml` and the tools that read it work; one written with them (older
    dsph) still restarts without a mismatch."""
    cfg = load(ROOT / "runs" / case)
    written = cfg.to_toml()
    again = resolve(tomllib.loads(written))
    assert again.to_toml() == written and again.data == cfg.data
    older = tomllib.loads(written)
    for section, key in BUILDERS[cfg.builder].DERIVED:
        older[section][key] = cfg[section][key]
    assert restart_mismatches(cfg, dump_toml(older)) == []
