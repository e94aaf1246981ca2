"""Same seed -> identical streams; scripted obstacle events; unmapped obstacles through the pure
Simulator; bad obstacle and command input leaves the simulator unchanged and running."""

import math
from pathlib import Path

import numpy as np
import pytest
from simkit import run, simulator

from common import messages as m
from services.sim.config import SimConfig
from services.sim.scenario import load_scenario
from services.sim.simulator import CommandError, ObstacleError, Simulator
from services.sim.world import Obstacle, WorldError, load_world

BOX = Obstacle("box", 3.0, 1.0, 0.0, (0.6, 0.6, 0.6), mapped=False)


def _stream(seed: int) -> list[bytes]:
    sim = simulator(load_world("indoor_square"), seed=seed, lidar_channels=16)
    out = []
    for k in range(100):
        sim.set_command(0.6, 0.8 * math.sin(k / 10))
        if k == 30:
            sim.add_obstacle("b", BOX)
        tick = sim.tick()
        out += [m.encode(tick.messages[name]) for name in sorted(tick.messages)]
    return out


def test_same_seed_gives_identical_streams_and_another_seed_does_not():
    a, b, c = _stream(7), _stream(7), _stream(8)
    # 100 x (odom, ground truth), 20 lidar, 3 initial-pose hints, 4 true worlds (first tick,
    # the add, t = 1 and 2 s)
    assert len(a) == len(b) == 227
    assert a == b
    assert a != c


def _points_near(sim: Simulator, x_m: float, y_m: float, radius_m: float) -> int:
    msg = sim.scan()
    sensor, yaw = sim.physics.sensor_pose()
    c, s = math.cos(yaw), math.sin(yaw)
    px = sensor[0] + c * msg.points[:, 0] - s * msg.points[:, 1]
    py = sensor[1] + s * msg.points[:, 0] + c * msg.points[:, 1]
    pz = sensor[2] + msg.points[:, 2]
    body = (np.abs(msg.points[:, 0]) < 0.45) & (np.abs(msg.points[:, 1]) < 0.47)  # self-view
    return int(np.sum((np.hypot(px - x_m, py - y_m) < radius_m) & (pz > 0.1) & ~body))


def test_obstacle_added_is_seen_and_blocks_then_removed_is_gone():
    sim = simulator(load_world("indoor_square"), lidar_channels=32, lidar_columns=512)
    assert _points_near(sim, 3.0, 1.0, 0.5) == 0
    sim.add_obstacle("b", BOX)
    assert _points_near(sim, 3.0, 1.0, 0.5) > 50
    ticks = run(sim, 1.0, 0.0, 4.0)
    gt = ticks[-1].messages["ground_truth"]
    assert gt.collisions == 1 and gt.x_m + 0.40 < 2.7 + 0.01  # stopped at the box's face
    sim.remove_obstacle("b")
    assert _points_near(sim, 3.0, 1.0, 0.5) == 0
    with pytest.raises(ObstacleError, match="no unmapped obstacle"):
        sim.remove_obstacle("b")


def test_scenario_adds_at_time_and_removes_after_the_robot_passed(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("events:\n"
                    "  - at_s: 1.0\n"
                    "    add: {id: box1, shape: box, x: 3.0, y: 2.5, size: [0.6, 0.6, 0.6]}\n"
                    "  - remove: box1\n"
                    "    passed_within_m: 2.0\n")
    sim = Simulator(load_world("indoor_square"), SimConfig(), load_scenario(path))
    run(sim, 0.0, 0.0, 0.9)
    assert "box1" not in sim.extra
    run(sim, 0.0, 0.0, 0.2)
    assert "box1" in sim.extra  # at t = 1 s
    run(sim, 1.0, 0.0, 2.5)  # passes within 2 m of (3, 2.5) heading along y = 1
    assert "box1" in sim.extra
    run(sim, 1.0, 0.0, 1.5)  # ... and is farther than 2 m again
    assert "box1" not in sim.extra


def test_bundled_table_5_5_scenario_loads_by_name_and_by_path():
    scenario = load_scenario("table_5_5")
    assert [e.obstacle_id for e in scenario.events] == ["box1", "box1"]
    assert scenario.events[0].at_s == 60.0 and scenario.events[1].passed_within_m == 2.0
    by_path = load_scenario(Path(__file__).parents[2] / "services/sim/scenarios/table_5_5.yaml")
    assert [(e.obstacle_id, e.at_s) for e in by_path.events] == [("box1", 60.0), ("box1", 0.0)]


def test_unknown_scenario_name_lists_the_bundled_ones():
    with pytest.raises(WorldError, match=r"unknown scenario 'no_such' \(known: closed_door, "
                       r"furniture, table_5_5, walker"):
        load_scenario("no_such")


def test_malformed_scenario_is_a_clear_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("events:\n  - at_s: -3\n    remove: x\n")
    with pytest.raises(WorldError, match="finite and >= 0"):
        load_scenario(path)


@pytest.mark.parametrize("obstacle, reason", [
    (Obstacle("box", math.nan, 1.0, 0.0, (0.6, 0.6, 0.6)), "finite"),
    (Obstacle("box", 30.0, 1.0, 0.0, (0.6, 0.6, 0.6)), "outside the world"),
    (Obstacle("box", 3.0, 1.0, 0.0, (0.6, 0.6)), "needs 3 sizes"),
    (Obstacle("box", 3.0, 1.0, 0.0, (0.6, 0.6, 1e6)), "needs 3 sizes"),
    (Obstacle("cone", 3.0, 1.0, 0.0, (0.6,)), "unknown shape"),
    (Obstacle("cylinder", 1.3, 1.0, 0.0, (0.3, 1.0)), "overlap the robot"),
])
def test_bad_obstacles_are_refused_and_change_nothing(obstacle, reason):
    sim = simulator(load_world("indoor_square"))
    before = len(sim.scene)
    with pytest.raises(ObstacleError, match=reason):
        sim.add_obstacle("x", obstacle)
    assert len(sim.scene) == before and not sim.extra
    assert sim.tick().stamp > 0


@pytest.mark.parametrize("v, w", [(math.nan, 0.0), (0.0, math.inf), (1e3, 0.0), (0.0, -50.0)])
def test_bad_commands_are_refused_and_the_last_good_one_stays(v, w):
    sim = simulator(load_world("indoor_square"))
    sim.set_command(0.3, 0.0)
    with pytest.raises(CommandError):
        sim.set_command(v, w)
    assert sim.physics.cmd == (0.3, 0.0)
    run_ticks = [sim.tick() for _ in range(50)]
    assert run_ticks[-1].messages["ground_truth"].x_m > 1.1


def test_scenario_add_refused_under_the_robot_is_retried_once_it_left(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("events:\n"
                    "  - at_s: 0.5\n"
                    "    add: {id: here, shape: box, x: 1.5, y: 1.0, size: [0.4, 0.4, 0.4]}\n")
    sim = Simulator(load_world("indoor_square"), SimConfig(lidar_channels=16),
                    load_scenario(path))
    ticks = run(sim, 0.0, 0.0, 1.0)
    assert "here" not in sim.extra
    assert sum(len(t.events) for t in ticks) == 1 and "retrying" in ticks[25].events[0]
    run(sim, 1.0, 0.0, 3.0)  # drives over the spot and on; the box appears behind it
    assert "here" in sim.extra
