"""One run of ``covnav eval`` in a process of its own: ``python -m common.eval_worker SPEC_JSON``.

SPEC_JSON holds ``cell`` (the run's options, see ``common.evaluation.Run``), ``stem`` (the path
of its files without suffix), ``record_rrd`` and the ``record`` fields to add (key, code version).
The worker runs the mission through the real stack (``common.demo.run_mission``), draws the
figure (``<stem>.png``) and writes the record (``<stem>.json``) last, atomically: a run stopped
part-way (SIGTERM, SIGINT, SIGKILL) leaves no record, so the next evaluation runs it again. A
mission that raises is recorded with its error (exit status 1).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
import traceback
from pathlib import Path

from common.demo import DemoOptions, private_group, run_mission
from common.eval_figures import mission_figure
from services.cpp_planner.algorithms import THESIS_NUMBERS


def main(argv: list[str] | None = None) -> int:
    spec = json.loads((sys.argv[1:] if argv is None else argv)[0])
    signal.signal(signal.SIGTERM, _interrupt)  # run_mission stops its stack on the way out
    cell, stem = spec["cell"], Path(spec["stem"])
    record = {**spec["record"], "cell": cell, "summary": None, "error": None,
              "figure": None, "rrd": None}
    try:
        result = run_mission(demo_options(cell, rrd=f"{stem}.rrd" if spec["record_rrd"] else None))
    except KeyboardInterrupt:
        print("eval worker: interrupted; no record", file=sys.stderr)
        return 130
    except BaseException as exc:  # noqa: BLE001 - one failed run is recorded and the matrix goes on
        traceback.print_exc()
        record["error"] = f"{type(exc).__name__}: {exc}"
        write_record(stem, record)
        return 1
    summary = result.summary
    record.update(summary=summary, rrd=summary.get("rrd"))
    ev = result.evaluator
    title = (f"Alg{THESIS_NUMBERS.get(cell['algorithm'], '?')} {cell['algorithm']} / "
             f"{cell['local_planner']} / seed {cell['seed']}\n"
             f"coverage {100 * summary['coverage']:.2f} %, time {summary['sim_time_s'] / 60:.2f} min, "
             f"{summary['waypoints_failed']} failed waypoints")
    mission_figure(Path(f"{stem}.png"), spec=ev.known.spec, free=ev.known.occupancy.free,
                   area=ev.area, covered=ev.track.covered, trajectory=ev.trajectory,
                   failed_xy=[(x, y) for x, y, _ in ev.failed_goals.values()],
                   coverage=summary["coverage"], title=title)
    record["figure"] = f"{stem.name}.png"
    write_record(stem, record)
    return 0


def demo_options(cell: dict, *, rrd: str | None) -> DemoOptions:
    """The demo options of one run."""
    return DemoOptions(
        world=cell["world"], algorithm=cell["algorithm"], local_planner=cell["local_planner"],
        localizer=cell["localizer"], seed=cell["seed"], timeout_s=cell["timeout_s"],
        region=tuple((float(x), float(y)) for x, y in cell["region"]), record=rrd,
        group=private_group(), scenario=cell.get("scenario") or None,
        execution=cell.get("execution", ""), navigation=cell.get("navigation", "none"),
        max_speed_mps=cell.get("max_speed_mps", 0.0))


def write_record(stem: Path, record: dict) -> None:
    record["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    tmp = Path(f"{stem}.json.tmp")
    tmp.write_text(json.dumps(record, indent=1, default=_json_default))
    os.replace(tmp, f"{stem}.json")


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _json_default(value):
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(type(value))


if __name__ == "__main__":
    sys.exit(main())
