"""Continuous execution end to end (`covnav demo --execution continuous`), on a 3 m × 3 m corner
of indoor_square to keep it short, and under the garbage barrage of issue #21
(``bench/barrage.py``: every key flooded with payloads that must be refused, garbage sent to every
queryable, every second): the mission succeeds without a collision, the waypoints the local
planner drove through count as reached, no service dies, and each refusal is logged at most once
per key per second."""

from __future__ import annotations

import pytest

from bench.barrage import mission_under_barrage
from common.demo import DemoOptions

pytestmark = pytest.mark.e2e


def test_a_continuous_mission_under_a_barrage_covers_its_area_without_collisions():
    opts = DemoOptions(execution="continuous", region=((0.0, 0.0), (3.0, 0.0), (3.0, 3.0),
                                                        (0.0, 3.0)), timeout_s=600.0)
    outcome, log, summary = mission_under_barrage(opts, period_s=1.0, seed=0)
    assert summary["execution"] == "continuous"
    assert summary["waypoints_reached"] > 0.8 * summary["waypoints_total"], summary
    assert summary["outside_region_fraction"] == 0.0, summary
    assert outcome["mission_state"] == "succeeded" and outcome["collisions"] == 0, outcome
    assert outcome["coverage_true"] >= 0.90, outcome
    assert not outcome["services_died"], outcome
    assert outcome["rounds"] >= 10 and outcome["payloads_sent"] > 1000, outcome
    assert outcome["max_drop_lines_per_key_per_second"] == 1, outcome  # refused, logged, limited
    assert "Traceback" not in log
