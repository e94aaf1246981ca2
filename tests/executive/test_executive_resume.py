"""The executive core's mission checkpoint, pure (no bus): when it is written, and a core built on
it taking the mission up again — running or paused as it was, the plan it was executing from the
checkpoint's waypoint under the same goal ids, the tracker's coverage kept — or starting idle
when told ``fresh``, when the checkpoint is corrupt (moved aside) or of another map."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from test_executive_core import NO_PLAN, Robot, of, plan

from common import messages as m
from services.executive import checkpoint
from services.executive.config import ExecutiveConfig


def started(tmp_path, plans, *, goals: int = 0, **start) -> Robot:
    """A robot on a checkpoint in ``tmp_path`` whose mission has reached ``goals`` goals (goal
    by goal, unless ``start`` says otherwise)."""
    start.setdefault("execution", "waypoints")
    robot = Robot(plans, checkpoint_path=tmp_path / "cp.json")
    robot.command("start", mission_id="k", **start)
    robot.reach_goals = False
    robot.tick(2)  # the area, the plan, the first goal
    robot.reach_goals = True
    while robot.command("status").waypoints_reached < goals:
        robot.tick()
    robot.reach_goals = False
    robot.tick()
    return robot


def restarted(tmp_path, plans, robot: Robot, cfg: ExecutiveConfig | None = None) -> Robot:
    """A new core on the same checkpoint, its clock going on from the old one's."""
    return Robot(plans, cfg, checkpoint_path=tmp_path / "cp.json", t0=robot.t)


def test_a_restarted_core_goes_on_with_the_plan_at_the_checkpointed_waypoint(tmp_path):
    robot = started(tmp_path, [plan(6)], goals=3)
    before = robot.command("status")
    assert before.waypoint_index == 3 and before.plans == 1
    sent_before = [g.goal_id for g in of(robot.out, "goal")]
    robot.core.close()  # as on SIGTERM; a SIGKILL keeps the last periodic one (tested below)

    again = restarted(tmp_path, [NO_PLAN], robot)
    state = again.command("status")
    assert state.mission_state is m.MissionState.RUNNING and state.mission_id == "k"
    assert (state.section, state.plans, state.waypoint_index, state.waypoints_reached) == \
        (0, 1, 3, 3)
    assert "resumed from the checkpoint" in state.message
    out = again.tick()
    assert of(out, "area")[0].mission_id == "k"
    assert [g.goal_id for g in of(out, "goal")] == [sent_before[-1]]  # the same goal, same id
    final = again.run_until_finished()
    assert final.mission_state is m.MissionState.SUCCEEDED
    assert final.waypoints_reached == 6 and final.plans == 1
    assert again.requests.asked("coverage_cmd")[0].action == m.CoverageAction.UNCOVERED  # no reset
    assert len(again.requests.asked("coverage_plan")) == 1  # the replan after the plan's end


def test_a_sigkill_loses_at_most_the_checkpoint_interval(tmp_path):
    robot = started(tmp_path, [plan(400)])
    robot.reach_goals = True
    robot.tick(100)  # 12.5 s of sim, a goal reached every other tick: no plan or section change
    reached = robot.command("status").waypoints_reached
    # no close(): what is on disk is the last periodic checkpoint
    again = restarted(tmp_path, [], robot)
    resumed = again.command("status").waypoints_reached
    interval_s = ExecutiveConfig().checkpoint_interval_s
    assert 0 < resumed and reached - resumed <= interval_s / 0.125 / 2 + 1  # a goal per 2 ticks


def test_the_checkpoint_is_written_at_each_plan_and_every_interval(tmp_path, monkeypatch):
    written: list[tuple[float, str, int]] = []
    real = checkpoint.save

    def recording(path, cp):
        written.append((cp.stamp, cp.state.value, cp.mission.plans))
        real(path, cp)

    monkeypatch.setattr(checkpoint, "save", recording)
    robot = Robot([plan(60), plan(3), NO_PLAN], checkpoint_path=tmp_path / "cp.json")
    robot.command("start", mission_id="w")
    robot.run_until_finished(ticks=400)
    stamps = [t for t, _, _ in written]
    assert written[0] == (0.0, "running", 0)  # at the start
    for k, path in enumerate(of(robot.out, "plan")):  # and at the tick each plan came
        assert (path.stamp, "running", k + 1) in written
    assert max(np.diff(stamps)) <= ExecutiveConfig().checkpoint_interval_s + 0.125
    assert written[-1][1] == "succeeded"
    doc = json.loads((tmp_path / "cp.json").read_text())
    assert doc["format"] == checkpoint.FORMAT and doc["version"] == checkpoint.VERSION
    assert doc["mission"]["state"] == "succeeded" and doc["mission"]["mission_id"] == "w"


def test_a_resumed_wall_lane_plan_is_driven_on_not_dropped_before_the_planner_speaks(tmp_path):
    """The restarted executive has heard no local planner yet: it goes on with what the
    checkpoint says of the one that answered last (it reverses), not with "assume it cannot"."""
    robot = Robot([plan(2), plan(6), NO_PLAN], checkpoint_path=tmp_path / "cp.json")
    robot.reverses = True
    robot.command("start", mission_id="wl")
    while len(robot.requests.asked("coverage_plan")) < 2:  # the first plan's two goals
        robot.tick()
    assert robot.requests.asked("coverage_plan")[1].algorithm == "wall_lanes"
    while robot.command("status").waypoints_reached < 4:  # two of the six wall-lane goals
        robot.tick()
    robot.reach_goals = False
    robot.tick()
    before = robot.command("status")
    assert before.plans == 2 and before.waypoint_index == 2
    robot.core.close()
    again = restarted(tmp_path, [NO_PLAN], robot)
    again.reverses = True
    goals = of(again.tick(), "goal")
    lanes = plan(6).poses
    assert [(g.x_m, g.y_m) for g in goals] == [tuple(lanes[2, :2])]
    assert "dropped" not in again.command("status").message
    final = again.run_until_finished()
    assert final.waypoints_reached == 2 + 6 and final.waypoints_failed == 0


def test_a_paused_mission_is_restored_paused_and_its_resume_goes_on_under_new_ids(tmp_path):
    robot = started(tmp_path, [plan(5)], goals=2)
    last = of(robot.out, "goal")[-1]
    robot.command("pause")
    again = restarted(tmp_path, [NO_PLAN], robot)
    assert again.command("status").mission_state is m.MissionState.PAUSED
    assert of(again.tick(5), "goal") == []
    assert again.command("resume").mission_state is m.MissionState.RUNNING
    assert [g.goal_id for g in of(again.tick(), "goal")] == [f"{last.goal_id}r1"]
    assert again.run_until_finished().waypoints_reached == 5


def test_a_finished_mission_is_shown_but_not_run_again(tmp_path):
    robot = Robot([plan(2), NO_PLAN], checkpoint_path=tmp_path / "cp.json")
    robot.command("start", mission_id="done")
    robot.run_until_finished()
    again = restarted(tmp_path, [], robot)
    state = again.command("status")
    assert state.mission_state is m.MissionState.SUCCEEDED and state.mission_id == "done"
    assert {n for n, _ in again.tick(10)} == {"executive_state"}
    assert again.command("cancel").message == "cannot 'cancel' while succeeded"
    assert again.command("start", mission_id="next").mission_state is m.MissionState.RUNNING


def test_fresh_starts_idle_and_the_next_start_overwrites_the_checkpoint(tmp_path):
    robot = started(tmp_path, [plan(5)], goals=1)
    robot.core.close()
    fresh = restarted(tmp_path, [plan(2)], robot, ExecutiveConfig(fresh=True))
    assert fresh.command("status").mission_state is m.MissionState.IDLE
    assert fresh.command("start", mission_id="new").mission_state is m.MissionState.RUNNING
    assert json.loads((tmp_path / "cp.json").read_text())["mission"]["mission_id"] == "new"


@pytest.mark.parametrize("damage", [
    lambda text: text[: len(text) // 2],  # cut short (a write torn by a crash, were it not atomic)
    lambda text: "\x00garbage",
    lambda text: text.replace('"version": 1', '"version": 99'),
    lambda text: text.replace('"waypoint": 1', '"waypoint": 999'),
], ids=["truncated", "garbage", "other_version", "waypoint_past_the_plan"])
def test_a_corrupt_checkpoint_is_moved_aside_and_the_executive_starts_idle(tmp_path, caplog, damage):
    robot = started(tmp_path, [plan(5)], goals=1)
    robot.core.close()
    path = tmp_path / "cp.json"
    path.write_text(damage(path.read_text()))
    with caplog.at_level(logging.WARNING, "covnav.executive"):
        again = restarted(tmp_path, [plan(2), NO_PLAN], robot)
    assert again.command("status").mission_state is m.MissionState.IDLE
    assert not path.exists() and (tmp_path / "cp.json.corrupt").exists()
    assert any("corrupt checkpoint" in r.message for r in caplog.records)
    assert again.command("start", mission_id="after").mission_state is m.MissionState.RUNNING
    assert again.run_until_finished().mission_state is m.MissionState.SUCCEEDED


def test_a_checkpoint_of_another_map_is_left_alone(tmp_path, caplog):
    robot = started(tmp_path, [plan(5)], goals=1)
    robot.core.close()
    path = tmp_path / "cp.json"
    doc = json.loads(path.read_text())
    doc["map"]["free_crc32"] += 1
    path.write_text(json.dumps(doc))
    with caplog.at_level(logging.WARNING, "covnav.executive"):
        again = restarted(tmp_path, [], robot)
    assert again.command("status").mission_state is m.MissionState.IDLE
    assert path.exists() and any("another map" in r.message for r in caplog.records)


def test_a_start_that_keeps_the_coverage_asks_the_tracker_to_keep_it(tmp_path):
    robot = Robot([plan(2)])
    robot.command("start", mission_id="kc", keep_coverage=True)
    reset = robot.requests.asked("coverage_cmd")[0]
    assert reset.action == m.CoverageAction.RESET and reset.keep_covered
    plain = Robot([plan(2)])
    plain.command("start", mission_id="p")
    assert not plain.requests.asked("coverage_cmd")[0].keep_covered


def test_the_execution_is_chosen_per_mission_and_kept_in_the_checkpoint(tmp_path):
    robot = started(tmp_path, [plan(12)], goals=0, execution="continuous")
    assert of(robot.out, "goal")[0].ahead  # continuous: the goal carries the window
    robot.core.close()
    again = restarted(tmp_path, [], robot)
    assert of(again.tick(), "goal")[0].ahead
    refused = Robot([plan(2)]).command("start", mission_id="x", execution="teleport")
    assert refused.mission_state is m.MissionState.IDLE and "execution must be" in refused.message
