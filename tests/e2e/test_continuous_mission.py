"""Continuous execution end to end (`covnav demo --execution continuous`), on a 3 m × 3 m corner
of indoor_square to keep it short: the mission succeeds without a collision, and the waypoints
the local planner drove through count as reached."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]


def test_a_continuous_mission_covers_its_area_without_collisions():
    proc = subprocess.run(
        [sys.executable, "-m", "common.cli", "demo", "--json", "--execution", "continuous",
         "--region", "0,0 3,3", "--timeout", "600"],
        cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["execution"] == "continuous"
    assert summary["mission_state"] == "succeeded" and summary["collisions"] == 0, summary
    assert summary["coverage"] >= 0.90, summary
    assert summary["waypoints_reached"] > 0.8 * summary["waypoints_total"], summary
    assert summary["outside_region_fraction"] == 0.0, summary
