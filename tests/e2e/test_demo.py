"""The product end to end: `covnav demo --json --record` in indoor_square, every service a process."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]
# entity paths (they mirror the keys) that prove each service spoke
EXPECTED_ENTITIES = {
    "sim": "covnav/r1/sim/lidar/points",
    "perception": "covnav/r1/perception/scan",
    "localizer": "world/covnav/r1/localizer/pose",
    "cpp_planner / executive": "world/covnav/r1/executive/plan",
    "local_planner": "covnav/r1/cmd_vel/v_mps",
    "virtual boundary": "covnav/r1/local_planner/virtual_scan",
    "coverage_tracker": "map/covered",
    "coverage progress": "covnav/r1/coverage/progress/fraction",
    "executive": "covnav/r1/executive/state/tree",
    "map": "map/occupancy",
}


def test_demo_covers_indoor_square_without_collisions_and_records_every_stream(tmp_path):
    rrd = tmp_path / "demo.rrd"
    proc = subprocess.run(
        [sys.executable, "-m", "common.cli", "demo", "--json", "--speed", "max", "--record", str(rrd),
         "--timeout", "600"], cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    for field in ("world", "algorithm", "local_planner", "localizer", "coverage", "sim_time_s",
                  "wall_time_s", "path_length_m", "collisions", "waypoints_total",
                  "waypoints_reached", "rrd", "virtual_boundary", "outside_region_fraction",
                  "mission_state", "timed_out", "sections_given_up", "waypoints_failed_by_reason"):
        assert field in summary, field
    assert summary["mission_state"] == "succeeded" and summary["sections_given_up"] == []
    assert summary["coverage"] >= 0.90, summary
    assert summary["collisions"] == 0, summary
    assert summary["virtual_boundary"] is True and summary["outside_region_fraction"] == 0.0
    assert summary["waypoints_reached"] > 0.8 * summary["waypoints_total"]
    assert summary["rrd"] == str(rrd) and rrd.stat().st_size > 0
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent)) or "rerun"
    listing = subprocess.run([rerun, "rrd", "print", "-v", str(rrd)], capture_output=True,
                             text=True, timeout=300).stdout
    missing = {who: path for who, path in EXPECTED_ENTITIES.items() if f"/{path}" not in listing
               and path not in listing}
    assert not missing, f"no data in the recording from {missing}"
