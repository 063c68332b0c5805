"""The fixed cost of a process: what `import dsph.config` and `dsph check` leave out (h5py,
matplotlib, the scipy of other builders' geometry), builders imported on first use, the
collector paused around set-up, and run.json's commit from a single `git status`."""

import gc
import json
import subprocess
import sys
from pathlib import Path

import pytest

from dsph.cases import BUILDERS, Builders
from dsph.run.loop import collector_paused
from dsph.run.outdir import commit_from_status

ROOT = Path(__file__).resolve().parents[1]
# imported by numba itself: scipy (top level only), numpy, llvmlite
NOT_FOR_CHECKING = ("h5py", "matplotlib", "PIL", "scipy.optimize", "scipy.ndimage",
                    "scipy.spatial", "scipy.linalg")
REPORT = ("import json, sys\n"
          "print(json.dumps(sorted(m for m in sys.modules if m.startswith(('dsph.cases.', "
          "'dsph.geometry.')) or m.split('.')[0] in ('h5py', 'matplotlib', 'PIL') or m in "
          "{names!r})))\n")


def modules_after(code: str) -> set[str]:
    """Modules a fresh interpreter holds after running code (of interest here only)."""
    script = code + "\n" + REPORT.format(names=NOT_FOR_CHECKING)
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


def test_importing_the_config_loads_no_builder_nor_io_library():
    loaded = modules_after("import dsph.config")
    assert not loaded & set(NOT_FOR_CHECKING), loaded
    assert loaded <= {"dsph.cases.base"}, loaded  # no builder module until one is asked for


def test_dsph_check_loads_its_own_builder_only_and_no_output_library():
    loaded = modules_after("import contextlib, io\nfrom dsph import cli\n"
                           "with contextlib.redirect_stdout(io.StringIO()):\n"
                           "    assert cli.main(['check', 'runs/poiseuille.toml']) == 0")
    assert not loaded & set(NOT_FOR_CHECKING), loaded
    builders = {m for m in loaded if m.startswith("dsph.cases.")} - {"dsph.cases.base"}
    assert builders == {"dsph.cases.poiseuille"}
    geometry = {m for m in loaded if m.startswith("dsph.geometry.")}
    assert geometry <= {"dsph.geometry.lattice"}, geometry  # no porous geometry (scipy)


def test_builders_registry_resolves_every_name_to_its_class():
    for name in BUILDERS:
        case_class = BUILDERS[name]
        assert isinstance(case_class, type) and case_class.__module__.startswith("dsph.cases.")
        assert name in BUILDERS
    assert "no_such_builder" not in BUILDERS
    with pytest.raises(KeyError):
        BUILDERS["no_such_builder"]


def test_builders_registry_imports_a_module_when_its_class_is_asked_for():
    registry = Builders({"ghost": "tests.no_such_module:Ghost"})
    assert list(registry) == ["ghost"] and len(registry) == 1  # naming it imports nothing
    with pytest.raises(ModuleNotFoundError):
        registry["ghost"]
    registry["ghost"] = int  # a replacement (monkeypatch.setitem) needs no import
    assert registry["ghost"] is int
    del registry["ghost"]
    assert "ghost" not in registry and len(registry) == 0


@pytest.mark.parametrize("enabled", [True, False])
def test_collector_paused_inside_and_restored_as_it_was(enabled):
    was = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        with collector_paused():
            assert not gc.isenabled()
        assert gc.isenabled() is enabled
        with pytest.raises(RuntimeError), collector_paused():
            raise RuntimeError("a failed set-up")
        assert gc.isenabled() is enabled
    finally:
        (gc.enable if was else gc.disable)()


def test_commit_from_git_status():
    sha = "0123456789abcdef0123456789abcdef01234567"
    head = f"# branch.oid {sha}\n# branch.head main\n"
    assert commit_from_status(head) == sha
    assert commit_from_status(head + "1 .M N... 100644 100644 100644 a b dsph/cli.py\n") == \
        sha + "-dirty"
    assert commit_from_status(head + "? dsph/new_module.py\n") == sha + "-dirty"
    assert commit_from_status("# branch.oid (initial)\n# branch.head main\n") is None
    assert commit_from_status("") is None


def test_run_record_commit_is_this_checkout_head():
    from dsph.run.outdir import _git_commit

    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    if head.returncode != 0:
        pytest.skip("not a git checkout")
    assert _git_commit().removesuffix("-dirty") == head.stdout.strip()


def test_a_new_run_builds_its_case_once(tmp_path, monkeypatch):
    """A porous geometry takes long to build: the memory check before the set-up and the
    set-up share one case."""
    from mpi4py import MPI

    from dsph.config import load
    from dsph.run import RunLimits, build, loop

    made = []

    def counting(cfg):
        made.append(cfg.builder)
        return BUILDERS[cfg.builder](cfg)

    monkeypatch.setattr(loop, "make_case", counting)
    monkeypatch.setattr(build, "make_case", counting)
    cfg = load(ROOT / "runs" / "poiseuille.toml", ["poiseuille.resolution=10"])
    summary = loop.run(MPI.COMM_SELF, cfg, tmp_path / "out", RunLimits(t_end=1.0, max_steps=2))
    assert summary["steps"] == 2
    assert made == ["poiseuille"]


def test_a_run_answers_numbas_blas_probe_without_importing_scipy_linalg(tmp_path):
    """numba's BLAS probe would import all of scipy.linalg; the run's kernels still compile
    and run, and scipy.linalg imports as usual afterwards."""
    loaded = modules_after(
        "import contextlib, io\nfrom dsph import cli\n"
        "with contextlib.redirect_stderr(io.StringIO()):\n"
        f"    assert cli.main(['run', 'runs/poiseuille.toml', '--max-steps', '3', '--out', "
        f"{str(tmp_path / 'out')!r}]) == 0\n"
        "import numba.np.arraymath as am\nassert not am._HAVE_BLAS\n"
        "import sys\nlinalg_before = 'scipy.linalg' in sys.modules\n"
        "import scipy.linalg.cython_blas\nassert not linalg_before")
    assert "scipy.linalg" in loaded  # imported at the end, by the test itself
