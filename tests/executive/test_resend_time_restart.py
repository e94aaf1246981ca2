"""The goal re-send follows sim time back when the sim restarts: an unanswered goal is sent
again at once instead of when the new time reaches the old send time plus the period."""

from __future__ import annotations

from test_tree import FakePorts, plan

from services.executive.config import ExecutiveConfig
from services.executive.tree import Mission, create_root


def test_an_unanswered_goal_is_re_sent_after_time_goes_back():
    ports = FakePorts([plan(3)], silent_goals=100)
    root = create_root(ExecutiveConfig(), Mission("m", "boustrophedon", 1), ports)
    ports.t = 500.0
    for _ in range(5):
        ports.t += 0.1
        root.tick_once()
    sent = len(ports.sent)
    assert sent >= 1
    ports.t = 0.1  # the sim restarted
    root.tick_once()
    assert len(ports.sent) == sent + 1 and ports.sent[-1].goal_id == ports.sent[0].goal_id
