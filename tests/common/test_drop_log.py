"""Rejected payloads are counted one by one but logged at most once per key per second, with how
many came since (a burst of 10,000 gives one line, not 101)."""

from __future__ import annotations

import logging

from common import bus
from common.bus import DropCounter


def test_drops_log_once_per_key_per_second(monkeypatch, caplog):
    now = [100.0]
    monkeypatch.setattr(bus.time, "monotonic", lambda: now[0])
    drops = DropCounter("svc")
    with caplog.at_level(logging.WARNING, logger="covnav.bus"):
        for _ in range(10_000):
            drops.reject("pose", "not msgpack")
        drops.reject("goal", "unknown fields")
        assert drops.counts == {"pose": 10_000, "goal": 1}
        assert len(caplog.records) == 2  # the first of each key
        now[0] += 1.0
        drops.reject("pose", "not msgpack")
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 3
    assert "dropped 10000 more payloads on pose (10001 so far)" in lines[-1]
