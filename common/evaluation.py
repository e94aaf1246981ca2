"""``covnav eval``: the thesis' system evaluation (Tables 5.3–5.5) in one command.

Runs a matrix of full coverage missions — worlds (and scenarios) × local planners × algorithms ×
seeds — each through the real stack (``common.demo``, every service its own process, AMCL by
default), in ``--jobs`` worker processes side by side, each stack on its own Zenoh group. Every
run leaves under ``--out``:

    runs/<world>[:<scenario>]/<local planner>/<algorithm>/seed<N>-<key>.json   the record
                                                          ....png   figure (thesis Fig. 5.12)
                                                          ....log   the worker's log
                                                          ....rrd   with --record

``key`` hashes the code version (the last commit that changed the code, plus a hash of the
uncommitted changes to it, if any) with the run's options and seed: a run whose record exists is
not run again, so an interrupted evaluation resumes where it stopped. A run that fails (an
exception, its worker past the time limit or dead) is recorded with its error and the others go
on; ``--retry-failed`` runs those again. The summary (``--results``, markdown with the thesis'
numbers beside ours, figures and coverage-vs-time plots in ``<results stem>_files/``) is written
from every record of the matrix; ``--json`` prints it as one object on the last stdout line.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shlex
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path

from common import argtypes
from common.eval_report import THESIS_TABLES, cell_key, cell_label, json_summary, markdown

# The thesis' outdoor test covers a 22 m × 14 m area (§5.3.3, Table 5.4): outdoor_open's area of
# interest, given explicitly so the record says which area was covered.
EVAL_REGIONS: dict[str, tuple[tuple[float, float], ...]] = {
    "outdoor_open": ((6.0, 20.0), (28.0, 20.0), (28.0, 34.0), (6.0, 34.0)),
}
DEFAULT_WORLDS = ("indoor_square", "outdoor_open")
DEFAULT_SEEDS = 3
TABLE_5_5 = ("indoor_square", "table_5_5", ("grid_tsp", "contour_lines"))  # world, scenario, algs
WORKER_GRACE_S = 300.0  # a worker's wall limit beyond the mission's own (start-up, tear-down)
# What a run's record depends on: everything but the matrix and summary code (this module and
# eval_report), so a change to how results are tabulated keeps the runs cached.
CODE_PATHS = ("common", "services", "pyproject.toml", "requirements.txt",
              ":(exclude)common/evaluation.py", ":(exclude)common/eval_report.py")
REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Run:
    """One mission of the matrix: its cell and seed (all the demo options that vary)."""

    world: str
    scenario: str
    region: tuple[tuple[float, float], ...]
    local_planner: str
    algorithm: str
    localizer: str
    seed: int
    timeout_s: float
    execution: str = ""  # "": the executive's default
    navigation: str = "none"
    max_speed_mps: float = 0.0  # 0: the world's speed limit

    def cell(self) -> dict:
        return {**asdict(self), "region": [list(p) for p in self.region]}

    def key(self, code_version: str) -> str:
        text = json.dumps({"code": code_version, **self.cell()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def stem(self, out: Path, code_version: str) -> Path:
        return (out / "runs" / cell_label(self.world, self.scenario) / self.local_planner
                / self.algorithm / f"seed{self.seed}-{self.key(code_version)}")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    check_args(parser, args)
    runs = matrix(args)
    version = code_version()
    out = Path(args.out)
    header = _header(argv if argv is not None else sys.argv[1:], version, len(runs), args.jobs)
    t0 = time.monotonic()
    signal.signal(signal.SIGTERM, _interrupt)
    stop = threading.Event()
    try:
        stats = execute(runs, out=out, version=version, jobs=args.jobs,
                        retry_failed=args.retry_failed, stop=stop,
                        run_one=lambda run, stem: run_worker(run, stem, version=version,
                                                             record_rrd=args.record, stop=stop))
    except KeyboardInterrupt:
        stats = None
    records = [r for run in runs if (r := load_record(run.stem(out, version))) is not None]
    header.insert(3, f"Load average (1, 5, 15 min) at the end: {_loadavg()}, after "
                  f"{_hms(time.monotonic() - t0)} of wall time."
                  + ("" if stats else f" Interrupted: {len(records)} of {len(runs)} runs done."))
    write_results(Path(args.results), records, out=out, version=version, header=header)
    if stats is None:
        print(f"covnav eval: interrupted; {len(records)} of {len(runs)} runs are kept (summary "
              f"{args.results}), a rerun resumes", file=sys.stderr)
        return 130
    print(f"covnav eval: {len(records)} records ({stats['ran']} run now, {stats['cached']} cached, "
          f"{stats['failed']} failed); summary {args.results}", file=sys.stderr)
    if args.json:
        print(json.dumps(json_summary(records, **stats)))
    return 0 if stats["failed"] == 0 else 1


def build_parser() -> argparse.ArgumentParser:
    from common.demo import NAVIGATIONS
    from services.cpp_planner import algorithms
    from services.executive.config import EXECUTIONS, ExecutiveConfig
    from services.local_planner.limits import PLANNERS
    from services.localizer.config import METHODS
    parser = argparse.ArgumentParser(
        prog="covnav eval", formatter_class=argparse.RawDescriptionHelpFormatter,
        description=__doc__, epilog=(
            "default matrix: worlds indoor_square (Table 5.3), outdoor_open over its 22 x 14 m "
            "area x (6..28, 20..34) m (Table 5.4) and indoor_square with the table_5_5 scenario "
            "(Table 5.5), the six algorithms, every local planner "
            f"({', '.join(PLANNERS)}), {DEFAULT_SEEDS} seeds. exit status: 0 when every run has a "
            "summary, 1 when some failed (recorded with their error), 2 for a bad option, 130 "
            "when interrupted"))
    parser.add_argument("--worlds", type=_list_of(argtypes.world), default=None, metavar="W,...",
                        help=f"worlds (default: {','.join(DEFAULT_WORLDS)}; --quick: indoor_square)")
    parser.add_argument("--scenarios", type=_list_of(str), default=(), metavar="S,...",
                        help="obstacle scenarios of the sim (services/sim/scenarios), each run in "
                        "every world of --worlds it fits (default: none beyond Table 5.5's "
                        "table_5_5 in indoor_square)")
    parser.add_argument("--algorithms", type=_list_of(_choice(algorithms.names())),
                        default=tuple(algorithms.names()), metavar="A,...",
                        help=f"coverage planners (default: all six: {','.join(algorithms.names())})")
    parser.add_argument("--local-planners", type=_list_of(_choice(PLANNERS)), default=PLANNERS,
                        metavar="P,...", help=f"local planners (default: {','.join(PLANNERS)})")
    parser.add_argument("--seeds", type=_seeds, default=None, metavar="N|S,...",
                        help=f"N seeds 0..N-1, or a list of seeds (default: {DEFAULT_SEEDS}; "
                        "--quick: 1)")
    parser.add_argument("--localizer", choices=METHODS, default="amcl",
                        help="localizer of every run (default: amcl)")
    parser.add_argument("--execution", choices=EXECUTIONS, default="",
                        help="executive execution of every run (default: the executive's, "
                        f"{ExecutiveConfig().execution})")
    parser.add_argument("--navigation", choices=NAVIGATIONS, default="none",
                        help="navigation service of every run (default: none)")
    parser.add_argument("--max-speed", type=argtypes.positive_float, default=0.0, metavar="M/S",
                        help="speed limit of every run [m/s] (default: each world's max_speed)")
    parser.add_argument("--jobs", type=argtypes.positive_int, default=1,
                        help="missions side by side, each stack on its own Zenoh group "
                        "(default: 1; each stack wants about one core)")
    parser.add_argument("--timeout", type=argtypes.positive_float, default=1800.0,
                        help="wall-clock limit of one mission [s]; the demo cancels it then "
                        "(default: 1800)")
    parser.add_argument("--out", type=_writable_dir, default="out/eval",
                        help="records, figures, logs (the cache) (default: out/eval)")
    parser.add_argument("--results", type=argtypes.writable_file, default="docs/results_missions.md",
                        help="the markdown summary; its images go to <stem>_files/ beside it "
                        "(default: docs/results_missions.md)")
    parser.add_argument("--quick", action="store_true",
                        help="1 seed, indoor_square only, and Table 5.5's scenario with its two "
                        "algorithms (grid_tsp, contour_lines); explicit options still win")
    parser.add_argument("--json", action="store_true",
                        help="last stdout line: one JSON object with every cell's statistics")
    parser.add_argument("--record", action="store_true",
                        help="record every run's streams to <run>.rrd (large: ~50 MB per mission)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the runs recorded with an error")
    return parser


def check_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Checks across options (parser.error exits 2): every scenario loads and fits at least one
    of the worlds asked for."""
    from common.demo import check_scenario
    worlds = _worlds(args)
    for name in args.scenarios:
        problems = []
        for world in worlds:
            try:
                check_scenario(name, world)
            except ValueError as exc:
                problems.append(str(exc))
        if len(problems) == len(worlds):
            parser.error(f"argument --scenarios: {name!r} runs in none of the worlds "
                         f"{', '.join(worlds)}: {'; '.join(sorted(set(problems)))}")


def _worlds(args: argparse.Namespace) -> tuple[str, ...]:
    return tuple(args.worlds or (("indoor_square",) if args.quick else DEFAULT_WORLDS))


def _fits(scenario: str, world: str) -> bool:
    from common.demo import check_scenario
    try:
        check_scenario(scenario, world)
    except ValueError:
        return False
    return True


def matrix(args: argparse.Namespace) -> list[Run]:
    """The runs the options ask for, in order: world, scenario, local planner, algorithm, seed.
    Without ``--scenarios`` the worlds run as they are, plus Table 5.5's cell (its scenario in
    its world; with ``--quick`` only the thesis' two algorithms of that table); an explicit
    scenario runs in every world of ``--worlds`` it fits."""
    worlds = _worlds(args)
    seeds = args.seeds or tuple(range(1 if args.quick else DEFAULT_SEEDS))
    if args.scenarios:
        cells = [(w, s, tuple(args.algorithms)) for w in worlds for s in args.scenarios
                 if _fits(s, w)]
    else:
        cells = [(w, "", tuple(args.algorithms)) for w in worlds]
        world_t, scenario_t, algs_t = TABLE_5_5
        if world_t in worlds:
            algs = tuple(a for a in args.algorithms if a in algs_t) if args.quick \
                else tuple(args.algorithms)
            cells.append((world_t, scenario_t, algs))
    return [Run(world, scenario, EVAL_REGIONS.get(world, ()), planner, algorithm, args.localizer,
                seed, args.timeout, args.execution, args.navigation, args.max_speed)
            for world, scenario, algs in cells for planner in args.local_planners
            for algorithm in algs for seed in seeds]


def execute(runs: list[Run], *, out: Path, version: str, jobs: int,
            run_one: Callable[[Run, Path], None], retry_failed: bool = False,
            stop: threading.Event | None = None) -> dict[str, int]:
    """Run every run without a record (or with a failed one, when ``retry_failed``), ``jobs`` at a
    time; ``run_one(run, stem)`` leaves ``<stem>.json`` (or nothing, when interrupted). Prints a
    progress line with an ETA to stderr after each run; on an exception (an interrupt) sets
    ``stop`` for the runs under way and re-raises. Counts: ran, cached, failed."""
    pending, cached = [], 0
    for run in runs:
        record = load_record(run.stem(out, version))
        if record is None or (retry_failed and record.get("error")):
            pending.append(run)
        else:
            cached += 1
    progress = Progress(total=len(runs), done=cached, jobs=jobs)
    progress.report(f"{len(runs)} runs, {cached} cached, {len(pending)} to run")
    failed = 0
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures: dict[Future, tuple[Run, float]] = {}
        queue = list(pending)
        try:
            while queue or futures:
                while queue and len(futures) < jobs:
                    run = queue.pop(0)
                    stem = run.stem(out, version)
                    stem.parent.mkdir(parents=True, exist_ok=True)
                    futures[pool.submit(run_one, run, stem)] = (run, time.monotonic())
                done, _ = wait(futures, timeout=1.0, return_when=FIRST_COMPLETED)
                for future in done:
                    run, t0 = futures.pop(future)
                    future.result()
                    record = load_record(run.stem(out, version))
                    ok = record is not None and not record.get("error")
                    failed += 0 if ok else 1
                    progress.finished(time.monotonic() - t0, f"{cell_key(run.cell())} seed "
                                      f"{run.seed}: " + _outcome(record))
        except BaseException:
            if stop is not None:
                stop.set()
            for future in futures:
                future.cancel()
            raise
    return {"ran": len(pending), "cached": cached, "failed": failed}


@dataclass
class Progress:
    """Runs done of total, elapsed, and an ETA from the median run time over the jobs."""

    total: int
    done: int
    jobs: int
    t0: float = field(default_factory=time.monotonic)
    durations: list[float] = field(default_factory=list)  # wall s of each run finished here

    def finished(self, duration_s: float, what: str) -> None:
        self.done += 1
        self.durations.append(duration_s)
        self.report(what)

    def eta_s(self) -> float | None:
        if not self.durations:
            return None
        return (self.total - self.done) * statistics.median(self.durations) / self.jobs

    def report(self, what: str) -> None:
        eta = self.eta_s()
        print(f"eval: {self.done}/{self.total} done, elapsed {_hms(time.monotonic() - self.t0)}, "
              f"ETA {_hms(eta) if eta is not None else '?'}  ({what})", file=sys.stderr, flush=True)


def run_worker(run: Run, stem: Path, *, version: str, record_rrd: bool,
               stop: threading.Event) -> None:
    """One run in a ``common.eval_worker`` process (its log in ``<stem>.log``); records the
    failure itself when the worker dies or overruns without a record. When ``stop`` is set
    the worker is stopped and nothing is recorded (the run stays to do)."""
    from common.eval_worker import write_record
    fixed = {"key": run.key(version), "code_version": version}
    spec = {"cell": run.cell(), "stem": str(stem), "record_rrd": record_rrd, "record": fixed}
    limit_s = run.timeout_s + WORKER_GRACE_S
    with open(f"{stem}.log", "w") as log:
        proc = subprocess.Popen([sys.executable, "-m", "common.eval_worker", json.dumps(spec)],
                                stdout=log, stderr=subprocess.STDOUT)
        rc = _wait(proc, limit_s, stop)
    if stop.is_set() or Path(f"{stem}.json").exists():
        return
    error = f"worker ran past {limit_s:.0f} s wall" if rc is None else \
        f"worker exited with status {rc} and no record (log: {stem.name}.log)"
    write_record(stem, {**fixed, "cell": run.cell(), "summary": None, "error": error,
                        "figure": None, "rrd": None})


def _wait(proc: subprocess.Popen, limit_s: float, stop: threading.Event) -> int | None:
    """The worker's exit status; None when it overran ``limit_s`` or ``stop`` was set (it is
    then stopped: SIGTERM, then SIGKILL)."""
    deadline = time.monotonic() + limit_s
    while True:
        try:
            return proc.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            if stop.is_set() or time.monotonic() > deadline:
                _stop(proc)
                return None


def _stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=30.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def load_record(stem: Path) -> dict | None:
    try:
        return json.loads(Path(f"{stem}.json").read_text())
    except (OSError, ValueError):
        return None


def code_version() -> str:
    """The last commit that changed the code the runs depend on (CODE_PATHS), with
    ``-dirty-<hash>`` of the uncommitted changes to it; results, docs and tests do not change
    it. ``nogit-<version>`` outside a git checkout."""
    def git(*cmd: str) -> str:
        return subprocess.run(["git", "-C", str(REPO), *cmd], capture_output=True, text=True,
                              check=True).stdout

    try:
        commit = git("log", "-1", "--format=%H", "--", *CODE_PATHS).strip()
        diff = git("diff", "HEAD", "--", *CODE_PATHS)
    except (OSError, subprocess.CalledProcessError):
        from importlib.metadata import PackageNotFoundError, version
        try:
            return f"nogit-{version('covnav')}"
        except PackageNotFoundError:
            return "nogit"
    name = commit[:12] or "uncommitted"
    if diff:
        name += "-dirty-" + hashlib.sha256(diff.encode()).hexdigest()[:8]
    return name


def write_results(path: Path, records: list[dict], *, out: Path, version: str,
                  header: list[str]) -> None:
    """The markdown summary, with the coverage-vs-time plots and each cell's median-coverage
    figure copied into ``<path stem>_files/``."""
    from common.eval_figures import coverage_plot
    from services.cpp_planner.algorithms import THESIS_NUMBERS
    files = path.parent / f"{path.stem}_files"
    files.mkdir(parents=True, exist_ok=True)
    figures: dict[str, str] = {}
    curves: dict[tuple[str, str], list] = {}
    by_cell: dict[str, list[dict]] = {}
    for record in records:
        by_cell.setdefault(cell_key(record["cell"]), []).append(record)
    for key, group in by_cell.items():
        ok = sorted((r for r in group if r.get("summary") and r.get("figure")),
                    key=lambda r: r["summary"]["coverage"])
        if ok:
            median = ok[(len(ok) - 1) // 2]
            source = out / "runs" / Path(*key.split("/")) / median["figure"]
            target = files / (key.replace("/", "_").replace(":", "-") + ".png")
            if source.exists():
                shutil.copyfile(source, target)
                figures[key] = f"{files.name}/{target.name}"
        for r in group:
            if r.get("summary"):
                c = r["cell"]
                n = THESIS_NUMBERS.get(c["algorithm"], 7)
                curves.setdefault((cell_label(c["world"], c.get("scenario", "")), c["local_planner"]),
                                  []).append((f"{n} {c['algorithm']}", n - 1,
                                              r["summary"].get("coverage_vs_time", [])))
    plots = {}
    for (label, planner), series in curves.items():
        series.sort(key=lambda s: s[1])  # the legend by algorithm number
        target = files / f"coverage_{label.replace(':', '-')}_{planner}.png"
        coverage_plot(target, series, title=f"coverage (ground truth), {label}, {planner}")
        plots[(label, planner)] = f"{files.name}/{target.name}"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(markdown(records, header=header, figures=figures, plots=plots))


def _header(argv: Iterable[str], version: str, runs: int, jobs: int) -> list[str]:
    cpu = _cpu_model()
    return [
        f"Generated by `covnav eval {shlex.join(argv)}` ({runs} runs, {jobs} job(s)) on code "
        f"version {version}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "",
        f"Machine: {os.cpu_count()} cores ({cpu}), {platform.system()} {platform.release()}, "
        f"shared with other work: load average (1, 5, 15 min) at the start {_loadavg()}.",
        "",
        "Time is sim time (the mission's duration, the thesis' \"tiempo de ejecución\"); missions "
        "run at --speed max, so the real-time factor depends on the machine's load. The physical "
        "limit is the area's free cells / coverage width (0.80 m) / the local planner's top speed.",
        "",
        "Known tables: " + ", ".join(f"Table {t.number} = {cell_label(*k)}"
                                     for k, t in THESIS_TABLES.items()) + ".",
    ]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _loadavg() -> str:
    try:
        return ", ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def _outcome(record: dict | None) -> str:
    if record is None:
        return "no record"
    if record.get("error"):
        return f"FAILED: {record['error']}"
    s = record["summary"]
    return (f"{s['mission_state']}, coverage {s['coverage']:.4f}, {s['sim_time_s'] / 60:.2f} min sim "
            f"in {s['wall_time_s']:.0f} s wall")


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m" if seconds >= 3600 else \
        f"{seconds // 60}m{seconds % 60:02d}s"


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _list_of(item: Callable[[str], object]) -> Callable[[str], tuple]:
    """A comma-separated list of ``item`` values, none empty, no repeats."""
    def parse(text: str) -> tuple:
        parts = [p.strip() for p in text.split(",")]
        if not all(parts):
            raise argparse.ArgumentTypeError(f"an empty item in {text!r} (comma-separated list)")
        if len(set(parts)) != len(parts):
            raise argparse.ArgumentTypeError(f"a repeated item in {text!r}")
        return tuple(item(p) for p in parts)
    return parse


def _choice(known: Iterable[str]) -> Callable[[str], str]:
    known = tuple(known)

    def parse(text: str) -> str:
        if text not in known:
            raise argparse.ArgumentTypeError(f"unknown {text!r} (known: {', '.join(known)})")
        return text
    return parse


def _seeds(text: str) -> tuple[int, ...]:
    """``N`` → seeds 0..N-1 (N >= 1); ``a,b,...`` → those seeds (each >= 0)."""
    if "," not in text:
        return tuple(range(argtypes.positive_int(text)))
    return _list_of(argtypes.nonnegative_int)(text)


def _writable_dir(text: str) -> str:
    """A directory that exists or can be created, where files can be written."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
    argtypes.writable_file(str(path / ".probe"))
    return text
