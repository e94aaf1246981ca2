"""The bundled scenario library parses and fits its worlds; a broken file is refused with its
line; the walker's stop rule; the walker, the table and clearance in the pure Simulator; the
table_5_5 box comes at 60 s and goes once passed."""

from __future__ import annotations

import math

import pytest
from simkit import run

from services.sim.config import SimConfig
from services.sim.scenario import known_scenarios, load_scenario, parse_scenario
from services.sim.simulator import Simulator
from services.sim.walker import WalkerState, WalkSpec, blocked, step_walker
from services.sim.world import Obstacle, WorldError, load_world

LIGHT = SimConfig(lidar_channels=16, lidar_columns=256)
HALF = (0.40, 0.42)  # the Panther's footprint half extents


def test_the_library_holds_the_four_scenarios():
    assert {"table_5_5", "furniture", "walker", "closed_door"} <= set(known_scenarios())


@pytest.mark.parametrize("name", known_scenarios())
def test_every_bundled_scenario_parses_fits_its_world_and_runs(name):
    scenario = load_scenario(name)
    assert scenario.events and scenario.world
    world = load_world(scenario.world)
    xmin, ymin, xmax, ymax = world.bounds_m
    for obstacle_id, o in scenario.obstacles():
        assert xmin < o.x_m < xmax and ymin < o.y_m < ymax, obstacle_id
        assert not o.mapped
    sim = Simulator(world, LIGHT, scenario)
    ticks = run(sim, 0.0, 0.0, 0.2)
    assert all("could not" not in e for t in ticks for e in t.events)


@pytest.mark.parametrize("text, line, reason", [
    ("events:\n  - at_s: 1\n    add: {id: a, shape: box, x: 1, y: 1, size: [1, 1]}\n",
     2, "a box needs size"),
    ("events:\n  - remove: a\n  - at: 60\n    remove: a\n", 3, "unknown event keys ['at']"),
    ("events:\n  - remove: a\n\n  - add: {shape: box, x: 1, y: 1, size: [1, 1, 1]}\n",
     4, "missing 'id'"),
    ("events:\n  - walk: {id: w, shape: cylinder, radius: 0.2, height: 1, path: [[1, 1]],\n"
     "           speed_mps: 0.7}\n", 2, "path of >= 2"),
    ("events:\n  - walk: {id: w, shape: cylinder, radius: 0.2, height: 1,\n"
     "           path: [[1, 1], [2, 1]], speed_mps: 9}\n", 2, "speed_mps must be in"),
    ("events:\n  - add: {id: a, shape: box, x: 1, y: 1, size: [1, 1, 1]}\n    remove: a\n",
     2, "exactly one of add, remove, walk"),
    ("events:\n  - at_s: 5\n  remove: [\n", 3, "not valid YAML"),
    ("world: indoor_square\nevent:\n  - remove: a\n", 1, "needs a mapping with an 'events'"),
])
def test_a_broken_scenario_is_refused_naming_the_line(text, line, reason):
    with pytest.raises(WorldError) as info:
        parse_scenario(text, where="s.yaml")
    assert f"scenario s.yaml line {line}: " in str(info.value)
    assert reason in str(info.value)


# --- the walker's stop rule (pure) ----------------------------------------------------------

SPEC = WalkSpec(((0.0, 0.0), (4.0, 0.0)), speed_mps=0.5, stop_within_m=0.3)


@pytest.mark.parametrize("robot_pose, stops", [
    ((1.0 + 0.25 + 0.29 + 0.40, 0.0, 0.0), True),  # its rear 0.29 m ahead of the walker's disc
    ((1.0 + 0.25 + 0.31 + 0.40, 0.0, 0.0), False),  # 0.31 m ahead: walks on
    ((1.0 + 0.25 + 0.20 + 0.42, 0.0, math.pi / 2), True),  # turned, its side 0.2 m ahead
    ((1.0, 0.25 + 0.10 + 0.42, 0.0), False),  # right beside it (0.1 m) but not ahead
    ((1.0 - 0.25 - 0.10 - 0.40, 0.0, 0.0), False),  # right behind it
    ((1.0 + 0.25 + 0.10 + 0.40, 0.20 + 0.42, 0.0), True),  # a corner ahead in its way
    ((1.0 + 0.25 + 0.10 + 0.40, 0.30 + 0.42, 0.0), False),  # ... or just clear of its sweep
])
def test_the_walker_stops_only_while_the_robot_is_within_0_3_m_ahead(robot_pose, stops):
    state = WalkerState(1.0, 0.0)
    new = step_walker(SPEC, state, dt_s=0.02, radius_m=0.25, robot_pose=robot_pose,
                      robot_half_m=HALF)
    assert new.stopped is stops
    assert (new.x_m == 1.0) is stops and new.y_m == 0.0
    if not stops:
        assert new.x_m == pytest.approx(1.01)


def test_the_walker_walks_to_the_end_and_back():
    state, far = WalkerState(0.0, 0.0), (50.0, 50.0, 0.0)
    xs = []
    for _ in range(1200):  # 12 s at 0.5 m/s: 0 -> 4 -> 2
        state = step_walker(SPEC, state, dt_s=0.01, radius_m=0.25, robot_pose=far,
                            robot_half_m=HALF)
        xs.append(state.x_m)
    assert max(xs) == pytest.approx(4.0) and xs[-1] == pytest.approx(2.0, abs=0.02)
    assert state.direction == -1 and state.target == 0


def test_blocked_is_the_disc_swept_over_the_stop_distance():
    ahead = dict(radius_m=0.2, robot_half_m=HALF, within_m=0.3)
    assert blocked((0.0, 0.0), (0.0, 1.0), robot_pose=(0.0, 0.2 + 0.3 + 0.42 - 0.01, 0.0),
                   **ahead)
    assert not blocked((0.0, 0.0), (0.0, -1.0),
                       robot_pose=(0.0, 0.2 + 0.3 + 0.42 - 0.01, 0.0), **ahead)


# --- in the simulator -------------------------------------------------------------------------

def test_a_walker_stops_in_front_of_a_parked_robot_and_never_touches_it():
    scenario = parse_scenario(
        "events:\n  - walk: {id: p, shape: cylinder, radius: 0.25, height: 1.7,\n"
        "           path: [[4.5, 1.0], [0.2, 1.0]], speed_mps: 1.0}\n")
    sim = Simulator(load_world("indoor_square"), LIGHT, scenario)  # robot parked at (1, 1)
    ticks = run(sim, 0.0, 0.0, 6.0)
    truth = ticks[-1].messages["ground_truth"]
    _, state = sim.walkers["p"]
    assert state.stopped and truth.collisions == 0
    gap = state.x_m - 0.25 - (1.0 + 0.40)
    assert 0.25 < gap <= 0.3 + 1e-6
    assert truth.clearance_unmapped_m == pytest.approx(gap, abs=0.01)
    walked = [t.messages["true_world"] for t in ticks if "true_world" in t.messages]
    assert 25 <= len(walked) <= 70  # on change at <= 10 Hz while it walks, then 1 Hz
    sim.teleport(3.0, 4.5, 0.0)  # out of its way: it walks on
    run(sim, 0.0, 0.0, 1.0)
    assert sim.walkers["p"][1].x_m < state.x_m - 0.5


def test_clearance_is_measured_from_the_footprint_rectangle():
    sim = Simulator(load_world("indoor_square"), LIGHT)  # robot at (1, 1), facing +x
    sim.add_obstacle("b", Obstacle("box", 2.1, 1.0, 0.0, (0.6, 0.6, 0.6), mapped=False))
    truth = sim.tick().messages["ground_truth"]
    assert truth.clearance_unmapped_m == pytest.approx(0.4, abs=0.005)  # 1.8 - 1.4
    assert truth.clearance_m == pytest.approx(0.4, abs=0.005)  # walls are 0.58 m away
    sim.remove_obstacle("b")
    truth = sim.tick().messages["ground_truth"]
    assert truth.clearance_unmapped_m == 2.0  # nothing unmapped within the range
    assert truth.clearance_m == pytest.approx(0.58, abs=0.005)


def test_the_furniture_table_lets_the_robot_under_its_top_but_not_through_a_leg():
    sim = Simulator(load_world("indoor_square"), LIGHT, load_scenario("furniture"))
    sim.tick()
    listed = dict(sim.unmapped_obstacles())
    assert listed["table_top"].z_m == 0.72 and len(listed) == 8
    world = sim.true_world()
    top = next(p for p in world.obstacles if p.obstacle_id == "table_top")
    assert top.z_m == 0.72 and world.version == sim.true_world_version
    sim.teleport(2.4, 2.6, math.pi / 2)  # under the top, between the legs' rows
    truth = sim.tick().messages["ground_truth"]
    assert truth.clearance_unmapped_m < 0.3 and truth.collisions == 0


def test_table_5_5_box_appears_at_60_s_and_leaves_once_the_robot_passed():
    sim = Simulator(load_world("indoor_square"), SimConfig(lidar_channels=16, lidar_columns=256,
                                                           lidar_hz=1.0),
                    load_scenario("table_5_5"))
    run(sim, 0.0, 0.0, 59.9)
    assert "box1" not in sim.extra
    run(sim, 0.0, 0.0, 0.2)
    assert "box1" in sim.extra and sim.physics.bodies[sim.extra["box1"]].x_m == 3.0
    sim.teleport(2.0, 1.5, 0.0)  # within 2 m of (3, 3): armed
    run(sim, 0.0, 0.0, 0.1)
    assert "box1" in sim.extra
    sim.teleport(5.0, 5.5, 0.0)  # and away again: it goes
    run(sim, 0.0, 0.0, 0.1)
    assert "box1" not in sim.extra


def test_a_remove_waits_for_its_add_that_the_robot_held_up():
    scenario = parse_scenario(
        "events:\n  - at_s: 0.1\n    add: {id: door, shape: box, x: 1.5, y: 1.0, size: [0.2, 1.4, 1]}\n"
        "  - at_s: 0.3\n    remove: door\n")
    sim = Simulator(load_world("indoor_square"), LIGHT, scenario)  # the robot stands there
    ticks = run(sim, 0.0, 0.0, 0.5)
    assert "door" not in sim.extra and not any("could not remove" in e for t in ticks
                                               for e in t.events)
    sim.teleport(4.0, 4.0, 0.0)
    run(sim, 0.0, 0.0, 0.1)  # the door goes in, then out (its remove is overdue)
    assert "door" not in sim.extra
    events = [e for t in run(sim, 0.0, 0.0, 0.1) for e in t.events]
    assert events == []
