"""The simulator's checkpoint: what a restarted sim needs to go on as the robot would, instead of
resetting the world (the base does not teleport home when a process restarts).

One JSON document (``FORMAT``, ``VERSION``), written atomically (``common.statefile``) every
``checkpoint_interval_s`` of sim time and at a clean stop. It holds:

- ``world``: which world and scenario it belongs to (``world_key``: the world's name and a CRC of
  its geometry, a CRC of the scenario's events): a checkpoint of another one is not resumed;
- ``clock``: the sim time of the state (``stamp``), the clock's ``epoch``, and ``resume_at_s``,
  the latest stamp the writing process may publish before it writes again (``stamp`` at a clean
  stop; one interval and one tick later otherwise). A resumed sim keeps the epoch and stamps its
  first tick after ``resume_at_s``, so to every other service its clock simply goes on forward
  (``common.timesanity``), never back;
- ``robot``: the base's pose in the map frame, the motors' speeds, the collision count, whether
  it touches something; ``odom``: the odometry as it read then (so the initial-pose hint and a
  localizer's map_from_odom stay true); ``initial_pose``: the hint, or null once a teleport
  withdrew it;
- ``obstacles``: the unmapped obstacles added at run time (requests and scenario), where they
  stand; ``walkers``: which of them walk, their path and where on it they are; ``scenario``: which
  events fired, which are armed, how often a refused add was retried;
- ``true_world_version`` and ``rng`` (the noise generator's state).

``load`` returns None for no checkpoint; a file that does not parse, is of another format or
version, or does not fit the simulator is *corrupt*, one of another world or scenario is
*another world's*: either is moved aside (``<name>.corrupt`` / ``<name>.other_world``) with one
warning, and None: the sim starts fresh. Pure file I/O, no bus.
"""

from __future__ import annotations

import json
import logging
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from common import messages as m
from common.statefile import decode_versioned, read_if_any, set_aside, write_atomically
from services.sim.odometry import OdomState
from services.sim.scenario import Scenario, ScenarioProgress
from services.sim.simulator import SimState, Simulator
from services.sim.walker import WalkerState, WalkSpec
from services.sim.world import Obstacle, World

log = logging.getLogger("covnav.sim")
FRESH = "starting fresh"  # what a sim does without a checkpoint it can resume

FORMAT = "covnav-sim-checkpoint"
VERSION = 1
OTHER_WORLD_SUFFIX = ".other_world"


class CheckpointError(ValueError):
    """A checkpoint that cannot be read back (corrupt, or of another format or version)."""


@dataclass(frozen=True)
class Checkpoint:
    state: SimState
    world_key: dict[str, Any]
    epoch: str  # the clock's epoch: a resumed sim goes on with it
    resume_at_s: float  # the resumed clock's first tick comes after this


def world_key(world: World, scenario: Scenario | None) -> dict[str, Any]:
    """What identifies the world and scenario a checkpoint belongs to: the world's name, a CRC of
    its bounds, start and obstacles, and a CRC of the scenario's events (0: no scenario)."""
    geometry = repr((world.bounds_m, world.start, world.obstacles))
    events = repr(scenario.events) if scenario is not None else ""
    return {"world": world.name, "world_crc32": zlib.crc32(geometry.encode()),
            "scenario_crc32": zlib.crc32(events.encode()) if events else 0}


def save(path: Path, checkpoint: Checkpoint) -> None:
    """Write ``checkpoint`` to ``path`` atomically (temp file, fsync, rename)."""
    write_atomically(path, encode(checkpoint))


def load(path: Path, sim: Simulator) -> Checkpoint | None:
    """The checkpoint at ``path`` if it fits ``sim`` (its world and scenario; ``sim`` has not run
    yet); None when there is none or it cannot be read, or after moving it aside (see above)."""
    data = read_if_any(path, log, then=FRESH)
    if data is None:
        return None
    key = world_key(sim.world, sim.scenario)
    try:
        checkpoint = decode(data)
        if checkpoint.world_key != key:
            set_aside(path, f"it is of another world or scenario ({checkpoint.world_key}; "
                      f"this one: {key})", log, then=FRESH, suffix=OTHER_WORLD_SUFFIX)
            return None
        problem = sim.state_problem(checkpoint.state)
        if problem:
            raise CheckpointError(problem)
    except CheckpointError as exc:
        set_aside(path, f"it cannot be read ({exc})", log, then=FRESH)
        return None
    return checkpoint


def encode(checkpoint: Checkpoint) -> bytes:
    s = checkpoint.state
    x, y, yaw = s.robot_in_map
    hint = s.initial_pose
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "stamp": s.sim_t_s,
        "world": checkpoint.world_key,
        "clock": {"epoch": checkpoint.epoch, "resume_at_s": checkpoint.resume_at_s},
        "robot": {"x_m": x, "y_m": y, "yaw_rad": yaw, "v_mps": s.wheel_vel[0],
                  "w_radps": s.wheel_vel[1], "collisions": s.collisions,
                  "in_contact": s.in_contact},
        "odom": {"x_m": s.odom.x_m, "y_m": s.odom.y_m, "yaw_rad": s.odom.yaw_rad,
                 "v_mps": s.odom.v_mps, "w_radps": s.odom.w_radps},
        "initial_pose": None if hint is None else {
            "stamp": hint.stamp, "x_m": hint.x_m, "y_m": hint.y_m, "yaw_rad": hint.yaw_rad,
            "odom_x_m": hint.odom_x_m, "odom_y_m": hint.odom_y_m,
            "odom_yaw_rad": hint.odom_yaw_rad, "source": hint.source},
        "obstacles": [{"id": k, "shape": o.shape, "x_m": o.x_m, "y_m": o.y_m,
                       "yaw_rad": o.yaw_rad, "size_m": list(o.size_m), "z_m": o.z_m}
                      for k, o in s.obstacles],
        "walkers": [{"id": k, "path_m": [list(p) for p in spec.path_m],
                     "speed_mps": spec.speed_mps, "stop_within_m": spec.stop_within_m,
                     "x_m": w.x_m, "y_m": w.y_m, "target": w.target, "direction": w.direction,
                     "stopped": w.stopped}
                    for k, spec, w in s.walkers],
        "scenario": None if s.scenario is None else {
            "fired": list(s.scenario.fired), "armed": list(s.scenario.armed),
            "retries": list(s.scenario.retries)},
        "true_world_version": s.true_world_version,
        "rng": s.rng_state,
    }
    return json.dumps(doc, indent=1).encode()


def decode(data: bytes) -> Checkpoint:
    """The checkpoint in ``data``; CheckpointError when it is not one this build reads."""
    checkpoint = decode_versioned(data, fmt=FORMAT, version=VERSION, decode=_decode,
                                  error=CheckpointError)
    _check_numbers(checkpoint)
    return checkpoint


def _decode(doc: dict[str, Any]) -> Checkpoint:
    robot, odom, clock, hint = doc["robot"], doc["odom"], doc["clock"], doc["initial_pose"]
    initial_pose = None
    if hint is not None:
        initial_pose = m.InitialPose(
            stamp=float(hint["stamp"]), x_m=float(hint["x_m"]), y_m=float(hint["y_m"]),
            yaw_rad=float(hint["yaw_rad"]), odom_x_m=float(hint["odom_x_m"]),
            odom_y_m=float(hint["odom_y_m"]), odom_yaw_rad=float(hint["odom_yaw_rad"]),
            source=str(hint["source"]))
        initial_pose.validate()
    progress = doc["scenario"]
    state = SimState(
        sim_t_s=float(doc["stamp"]),
        robot_in_map=(float(robot["x_m"]), float(robot["y_m"]), float(robot["yaw_rad"])),
        wheel_vel=(float(robot["v_mps"]), float(robot["w_radps"])),
        odom=OdomState(float(odom["x_m"]), float(odom["y_m"]), float(odom["yaw_rad"]),
                       float(odom["v_mps"]), float(odom["w_radps"])),
        collisions=int(robot["collisions"]), in_contact=bool(robot["in_contact"]),
        obstacles=tuple((str(o["id"]), Obstacle(
            str(o["shape"]), float(o["x_m"]), float(o["y_m"]), float(o["yaw_rad"]),
            tuple(float(v) for v in o["size_m"]), mapped=False, z_m=float(o["z_m"])))
            for o in doc["obstacles"]),
        walkers=tuple((str(w["id"]),
                       WalkSpec(tuple((float(p[0]), float(p[1])) for p in w["path_m"]),
                                float(w["speed_mps"]), float(w["stop_within_m"])),
                       WalkerState(float(w["x_m"]), float(w["y_m"]), int(w["target"]),
                                   int(w["direction"]), bool(w["stopped"])))
                      for w in doc["walkers"]),
        scenario=None if progress is None else ScenarioProgress(
            tuple(bool(v) for v in progress["fired"]), tuple(bool(v) for v in progress["armed"]),
            tuple(int(v) for v in progress["retries"])),
        initial_pose=initial_pose, true_world_version=int(doc["true_world_version"]),
        rng_state=dict(doc["rng"]))
    return Checkpoint(state=state, world_key=dict(doc["world"]), epoch=str(clock["epoch"]),
                      resume_at_s=float(clock["resume_at_s"]))


def _check_numbers(checkpoint: Checkpoint) -> None:
    """CheckpointError for a time, pose or speed that is not finite, a time before 0, a resume
    before the state, or a walker off its path (shapes and places: ``Simulator.state_problem``)."""
    s = checkpoint.state
    values = (s.sim_t_s, checkpoint.resume_at_s, *s.robot_in_map, *s.wheel_vel, s.odom.x_m,
              s.odom.y_m, s.odom.yaw_rad, s.odom.v_mps, s.odom.w_radps)
    if not all(math.isfinite(v) for v in values):
        raise CheckpointError("a time, pose or speed is not finite")
    if not 0.0 <= s.sim_t_s <= checkpoint.resume_at_s:
        raise CheckpointError(f"stamp {s.sim_t_s} s, resume at {checkpoint.resume_at_s} s")
    for obstacle_id, spec, walker in s.walkers:
        if len(spec.path_m) < 2 or not -1 <= walker.target <= len(spec.path_m) \
                or walker.direction not in (-1, 1) or not spec.speed_mps > 0:
            raise CheckpointError(f"walker {obstacle_id} is not on a walk")
