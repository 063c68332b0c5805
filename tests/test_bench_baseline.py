"""tools/bench_baseline.py (`bench.py --baseline REV`): what can go wrong without timing
anything: the pair order, the speed-up arithmetic, reading a child's results, the import
check, the temporary worktree, and the case files both revisions are to read."""

import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from dsph.config import load

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import bench  # noqa: E402
from bench_baseline import (  # noqa: E402
    BASELINE,
    THIS,
    BenchError,
    CaseResult,
    Pair,
    Run,
    Runner,
    Side,
    check_import,
    median_or_none,
    pair_order,
    parse_run,
    same_end_warning,
    worktree_of,
    write_case,
)


def made_up_run(side: str, process: float, loop: float | None, dt: float = 1e-4) -> Run:
    return Run(side=side, case="2d", process_seconds=process, loop_seconds=loop,
               particle_steps_per_second=None, steps=30, dt=dt, particles=1000,
               peak_rss_bytes=4_000_000)


def made_up_pair(base: tuple[float, float | None], this: tuple[float, float | None]) -> Pair:
    return Pair((BASELINE, THIS), {BASELINE: made_up_run(BASELINE, *base),
                                   THIS: made_up_run(THIS, *this)})


def test_pairs_alternate_which_side_runs_first():
    assert [pair_order(i) for i in range(4)] == [(BASELINE, THIS), (THIS, BASELINE),
                                                 (BASELINE, THIS), (THIS, BASELINE)]


def test_speedup_is_baseline_time_over_this_time():
    pair = made_up_pair(base=(6.0, 3.0), this=(4.0, 1.5))
    assert pair.speedup("loop") == pytest.approx(2.0)
    assert pair.speedup("process") == pytest.approx(1.5)


def test_median_speedup_skips_pairs_without_a_loop_time():
    result = CaseResult("2d", pairs=[made_up_pair((2.0, 2.0), (1.0, 1.0)),
                                     made_up_pair((2.0, 1.0), (1.0, 1.0)),
                                     made_up_pair((2.0, 4.0), (1.0, 1.0)),
                                     made_up_pair((2.0, None), (1.0, 1.0))])
    assert result.speedups("loop") == [2.0, 1.0, 4.0]
    assert median_or_none(result.speedups("loop")) == 2.0
    assert median_or_none(result.speedups("process")) == 2.0
    assert median_or_none([]) is None


def test_a_run_is_read_from_its_summary_log_and_per_rank_peaks():
    log = ("[dsph rank 0] INFO bench-2d: 99856 particles on 2 rank(s), dx = 0.01 m, "
           "h = 0.013 m, dt = 2.5e-05 s, 30 steps to t = 0.00075 s\n")
    rss = "dsph-bench-peak-rss-kib 1000\nCommand exited with non-zero status 0\n" \
          "dsph-bench-peak-rss-kib 3000\n"
    run = parse_run(THIS, "2d", 7.5, {"steps_this_run": 30, "wall_seconds": 3.25,
                                      "particle_steps_per_second": 9.2e5}, log, rss)
    assert run.particles == 99856
    assert run.dt == 2.5e-5
    assert run.simulated_time == pytest.approx(30 * 2.5e-5)
    assert run.peak_rss_bytes == 4000 * 1024
    assert run.bytes_per_particle == pytest.approx(4000 * 1024 / 99856)
    assert run.loop_seconds == 3.25


def test_a_revision_without_these_fields_leaves_them_unset():
    run = parse_run(BASELINE, "2d", 7.5, {}, "", "")
    assert (run.loop_seconds, run.particles, run.peak_rss_bytes, run.bytes_per_particle,
            run.simulated_time) == (None, None, None, None, None)
    assert made_up_pair((2.0, None), (1.0, 1.0)).speedup("loop") is None


def test_sides_reaching_different_simulated_times_are_flagged():
    result = CaseResult("2d", warmups={BASELINE: made_up_run(BASELINE, 1.0, 1.0, dt=1e-4),
                                       THIS: made_up_run(THIS, 1.0, 1.0, dt=2e-4)})
    assert "--t-end" in same_end_warning(result)
    result.warmups[THIS] = made_up_run(THIS, 1.0, 1.0, dt=1e-4)
    assert same_end_warning(result) is None


def test_the_import_check_accepts_a_tree_that_imports_its_own_dsph(tmp_path):
    (tmp_path / "dsph").mkdir()
    (tmp_path / "dsph" / "__init__.py").write_text("")
    assert check_import(tmp_path) == (tmp_path / "dsph" / "__init__.py").resolve()


def test_the_import_check_refuses_a_tree_whose_dsph_comes_from_elsewhere(tmp_path):
    # no dsph here: the child falls back to the installed one, outside this tree
    with pytest.raises(BenchError, match="imports dsph from"):
        check_import(tmp_path)


def test_children_run_under_mpiexec_only_on_more_than_one_rank(tmp_path):
    one = Runner(1, ["--max-steps", "3"], tmp_path).command(Path("c.toml"), Path("o"),
                                                             Path("r"))
    two = Runner(2, ["--max-steps", "3"], tmp_path).command(Path("c.toml"), Path("o"),
                                                             Path("r"))
    assert one[0] == "/usr/bin/time" and one[-6:] == ["run", "c.toml", "--max-steps", "3",
                                                       "--out", "o"]
    assert two[:3] == ["mpiexec", "-n", "2"] and two[3:] == one


def test_settings_reach_only_this_trees_runs(tmp_path, monkeypatch):
    runner = Runner(1, ["--max-steps", "3"], tmp_path,
                    this_settings=("time.integrator=kick_drift_kick",))
    seen = {}

    def fake_run(cmd, cwd, **kwargs):
        seen[Path(cwd).name] = cmd
        return subprocess.CompletedProcess(cmd, 1, "", "stop here")
    monkeypatch.setattr(subprocess, "run", fake_run)
    for label in ("this", "baseline"):
        side = Side(label, tmp_path / label, "rev")
        with pytest.raises(BenchError):
            runner.run(side, "2d", Path("c.toml"))
    assert seen["this"][-2:] == ["--set", "time.integrator=kick_drift_kick"]
    assert "--set" not in seen["baseline"]


def git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True,
                          check=True).stdout


@pytest.fixture
def repo(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    git(repo, "init", "-q")
    (repo / "marker.txt").write_text("first")
    git(repo, "add", "marker.txt")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "first")
    (repo / "marker.txt").write_text("second")
    git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-am", "second")
    return repo


def test_the_baseline_worktree_holds_the_revision_and_is_removed_after_an_error(repo):
    with pytest.raises(KeyboardInterrupt), worktree_of(repo, "HEAD~1") as tree:
        assert (tree / "marker.txt").read_text() == "first"
        raise KeyboardInterrupt
    assert not tree.exists()
    assert git(repo, "worktree", "list").count("\n") == 1  # the repository's own tree alone


def test_an_unknown_revision_is_a_clear_error(repo):
    with pytest.raises(BenchError, match="--baseline no-such-rev"), \
            worktree_of(repo, "no-such-rev"):
        pass


@pytest.mark.parametrize("name", list(bench.CASES))
def test_the_case_file_written_is_the_bench_case(tmp_path, name):
    path = write_case(bench.case_table(name), tmp_path / f"{name}.toml")
    # only the case's own keys, so that an older revision reads the same case
    assert tomllib.loads(path.read_text()) == bench.case_table(name)
    assert load(path).data == bench.case_config(name).data
