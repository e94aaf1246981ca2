"""``covnav mission`` without a bus: bad commands and options are usage errors (exit 2) before
any session opens; the progress line and bar; the reporter's log and terminal modes; the JSON
state; and ``follow`` (shared with ``covnav demo``) on a fake node: to the mission's end, to a
wall-clock limit (canceling or not), and when the executive shows another mission."""

from __future__ import annotations

import io
import json
from collections.abc import Iterator

import pytest

from common import messages as m
from common.cli import main
from common.mission_cli import Reporter, follow, progress_bar, progress_line, state_json


@pytest.mark.parametrize("argv", [
    ["mission"], ["mission", "stop"], ["mission", "start", "--algorithm", "zigzag"],
    ["mission", "start", "--sections", "0"], ["mission", "start", "--region", "1,2"],
    ["mission", "start", "--local-planner", "dwa"], ["mission", "pause", "--follow"],
    ["mission", "status", "--timeout", "-1"], ["mission", "status", "--bogus"],
])
def test_a_bad_command_or_option_is_a_usage_error(argv, capsys):
    with pytest.raises(SystemExit) as exited:
        main(argv)
    assert exited.value.code == 2
    assert "usage: covnav mission" in capsys.readouterr().err


def state(t: float = 12.5, mission_state: m.MissionState = m.MissionState.RUNNING,
          mission_id: str = "m1", **kw) -> m.ExecutiveState:
    return m.ExecutiveState(stamp=t, mission_id=mission_id, mission_state=mission_state, section=0,
                            sections_total=2, plans=3, waypoints_reached=7, waypoints_total=40,
                            **kw)


def progress(fraction: float, mission_id: str = "m1") -> m.CoverageProgress:
    return m.CoverageProgress(stamp=1.0, fraction=fraction, mission_id=mission_id)


def test_the_progress_line_has_the_demo_fields_and_a_bar():
    assert progress_bar(0.0, 10) == "[----------]" and progress_bar(0.42, 10) == "[####------]"
    assert progress_bar(1.7, 4) == "[####]"
    line = progress_line(state(), progress(0.5))
    assert line == ("t=   12.5s sim  running  section 1/2  plan 3  waypoints 7/40 reached  "
                    "coverage 0.500 [" + "#" * 12 + "-" * 12 + "]")
    assert "coverage 0.000" in progress_line(state(), None)


def test_the_reporter_logs_a_line_per_interval_or_redraws_one_on_a_terminal():
    log = io.StringIO()
    report = Reporter(log, "demo", every_s=3600.0, live=False)
    report.update(state(1.0), None)
    report.update(state(2.0), None)  # within the interval: not printed
    report.say("timeout after 5 s wall; canceling")
    assert log.getvalue().splitlines()[0].startswith("demo: t=    1.0s sim  running")
    assert log.getvalue().splitlines()[1:] == ["demo: timeout after 5 s wall; canceling"]
    tty = io.StringIO()
    live = Reporter(tty, "mission m1", live=True)
    live.update(state(1.0), progress(0.1))
    live.close(state(9.0, m.MissionState.SUCCEEDED), progress(1.0))
    text = tty.getvalue()
    assert text.startswith("\rmission m1: t=    1.0s") and text.endswith("\n")
    assert text.count("\n") == 1 and "succeeded" in text and "[" + "#" * 24 + "]" in text


def test_the_json_state_is_plain_json_with_the_tracker_figure():
    st = state(sections_given_up=[m.GivenUpSection(section=1, reason=m.SectionGiveUp.PLAN_CAP)],
               waypoints_failed_by_reason={m.GoalFailure.TIMED_OUT: 2})
    doc = json.loads(json.dumps(state_json(st, progress(0.25))))
    assert doc["mission_state"] == "running" and doc["mission_id"] == "m1"
    assert doc["sections_given_up"][0]["reason"] == "plan_cap"
    assert doc["waypoints_failed_by_reason"] == {"timed_out": 2}
    assert doc["coverage_tracker"] == 0.25 and state_json(st, None)["coverage_tracker"] is None


class FakeNode:
    """The Node ``follow`` uses: subscriptions the test feeds, and the mission queryable."""

    def __init__(self) -> None:
        self.sinks: dict[str, object] = {}
        self.asked: list[m.MissionCommand] = []

    def subscribe(self, name, sink):
        self.sinks[name] = sink
        return sink

    def put(self, name: str, msg: m.Message) -> None:
        self.sinks[name].put(msg)

    def request(self, name, msg, *, timeout_s):
        self.asked.append(msg)
        return state(99.0, m.MissionState.CANCELED)

    def expr(self, name: str) -> str:
        return f"covnav/r1/{name}"


def scripted(node: FakeNode, states: list[m.ExecutiveState]) -> Iterator[None]:
    for st in states:
        node.put("executive_state", st)
        node.put("progress", progress(st.stamp / 100, st.mission_id))
        yield
    while True:
        yield


def test_follow_reports_until_the_mission_ends():
    node, log = FakeNode(), io.StringIO()
    feed = scripted(node, [state(1.0), state(2.0), state(30.0, m.MissionState.SUCCEEDED)])
    followed = follow(node, "m1", Reporter(log, "mission m1", every_s=0.0, live=False),
                      on_poll=lambda: next(feed))
    assert followed.final is not None and followed.final.mission_state is m.MissionState.SUCCEEDED
    assert followed.progress is not None and followed.progress.fraction == pytest.approx(0.3)
    assert not (followed.timed_out or followed.lost) and node.asked == []
    assert log.getvalue().count("mission m1: t=") >= 1


@pytest.mark.parametrize("cancel", [True, False])
def test_follow_stops_at_its_wall_limit_and_cancels_when_told(cancel):
    node, log = FakeNode(), io.StringIO()
    feed = scripted(node, [state(1.0)])
    followed = follow(node, "m1", Reporter(log, "demo", live=False), timeout_s=0.3,
                      cancel_on_timeout=cancel, on_poll=lambda: next(feed))
    assert followed.timed_out
    if cancel:
        assert [c.command for c in node.asked] == [m.MissionAction.CANCEL]
        assert followed.final is not None and followed.final.mission_state is m.MissionState.CANCELED
        assert "demo: timeout after 0 s wall; canceling" in log.getvalue()
    else:
        assert node.asked == [] and "the mission goes on" in log.getvalue()


def test_follow_gives_up_when_the_executive_shows_another_mission(monkeypatch):
    monkeypatch.setattr("common.mission_cli.LOST_AFTER_S", 0.3)
    node, log = FakeNode(), io.StringIO()
    feed = scripted(node, [state(1.0), state(2.0, mission_id="other")])
    followed = follow(node, "m1", Reporter(log, "mission m1", live=False),
                      on_poll=lambda: next(feed))
    assert followed.lost and followed.final is not None and followed.final.mission_id == "other"
    assert "not m1: stopped following" in log.getvalue()


def test_follow_hands_on_what_its_poll_raises():
    node = FakeNode()

    def died() -> None:
        raise RuntimeError("services died: {'sim': -9}")

    with pytest.raises(RuntimeError, match="services died"):
        follow(node, "m1", Reporter(io.StringIO(), "demo", live=False), on_poll=died)
