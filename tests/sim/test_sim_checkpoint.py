"""The sim's checkpoint (issue #18): the state written atomically and versioned, files that must
not be resumed (corrupt, another version, another world or scenario) moved aside with one
warning, and a restored simulator that goes on where the first one was: the robot, odometry,
collisions, run-time obstacles, walkers and scenario progress, and a clock that goes on forward
under the same epoch (so every other service's time sanity takes it without a reset). The
service's loop is driven through a stand-in Node: no Zenoh."""

from __future__ import annotations

import dataclasses
import json
import logging
import math

import pytest
from simkit import open_world, run, simulator

from common import messages as m
from common import statefile
from common.bus import BusConfig, DropCounter
from common.timesanity import SimTime
from services.sim import checkpoint
from services.sim.config import SimConfig
from services.sim.runner import SimLoop, make_loop
from services.sim.scenario import parse_scenario
from services.sim.simulator import SimState, Simulator
from services.sim.world import Obstacle

SCENARIO = """
events:
  - at_s: 0.5
    add: {id: crate, shape: box, x: -4.0, y: 4.0, size: [0.6, 0.6, 0.6]}
  - walk: {id: person, shape: cylinder, radius: 0.25, height: 1.7,
           path: [[-6.0, -5.0], [6.0, -5.0]], speed_mps: 0.7}
  - at_s: 100
    remove: crate
"""


def scenario_sim(*, with_scenario: bool = True) -> Simulator:
    world = open_world(obstacles=(Obstacle("box", 6.0, 0.0, 0.0, (1.0, 1.0, 1.0)),))
    cfg = SimConfig(lidar_channels=16, lidar_columns=256)
    return Simulator(world, cfg, parse_scenario(SCENARIO) if with_scenario else None)


def driven() -> tuple:
    """A simulator 2 s into a drive with a request's obstacle, its scenario's add fired and its
    person walking; and that state through the file format and back."""
    sim = scenario_sim()
    run(sim, 0.6, 0.3, 1.0)
    sim.add_obstacle("box7", Obstacle("cylinder", 3.0, 3.0, 0.0, (0.3, 1.0), mapped=False))
    run(sim, 0.8, -0.2, 1.0)
    saved = checkpoint.Checkpoint(sim.snapshot(), checkpoint.world_key(sim.world, sim.scenario),
                                  epoch="e1", resume_at_s=sim.sim_t)
    return sim, checkpoint.decode(checkpoint.encode(saved))


def test_a_restored_simulator_is_where_the_first_was_and_goes_on_identically():
    sim, saved = driven()
    again = scenario_sim()
    again.restore(saved.state, clock_s=saved.resume_at_s)
    try:
        assert again.physics.pose() == pytest.approx(sim.physics.pose(), abs=1e-9)
        assert again.physics.wheel_vel == sim.physics.wheel_vel != (0.0, 0.0)
        assert again.odom == sim.odom
        assert again.sim_t == sim.sim_t == pytest.approx(2.0)
        assert again.unmapped_obstacles() == sim.unmapped_obstacles()
        assert [k for k, _ in again.unmapped_obstacles()] == ["person", "crate", "box7"]
        assert again.walkers == sim.walkers
        assert again.scenario is not None and sim.scenario is not None
        assert again.scenario.progress() == sim.scenario.progress()
        assert again.initial_pose == sim.initial_pose
        # the same commands from here: the same messages, noise and the walker included
        first, second = run(sim, 0.5, 0.5, 1.0), run(again, 0.5, 0.5, 1.0)
        for a, b in zip(first, second, strict=True):
            assert a.stamp == pytest.approx(b.stamp, abs=1e-9)
            assert dataclasses.replace(b.messages["odom"], stamp=a.stamp) == a.messages["odom"]
            gt_a, gt_b = a.messages["ground_truth"], b.messages["ground_truth"]
            assert (gt_b.x_m, gt_b.y_m, gt_b.yaw_rad) == pytest.approx(
                (gt_a.x_m, gt_a.y_m, gt_a.yaw_rad), abs=1e-9)
        assert again.walkers == sim.walkers
    finally:
        sim.close()
        again.close()


def test_a_restored_clock_goes_on_from_the_given_time_and_the_events_due_fire():
    sim, saved = driven()
    sim.close()
    state = dataclasses.replace(saved.state, obstacles=tuple(
        (k, o) for k, o in saved.state.obstacles if k != "crate"))
    again = scenario_sim()
    assert again.scenario is not None
    fired = list(state.scenario.fired)  # the crate's add had not fired yet
    again.restore(dataclasses.replace(state, scenario=dataclasses.replace(
        state.scenario, fired=(False, *fired[1:]))), clock_s=state.sim_t_s + 3.0)
    try:
        tick = again.tick()
        assert tick.stamp == pytest.approx(state.sim_t_s + 3.0 + again.tick_s)
        assert tick.events == ("added crate",)
        assert tick.messages["true_world"].version > state.true_world_version
        with pytest.raises(ValueError, match="not run yet"):
            again.restore(state, clock_s=state.sim_t_s)
    finally:
        again.close()


@pytest.mark.parametrize(("change", "problem"), [
    (lambda s: dataclasses.replace(s, walkers=(("ghost", *s.walkers[0][1:]),)),
     "a walker is none of the obstacles"),
    (lambda s: dataclasses.replace(s, scenario=None), "scenario progress of None events"),
    (lambda s: dataclasses.replace(s, robot_in_map=(99.0, 0.0, 0.0)), "outside the world"),
    (lambda s: dataclasses.replace(s, rng_state={"bit_generator": "MT19937"}), "noise generator"),
])
def test_a_state_that_does_not_fit_is_refused_and_changes_nothing(change, problem):
    sim, saved = driven()
    sim.close()
    state: SimState = change(saved.state)
    again = scenario_sim()
    try:
        assert problem in again.state_problem(state)
        with pytest.raises(ValueError, match=problem.split(" of")[0]):
            again.restore(state, clock_s=state.sim_t_s)
        assert again.sim_t == 0.0 and not again.extra
    finally:
        again.close()


# --- the file -------------------------------------------------------------------------------------

def test_the_checkpoint_is_written_atomically_and_names_its_format_and_version(tmp_path,
                                                                               monkeypatch):
    sim, saved = driven()
    path = tmp_path / "ck" / "sim.json"
    checkpoint.save(path, saved)
    doc = json.loads(path.read_text())
    assert (doc["format"], doc["version"]) == (checkpoint.FORMAT, checkpoint.VERSION)
    assert doc["stamp"] == pytest.approx(2.0) and [o["id"] for o in doc["obstacles"]] == \
        ["person", "crate", "box7"]
    assert list(path.parent.iterdir()) == [path]  # no temp file left behind

    def dies(*_args):
        raise OSError("killed before the rename")

    monkeypatch.setattr(statefile.os, "replace", dies)
    later = dataclasses.replace(saved, state=dataclasses.replace(saved.state, sim_t_s=9.0),
                                resume_at_s=9.0)
    with pytest.raises(OSError):
        checkpoint.save(path, later)
    assert checkpoint.decode(path.read_bytes()).state.sim_t_s == pytest.approx(2.0)
    assert checkpoint.load(path, scenario_sim()) is not None  # the previous one, whole
    sim.close()


@pytest.mark.parametrize(("content", "suffix", "says"), [
    (b'{"format": "covnav-sim-checkpoint", "ver', ".corrupt", "it cannot be read (JSONDecode"),
    (None, ".corrupt", "version 99, this build reads 1"),
    (b'{"format": "covnav-executive-checkpoint", "version": 1}', ".corrupt", "not a covnav-sim"),
])
def test_a_corrupt_or_unknown_checkpoint_is_moved_aside_with_one_warning(tmp_path, caplog,
                                                                         content, suffix, says):
    sim, saved = driven()
    sim.close()
    path = tmp_path / "sim.json"
    if content is None:
        doc = json.loads(checkpoint.encode(saved))
        content = json.dumps({**doc, "version": 99}).encode()
    path.write_bytes(content)
    fresh = scenario_sim()
    with caplog.at_level(logging.WARNING, logger="covnav.sim"):
        assert checkpoint.load(path, fresh) is None
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and says in warnings[0] and "starting fresh" in warnings[0]
    assert not path.exists() and (tmp_path / f"sim.json{suffix}").read_bytes() == content
    assert fresh.sim_t == 0.0 and not fresh.extra
    fresh.close()


def test_a_checkpoint_of_another_world_or_scenario_is_moved_aside(tmp_path, caplog):
    sim, saved = driven()
    sim.close()
    path = tmp_path / "sim.json"
    for other in (simulator(open_world()), scenario_sim(with_scenario=False)):
        checkpoint.save(path, saved)
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="covnav.sim"):
            assert checkpoint.load(path, other) is None
        assert "of another world or scenario" in caplog.records[-1].getMessage()
        assert not path.exists() and (tmp_path / "sim.json.other_world").is_file()
        other.close()


# --- the service's loop, on a stand-in Node ----------------------------------------------------

class Recorder:
    def __init__(self, name: str, sent: list) -> None:
        self.name, self.sent = name, sent

    def put(self, msg: m.Message) -> None:
        self.sent.append((self.name, msg))


class NoQueries:
    def poll(self, handler, on_invalid, timeout_s: float = 0.0) -> int:
        return 0


class StandInNode:
    """What SimLoop uses of a Node: publishers that record, queryables nobody asks."""

    def __init__(self) -> None:
        self.bus = BusConfig(robot="r1")
        self.drops = DropCounter("sim")
        self.sent: list[tuple[str, m.Message]] = []

    def subscribe(self, name, sink, accept=None, *, check_stamps=True):
        return sink

    def publisher(self, name: str) -> Recorder:
        return Recorder(name, self.sent)

    def queryable(self, name: str) -> NoQueries:
        return NoQueries()

    def clocks(self) -> list[m.Clock]:
        return [msg for name, msg in self.sent if name == "clock"]

    def truth(self) -> m.GroundTruth:
        return [msg for name, msg in self.sent if name == "ground_truth"][-1]


def sim_loop(tmp_path, **overrides) -> tuple[SimLoop, StandInNode]:
    cfg = SimConfig(world="tiny_room", speed="max", lidar_channels=16, lidar_columns=256,
                    max_control_lag_s=0.0, map_dir=str(tmp_path / "maps"),
                    checkpoint_path=str(tmp_path / "sim_{robot}.json"), **overrides)
    node = StandInNode()
    return make_loop(node, cfg), node  # type: ignore[arg-type]


def drive(loop: SimLoop, v_mps: float, w_radps: float, seconds: float) -> None:
    end_s = loop.sim.sim_t + seconds
    while loop.sim.sim_t < end_s - 1e-9:
        loop.cmd.put(m.CmdVel(stamp=loop.sim.sim_t, v_mps=v_mps, w_radps=w_radps))
        loop.step(0.0)


def test_a_killed_sim_goes_on_from_its_last_checkpoint_and_its_clock_goes_forward(tmp_path):
    loop, node = sim_loop(tmp_path)
    drive(loop, 0.5, 0.2, 2.0)
    loop.sim.add_obstacle("chair", Obstacle("box", 4.5, 3.5, 0.0, (0.5, 0.5, 0.8), mapped=False))
    drive(loop, 0.5, 0.0, 1.0)
    drive(loop, 0.0, 0.0, 1.5)  # stopped by t = 4.5: the 4.0 s checkpoint is where it stands
    path = tmp_path / "sim_r1.json"
    doc = json.loads(path.read_text())
    assert doc["stamp"] == pytest.approx(4.0) and doc["clock"]["resume_at_s"] == pytest.approx(6.02)
    at_checkpoint = (doc["robot"]["x_m"], doc["robot"]["y_m"], doc["robot"]["yaw_rad"])
    drive(loop, 0.0, 0.0, 1.4)  # t = 5.9, not checkpointed since 4.0; then SIGKILL (no close)
    before = node.clocks()
    loop.sim.close()

    again, node2 = sim_loop(tmp_path)
    drive(again, 0.0, 0.0, 0.1)
    gt = node2.truth()
    assert (gt.x_m, gt.y_m, gt.yaw_rad) == pytest.approx(at_checkpoint, abs=1e-6)
    assert math.hypot(gt.x_m - 2.0, gt.y_m - 2.0) > 1.0  # not back at the world's start
    assert [k for k, _ in again.sim.unmapped_obstacles()] == ["chair"]
    assert again.sim.initial_pose is not None and again.sim.initial_pose.x_m == 2.0
    clocks = node2.clocks()
    assert clocks[0].epoch == before[-1].epoch
    assert clocks[0].stamp == pytest.approx(6.04) and clocks[0].stamp > before[-1].stamp
    time = SimTime()  # what every other service makes of it: time goes on, no reset
    verdicts = [time.on_clock(c.stamp, c.epoch) for c in before + clocks]
    assert all(v.accepted and not v.reset for v in verdicts[1:]) and time.restarts == 0

    again.close()  # a clean stop: the next start goes on right after its last stamp
    last = node2.clocks()[-1].stamp
    assert json.loads(path.read_text())["clock"]["resume_at_s"] == pytest.approx(last)
    third, node3 = sim_loop(tmp_path)
    third.step(0.0)
    assert node3.clocks()[0].stamp == pytest.approx(last + third.sim.tick_s)
    third.sim.close()


def test_fresh_ignores_the_checkpoint(tmp_path):
    loop, _node = sim_loop(tmp_path)
    drive(loop, 0.5, 0.0, 2.5)
    loop.close()
    fresh, node = sim_loop(tmp_path, fresh=True)
    fresh.step(0.0)
    gt = node.truth()
    assert (gt.x_m, gt.y_m) == pytest.approx((2.0, 2.0), abs=1e-6)
    assert node.clocks()[0].stamp == pytest.approx(fresh.sim.tick_s)
    assert node.clocks()[0].epoch != json.loads((tmp_path / "sim_r1.json").read_text())[
        "clock"]["epoch"]
    fresh.sim.close()
