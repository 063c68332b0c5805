"""`bench.py --baseline REV`: the bench cases run by this tree and by another revision, run
by run in alternation within one call, so that every speed claim is a ratio measured side by
side on the same machine at the same moment (absolute rates on a shared machine drift by 2x
between days).

Each side runs as its own process through the stable command line,

    [mpiexec -n R] /usr/bin/time -f ... python -m dsph.cli run CASE.toml --max-steps N --out DIR

with PYTHONPATH and the working directory set to that side's tree (this one, or a temporary
`git worktree add --detach` of REV, removed at the end), so it works against any revision
whatever its internal API. Before the first run, a child prints where it imports dsph from;
a tree that does not import its own dsph is refused (it would compare a tree with itself).

Per run: whole-process wall time (perf_counter around the child), the time loop's wall time
and rate from OUT/summary.json, and the peak RSS of every rank as GNU time reports it (the
ru_maxrss of wait4 on that very process: exact, one line per rank, summed over the ranks).
A warm-up run per side (numba compiles or loads its cache) is not counted; then the pairs,
their order alternating (baseline first, this first, ...) so neither side always runs on the
machine as the other left it. Speed-up = baseline time / this time: > 1 means this tree is
faster.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dsph.config import dump_toml

THIS, BASELINE = "this", "baseline"
GNU_TIME = "/usr/bin/time"
_RSS_TAG = "dsph-bench-peak-rss-kib"
_PARTICLES = re.compile(r": (\d+) particles on (\d+) rank")
_DT = re.compile(r"dt = ([0-9.eE+-]+) s")


class BenchError(RuntimeError):
    """A comparison that cannot be made; the message says why and what to do."""


@dataclass
class Side:
    """One revision under test: the tree whose dsph a child imports."""

    label: str  # THIS or BASELINE
    tree: Path
    revision: str  # as `git describe` would name it, for the record


@dataclass
class Run:
    """One child process: what it cost and what its summary.json says."""

    side: str
    case: str
    process_seconds: float
    loop_seconds: float | None
    particle_steps_per_second: float | None
    steps: int | None
    dt: float | None
    particles: int | None
    peak_rss_bytes: int | None  # summed over the ranks

    @property
    def bytes_per_particle(self) -> float | None:
        if self.peak_rss_bytes is None or not self.particles:
            return None
        return self.peak_rss_bytes / self.particles

    @property
    def simulated_time(self) -> float | None:
        return None if self.steps is None or self.dt is None else self.steps * self.dt


@dataclass
class Pair:
    """One run of each side, back to back, in the order they ran."""

    order: tuple[str, str]
    runs: dict[str, Run]

    def speedup(self, what: str) -> float | None:
        """baseline / this for `what` in ("loop", "process"); None if a side lacks it."""
        t = {s: getattr(r, f"{what}_seconds") for s, r in self.runs.items()}
        if not t[BASELINE] or not t[THIS]:
            return None
        return t[BASELINE] / t[THIS]


@dataclass
class CaseResult:
    case: str
    warmups: dict[str, Run] = field(default_factory=dict)
    pairs: list[Pair] = field(default_factory=list)

    def speedups(self, what: str) -> list[float]:
        return [s for p in self.pairs if (s := p.speedup(what)) is not None]


def pair_order(index: int) -> tuple[str, str]:
    """Baseline first in even pairs, this first in odd ones (ABBA ...)."""
    return (BASELINE, THIS) if index % 2 == 0 else (THIS, BASELINE)


def median_or_none(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def write_case(table: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    """The case as given (only its own keys, no defaults of this tree's schema), so that an
    older revision reads the same case."""
    path.write_text(dump_toml(table))
    return path


def child_env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(PYTHONPATH=str(tree), OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    return env


def check_import(tree: Path, python: str = sys.executable) -> Path:
    """Where a child started like a run imports dsph from; BenchError unless inside tree
    (a wrong import would silently compare a tree with itself)."""
    tree = tree.resolve()
    out = subprocess.run([python, "-c", "import dsph; print(dsph.__file__)"], cwd=tree,
                         env=child_env(tree), capture_output=True, text=True)
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or [f"exit status {out.returncode}"])[-1]
        raise BenchError(f"{tree}: `import dsph` failed in a child: {last}")
    where = Path(out.stdout.strip().splitlines()[-1]).resolve()
    if not where.is_relative_to(tree):
        raise BenchError(f"{tree}: a child imports dsph from {where}, not from this tree; "
                         f"the comparison would not run the revision asked for")
    return where


def revision_name(tree: Path) -> str:
    """Short commit, with '+uncommitted' if the tree differs from it."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(tree), *args], capture_output=True,
                              text=True, check=True).stdout.strip()
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return git("rev-parse", "--short", "HEAD") + ("+uncommitted" if dirty else "")


@contextmanager
def worktree_of(repo: Path, rev: str) -> Iterator[Path]:
    """A detached worktree of rev, removed at the end (also on Ctrl-C or an error)."""
    parent = Path(tempfile.mkdtemp(prefix="dsph-baseline-"))
    path = parent / "tree"
    added = subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", "--quiet",
                            str(path), rev], capture_output=True, text=True)
    if added.returncode != 0:
        shutil.rmtree(parent, ignore_errors=True)
        raise BenchError(f"--baseline {rev}: git worktree add failed: {added.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(path)],
                       capture_output=True)
        shutil.rmtree(parent, ignore_errors=True)
        subprocess.run(["git", "-C", str(repo), "worktree", "prune"], capture_output=True)


@dataclass
class Runner:
    """Starts one run of a case on a side and reads what it left."""

    ranks: int
    limit: list[str]  # ["--max-steps", "N"] or ["--t-end", "T"]
    scratch: Path
    python: str = sys.executable
    counter: int = 0
    this_settings: tuple[str, ...] = ()  # KEY=VALUE for this tree's runs only

    def command(self, case_file: Path, out: Path, rss_file: Path,
                settings: tuple[str, ...] = ()) -> list[str]:
        timed = [GNU_TIME, "--append", "-o", str(rss_file), "-f", f"{_RSS_TAG} %M",
                 self.python, "-m", "dsph.cli", "run", str(case_file), *self.limit,
                 "--out", str(out)]
        for setting in settings:
            timed += ["--set", setting]
        return (["mpiexec", "-n", str(self.ranks)] if self.ranks > 1 else []) + timed

    def run(self, side: Side, case: str, case_file: Path) -> Run:
        self.counter += 1
        work = self.scratch / f"{self.counter:03d}-{case}-{side.label}"
        out = work / "out"
        out.mkdir(parents=True)  # fresh and empty: never a directory holding another run
        rss_file = work / "peak_rss"
        t0 = time.perf_counter()
        settings = self.this_settings if side.label == THIS else ()
        done = subprocess.run(self.command(case_file, out, rss_file, settings), cwd=side.tree,
                              env=child_env(side.tree), capture_output=True, text=True)
        elapsed = time.perf_counter() - t0
        if done.returncode != 0:
            tail = "\n".join(done.stderr.strip().splitlines()[-5:])
            raise BenchError(f"{case} on {side.label} ({side.revision}) exited with "
                             f"{done.returncode}:\n{tail}")
        summary_path = out / "summary.json"
        summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
        run = parse_run(side.label, case, elapsed, summary, done.stderr,
                        rss_file.read_text() if rss_file.exists() else "")
        shutil.rmtree(work, ignore_errors=True)  # snapshots of 1e5 particles add up
        return run


def parse_run(side: str, case: str, elapsed: float, summary: Mapping[str, Any], log: str,
              rss_report: str) -> Run:
    """A Run from what the child left; a field its revision does not write stays None."""
    particles = _PARTICLES.search(log)
    dt = _DT.search(log)
    rss = [int(line.split()[1]) for line in rss_report.splitlines()
           if line.startswith(_RSS_TAG)]
    steps = summary.get("steps_this_run", summary.get("steps"))
    return Run(side=side, case=case, process_seconds=elapsed,
               loop_seconds=summary.get("wall_seconds"),
               particle_steps_per_second=summary.get("particle_steps_per_second"),
               steps=steps, dt=float(dt.group(1)) if dt else None,
               particles=int(particles.group(1)) if particles else None,
               peak_rss_bytes=1024 * sum(rss) if rss else None)


def _fmt(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)


def run_line(r: Run) -> str:
    return (f"{r.side} process {_fmt(r.process_seconds, '.2f')} s, loop "
            f"{_fmt(r.loop_seconds, '.3f')} s "
            f"({_fmt(r.particle_steps_per_second, '.3e')} particle-steps/s), "
            f"peak {_fmt(r.bytes_per_particle, '.0f')} bytes/particle")


def pair_line(case: str, index: int, pair: Pair) -> str:
    runs = "; ".join(run_line(pair.runs[s]) for s in pair.order)
    return (f"{case} pair {index} ({' then '.join(pair.order)}): {runs}; speed-up loop "
            f"{_fmt(pair.speedup('loop'), '.3f')}, process "
            f"{_fmt(pair.speedup('process'), '.3f')}")


def median_line(result: CaseResult) -> str:
    parts = []
    for what in ("loop", "process"):
        s = result.speedups(what)
        parts.append(f"{what} {_fmt(median_or_none(s), '.3f')}" +
                     (f" (min {min(s):.3f}, max {max(s):.3f})" if s else ""))
    mem = {side: median_or_none([b for p in result.pairs
                                 if (b := p.runs[side].bytes_per_particle) is not None])
           for side in (BASELINE, THIS)}
    ratio = mem[THIS] / mem[BASELINE] if mem[THIS] and mem[BASELINE] else None
    return (f"{result.case} median speed-up (baseline time / this time) over "
            f"{len(result.pairs)} pairs: {', '.join(parts)}; peak bytes/particle baseline "
            f"{_fmt(mem[BASELINE], '.0f')}, this {_fmt(mem[THIS], '.0f')} "
            f"(this / baseline {_fmt(ratio, '.3f')})")


def same_end_warning(result: CaseResult) -> str | None:
    """The time ratios compare like with like only if both sides reached the same time."""
    t = {s: r.simulated_time for s, r in result.warmups.items()}
    if None in t.values() or abs(t[THIS] - t[BASELINE]) <= 1e-3 * abs(t[BASELINE]):
        return None
    return (f"{result.case}: WARNING the sides stop at different simulated times (baseline "
            f"{t[BASELINE]:.4g} s, this {t[THIS]:.4g} s): compare with --t-end instead")


def machine_line(when: str) -> str:
    # nproc would report OMP_NUM_THREADS (set to 1 for the runs) instead of the cores
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS",
                                                             "OMP_THREAD_LIMIT")}
    nproc = subprocess.run(["nproc"], capture_output=True, text=True, env=env).stdout.strip()
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    return (f"machine at {when}: os.cpu_count()={os.cpu_count()} nproc={nproc} "
            f"load average (1, 5, 15 min) {load}")


def compare(this_tree: Path, rev: str, cases: Mapping[str, Mapping[str, Any]],
            steps: Mapping[str, int], pairs: int, ranks: int = 1, t_end: float | None = None,
            json_path: Path | None = None, this_settings: tuple[str, ...] = ()
            ) -> list[CaseResult]:
    """Run every case on this tree and on a worktree of rev: a warm-up each, then `pairs`
    alternated pairs; print each pair and the medians; optionally write every number.
    this_settings: KEY=VALUE settings for this tree's runs only (an option the baseline does
    not have, e.g. another integrator), recorded with the results."""
    if not Path(GNU_TIME).exists():
        raise BenchError(f"{GNU_TIME} (GNU time) is needed for the peak RSS of each run; "
                         f"install the 'time' package")
    record: dict[str, Any] = {"machine_start": machine_line("start"),
                              "this_settings": list(this_settings)}
    print(record["machine_start"], flush=True)
    results = []
    with worktree_of(this_tree, rev) as base_tree, \
            tempfile.TemporaryDirectory(prefix="dsph-bench-runs-") as scratch:
        sides = {THIS: Side(THIS, this_tree.resolve(), revision_name(this_tree)),
                 BASELINE: Side(BASELINE, base_tree, revision_name(base_tree))}
        for side in sides.values():
            print(f"{side.label}: {side.revision}, dsph from {check_import(side.tree)}",
                  flush=True)
        record["sides"] = {s: {"tree": str(v.tree), "revision": v.revision}
                           for s, v in sides.items()}
        for case, table in cases.items():
            limit = (["--t-end", repr(t_end)] if t_end is not None
                     else ["--max-steps", str(steps[case])])
            runner = Runner(ranks, limit, Path(scratch), this_settings=tuple(this_settings))
            case_file = write_case(table, Path(scratch) / f"{case}.toml")
            result = CaseResult(case)
            extra = f", this tree with --set {' '.join(this_settings)}" if this_settings else ""
            print(f"{case}: {' '.join(limit)}, ranks {ranks}, {pairs} pairs{extra}", flush=True)
            for label in (THIS, BASELINE):
                result.warmups[label] = runner.run(sides[label], case, case_file)
                print(f"{case} warm-up (not counted): {run_line(result.warmups[label])}",
                      flush=True)
            if (warning := same_end_warning(result)) is not None:
                print(warning, flush=True)
            for i in range(pairs):
                order = pair_order(i)
                pair = Pair(order, {s: runner.run(sides[s], case, case_file) for s in order})
                result.pairs.append(pair)
                print(pair_line(case, i, pair), flush=True)
            print(median_line(result), flush=True)
            results.append(result)
    record["machine_end"] = machine_line("end")
    print(record["machine_end"], flush=True)
    if json_path is not None:
        record["cases"] = [as_record(r) for r in results]
        json_path.write_text(json.dumps(record, indent=2) + "\n")
    return results


def as_record(result: CaseResult) -> dict[str, Any]:
    def run_record(r: Run) -> dict[str, Any]:
        return {**asdict(r), "bytes_per_particle": r.bytes_per_particle,
                "simulated_time": r.simulated_time}
    return {"case": result.case,
            "warmups": {s: run_record(r) for s, r in result.warmups.items()},
            "pairs": [{"order": list(p.order),
                       "runs": {s: run_record(r) for s, r in p.runs.items()},
                       "speedup_loop": p.speedup("loop"),
                       "speedup_process": p.speedup("process")} for p in result.pairs],
            "median_speedup_loop": median_or_none(result.speedups("loop")),
            "median_speedup_process": median_or_none(result.speedups("process"))}
