"""``covnav bench recording``: the cost of recording a mission. Runs one indoor demo mission with
``--record``, then reports each service's CPU seconds (``/proc/<pid>/stat`` via the launcher), the
recorder's share of the stack's CPU, and the .rrd and .mcap sizes per sim minute (the sim span
is the raw log's, first to last stamp), each against its target; writes docs/results_recording.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

from common import argtypes
from common.demo import DemoOptions, run_demo
from common.mcaplog import log_info

TARGET_RECORDER_SHARE = 0.10  # of the stack's total CPU
TARGET_MB_PER_SIM_MIN = 30.0
RESULTS = Path("docs/results_recording.md")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="covnav bench recording", description=__doc__)
    parser.add_argument("--world", default="indoor_square", type=argtypes.world,
                        help="world of the recorded mission")
    parser.add_argument("--record", default="out/bench_recording/mission.rrd",
                        type=argtypes.writable_file, help="the .rrd (the .mcap goes beside it)")
    parser.add_argument("--timeout", type=argtypes.positive_float, default=900.0,
                        help="wall-clock limit of the mission [s]")
    parser.add_argument("--out", default=str(RESULTS), help="results markdown ('' = none)")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    summary = run_demo(DemoOptions(world=args.world, record=args.record, timeout_s=args.timeout))
    rrd = Path(args.record)
    mcap = rrd.with_suffix(".mcap")
    info = log_info(mcap)
    figures = _figures(summary, rrd.stat().st_size, mcap.stat().st_size,
                       info.sim_end_s - info.sim_start_s)
    figures["load"] = (load_before, os.getloadavg())
    text = report(args, summary, figures)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _figures(summary: dict, rrd_bytes: int, mcap_bytes: int, sim_span_s: float) -> dict:
    cpu = summary["service_cpu_s"]
    total = sum(cpu.values())
    minutes = sim_span_s / 60.0
    return {"cpu": cpu, "total_cpu_s": total,
            "recorder_share": cpu.get("recorder", 0.0) / total if total else 0.0,
            "rrd_mb_per_min": rrd_bytes / 1e6 / minutes, "mcap_mb_per_min": mcap_bytes / 1e6 / minutes,
            "rrd_mb": rrd_bytes / 1e6, "mcap_mb": mcap_bytes / 1e6, "sim_span_s": sim_span_s}


def report(args: argparse.Namespace, summary: dict, f: dict) -> str:
    share, rrd, mcap = f["recorder_share"], f["rrd_mb_per_min"], f["mcap_mb_per_min"]
    rows = "\n".join(f"| {name} | {seconds:.1f} | {seconds / f['total_cpu_s']:.1%} |"
                     for name, seconds in sorted(f["cpu"].items(), key=lambda kv: -kv[1]))
    (b1, b5, _), (a1, a5, _) = f["load"]
    cpu_target, mb_target = TARGET_RECORDER_SHARE, TARGET_MB_PER_SIM_MIN
    return f"""# Recording cost

Command: `covnav bench recording --world {args.world}` (one `covnav demo --record` mission:
{summary['algorithm']}, {summary['local_planner']}, {summary['localizer']}; state
{summary['mission_state']}, coverage {summary['coverage']}).

Sim span of the log: {f['sim_span_s']:.1f} s; wall {summary['wall_time_s']} s.

| figure | measured | target | ratio to target |
| --- | --- | --- | --- |
| recorder share of the stack's CPU | {share:.1%} | <= {cpu_target:.0%} | {share / cpu_target:.2f} |
| .rrd (Rerun view) per sim minute | {rrd:.1f} MB | <= {mb_target:.0f} MB | {rrd / mb_target:.2f} |
| .mcap (raw log) per sim minute | {mcap:.1f} MB | <= {mb_target:.0f} MB | {mcap / mb_target:.2f} |

Files: .rrd {f['rrd_mb']:.1f} MB, .mcap {f['mcap_mb']:.1f} MB.

CPU seconds per service (user + system, /proc/<pid>/stat, read just before the stack stops;
total {f['total_cpu_s']:.1f} s):

| service | CPU s | share |
| --- | --- | --- |
{rows}

Machine: {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python
{platform.python_version()}; load average (1, 5 min) {b1:.1f}, {b5:.1f} before and {a1:.1f},
{a5:.1f} after (a shared machine: other processes compete for the same cores).
"""


if __name__ == "__main__":
    sys.exit(main())
