"""A mission over part of the outdoor yard (`covnav demo --region`): with the virtual boundary on
(the default) the robot's trajectory never leaves the area of interest, though the yard around it
is open and free."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]


def test_mission_over_part_of_the_yard_stays_inside_the_area():
    proc = subprocess.run(
        [sys.executable, "-m", "common.cli", "demo", "--world", "outdoor_open", "--region",
         "6.5,20.5 10.5,24.5", "--json", "--timeout", "600"],
        cwd=REPO, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["virtual_boundary"] is True
    assert summary["region_m2"] == pytest.approx(16.0, abs=0.5)
    assert summary["mission_state"] == "succeeded" and summary["collisions"] == 0, summary
    assert summary["outside_region_fraction"] == 0.0, summary
    assert summary["coverage"] >= 0.85, summary
