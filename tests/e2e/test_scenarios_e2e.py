"""Worlds that are not the map, end to end: `covnav sim obstacle add|list|remove` against a real
simulator process, and a short mission with a scenario whose summary judges coverage against the
true world (coverage_true) and reports the clearance to every object."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from e2e_harness import running

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]


def _covnav_sim(group: str, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "common.cli", "sim", "obstacle", *argv,
                           "--group", group, "--timeout", "10"],
                          cwd=REPO, capture_output=True, text=True, timeout=60)


def test_sim_obstacle_add_list_remove_against_a_real_sim(stack_log):
    with running(["sim"], stack_log, env={"COVNAV_SIM_SPEED": "1"}) as (_, node):
        group = node.bus.multicast_group
        added = _covnav_sim(group, "add", "top", "--box", "1.2,0.8,0.04", "--at", "3,4", "--z",
                            "0.72")
        assert added.returncode == 0, added.stderr
        assert "added top: box 1.20 x 0.80 x 0.04 m at (3.00, 4.00) yaw 0.00, z 0.72" in added.stdout
        assert _covnav_sim(group, "add", "bin", "--cylinder", "0.25,0.8", "--at", "5,5"
                           ).returncode == 0
        listed = _covnav_sim(group, "list")
        assert listed.returncode == 0
        assert listed.stdout.splitlines() == [
            "top: box 1.20 x 0.80 x 0.04 m at (3.00, 4.00) yaw 0.00, z 0.72",
            "bin: cylinder r 0.25 h 0.80 m at (5.00, 5.00) yaw 0.00, z 0.00"]
        assert _covnav_sim(group, "remove", "top").returncode == 0
        refused = _covnav_sim(group, "remove", "top")
        assert refused.returncode == 1 and "refused, NOT_FOUND" in refused.stderr
        assert _covnav_sim(group, "list").stdout.splitlines() == [
            "bin: cylinder r 0.25 h 0.80 m at (5.00, 5.00) yaw 0.00, z 0.00"]


def test_a_short_mission_among_furniture_reports_true_coverage_and_clearance():
    proc = subprocess.run(
        [sys.executable, "-m", "common.cli", "demo", "--scenario", "furniture", "--sections", "1",
         "--region", "0,0 3.4,3.4", "--json", "--timeout", "70"],
        cwd=REPO, capture_output=True, text=True, timeout=200)
    assert proc.returncode in (0, 1), proc.stderr[-3000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    print({k: summary[k] for k in ("mission_state", "coverage", "coverage_true", "collisions",
                                   "min_clearance_m", "min_clearance_unmapped_m", "sim_time_s",
                                   "wall_time_s")})
    assert summary["scenario"] == "furniture" and summary["world"] == "indoor_square"
    assert summary["mission_state"] in ("succeeded", "incomplete", "failed", "canceled")
    assert summary["coverage_true"] is not None and 0.0 < summary["coverage_true"] <= 1.0
    assert summary["coverage_true"] >= summary["coverage"]  # never a larger denominator
    assert summary["true_free_m2"] < summary["region_m2"]  # the boxes' ground is not coverable
    assert 0.0 <= summary["min_clearance_m"] <= summary["min_clearance_unmapped_m"] <= 2.0
    assert isinstance(summary["collisions"], int)
    assert "scenario furniture: coverage_true" in proc.stderr
