"""The executive's mission checkpoint: what a restarted executive needs to go on with a mission.

One JSON document (``FORMAT``, ``VERSION``), written atomically (``common.statefile``: beside
its final name, fsynced, renamed over it), so a reader finds the previous checkpoint or the new
one, never half of one. It holds:

- ``mission``: the start's options (id, algorithm, sections asked for, region PNG, planner
  params, execution, speed limit, keep_coverage) and the mission state (running, paused, or how
  it ended);
- ``map``: the map it was planned on (size, resolution, origin, a CRC of the free cells): a
  checkpoint of another map is not resumed;
- ``sections``: the section masks (PNG) and the current section index (the ones before it are
  done), the sections given up;
- ``plan``: the plan being executed (x, y, yaw per waypoint), its kind, its goal-id offset, and
  the index of the waypoint being driven to;
- ``counts``: plans, waypoints reached and failed (by reason), the failed waypoints themselves;
- ``local_planner``: whether the one that answered last drives backwards (a resumed wall-lane
  plan goes on with it until a status says otherwise).

``load`` returns None for no checkpoint; a file that does not parse, has another format or
version, or does not fit the map it claims is *corrupt*: moved aside (``<name>.corrupt``) with a
warning, and None. Pure file I/O, no bus.
"""

from __future__ import annotations

import base64
import json
import logging
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common import messages as m
from common.grid import decode_png, encode_png
from common.mapclient import KnownMap
from common.statefile import decode_versioned, read_if_any, set_aside, write_atomically
from services.executive.tree import FailedWaypoint, Mission

log = logging.getLogger("covnav.executive")
NO_MISSION = "starting without a mission"  # what an executive does without a checkpoint

FORMAT = "covnav-executive-checkpoint"
VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be read back (corrupt, or of another format or version)."""


@dataclass(frozen=True)
class Checkpoint:
    """A mission as the executive had it at sim time ``stamp``."""

    stamp: float
    state: m.MissionState
    command: m.MissionCommand  # the start's options
    mission: Mission
    map_key: dict[str, Any]  # ``map_key(known)`` of the map it was planned on
    planner_reverses: bool = False  # the local planner that answered last drives backwards


def map_key(known: KnownMap) -> dict[str, Any]:
    """What identifies a map for a checkpoint: its grid and a CRC of its free cells."""
    spec = known.spec
    free = np.packbits(known.occupancy.free)
    return {"width": spec.width, "height": spec.height, "resolution_m": spec.resolution_m,
            "origin_x_m": spec.origin_x_m, "origin_y_m": spec.origin_y_m,
            "free_crc32": zlib.crc32(free.tobytes())}


def save(path: Path, checkpoint: Checkpoint) -> None:
    """Write ``checkpoint`` to ``path`` atomically (temp file, fsync, rename)."""
    write_atomically(path, encode(checkpoint))


def load(path: Path, known: KnownMap) -> Checkpoint | None:
    """The checkpoint at ``path`` for the map ``known``; None when there is none, when it is of
    another map (left in place, with a warning) or corrupt (moved aside, with a warning)."""
    data = read_if_any(path, log, then=NO_MISSION)
    if data is None:
        return None
    try:
        checkpoint = decode(data)
        if checkpoint.map_key != map_key(known):
            log.warning("checkpoint %s is of another map (%s; this one: %s): not resumed",
                        path, checkpoint.map_key, map_key(known))
            return None
        _check_fits(checkpoint.mission, known.region.shape)
    except CheckpointError as exc:
        set_aside(path, f"corrupt checkpoint ({exc})", log, then=NO_MISSION)
        return None
    return checkpoint


def encode(checkpoint: Checkpoint) -> bytes:
    mission, command = checkpoint.mission, checkpoint.command
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "stamp": checkpoint.stamp,
        "map": checkpoint.map_key,
        "mission": {
            "mission_id": mission.mission_id, "state": checkpoint.state.value,
            "algorithm": command.algorithm, "sections": command.sections,
            "region_png": _b64(command.region_png), "params": dict(command.params),
            "execution": mission.execution, "max_speed_mps": command.max_speed_mps,
            "keep_coverage": command.keep_coverage,
            "message": mission.message,
        },
        "sections": {
            "masks_png": [_b64(encode_png(section)) for section in mission.sections],
            "current": mission.section,  # those before it are done
            "given_up": [{"section": g.section, "reason": g.reason.value, "plans": g.plans,
                          "detail": g.detail} for g in mission.sections_given_up],
            "plans_in_current": mission.plans_in_section,
            "planner_failures_in_current": mission.failures_in_section,
            "wall_lanes_done": mission.wall_lanes_done,
        },
        "plan": {
            "poses": np.asarray(mission.plan, float).tolist(), "kind": mission.plan_kind,
            "goal_id_offset": mission.plan_offset, "waypoint": mission.waypoint,
            "resumes": mission.resumes,
        },
        "counts": {
            "plans": mission.plans, "preempted_plans": mission.preempted_plans,
            "waypoints_total": mission.waypoints_total,
            "waypoints_reached": mission.waypoints_reached,
            "waypoints_failed": mission.waypoints_failed,
            "waypoints_failed_by_reason": {k.value: v for k, v in
                                           sorted(mission.waypoints_failed_by_reason.items())},
            "failed_waypoints": [{"goal_id": w.goal_id, "x_m": w.x_m, "y_m": w.y_m,
                                  "reason": w.reason.value} for w in mission.failed_waypoints],
        },
        "local_planner": {"reverses": checkpoint.planner_reverses},
    }
    return json.dumps(doc, indent=1).encode()


def decode(data: bytes) -> Checkpoint:
    """The checkpoint in ``data``; CheckpointError when it is not one this build reads."""
    return decode_versioned(data, fmt=FORMAT, version=VERSION, decode=_decode,
                            error=CheckpointError)


def _decode(doc: dict[str, Any]) -> Checkpoint:
    mission_doc, sections, plan, counts = doc["mission"], doc["sections"], doc["plan"], doc["counts"]
    command = m.MissionCommand(
        stamp=0.0, command=m.MissionAction.START, mission_id=str(mission_doc["mission_id"]),
        algorithm=str(mission_doc["algorithm"]), sections=int(mission_doc["sections"]),
        region_png=_unb64(mission_doc["region_png"]),
        params={str(k): float(v) for k, v in mission_doc["params"].items()},
        execution=str(mission_doc["execution"]), max_speed_mps=float(mission_doc["max_speed_mps"]),
        keep_coverage=bool(mission_doc["keep_coverage"]))
    command.validate()
    poses = np.asarray(plan["poses"], float).reshape(-1, 3)
    mission = Mission(
        command.mission_id, command.algorithm, command.sections,
        region=decode_png(command.region_png) > 127 if command.region_png else None,
        execution=command.execution,
        sections=[decode_png(_unb64(png)) > 127 for png in sections["masks_png"]],
        section=int(sections["current"]), plans_in_section=int(sections["plans_in_current"]),
        failures_in_section=int(sections["planner_failures_in_current"]),
        wall_lanes_done=bool(sections["wall_lanes_done"]),
        sections_given_up=[m.GivenUpSection(section=int(g["section"]),
                                            reason=m.SectionGiveUp(g["reason"]),
                                            plans=int(g["plans"]), detail=str(g["detail"]))
                           for g in sections["given_up"]],
        plan=poses, plan_kind=str(plan["kind"]), plan_offset=int(plan["goal_id_offset"]),
        waypoint=int(plan["waypoint"]), resumes=int(plan["resumes"]),
        plans=int(counts["plans"]), preempted_plans=int(counts["preempted_plans"]),
        waypoints_total=int(counts["waypoints_total"]),
        waypoints_reached=int(counts["waypoints_reached"]),
        waypoints_failed=int(counts["waypoints_failed"]),
        waypoints_failed_by_reason={m.GoalFailure(k): int(v) for k, v in
                                    counts["waypoints_failed_by_reason"].items()},
        failed_waypoints=[FailedWaypoint(str(w["goal_id"]), float(w["x_m"]), float(w["y_m"]),
                                         m.GoalFailure(w["reason"]))
                          for w in counts["failed_waypoints"]],
        message=str(mission_doc["message"]))
    return Checkpoint(stamp=float(doc["stamp"]), state=m.MissionState(mission_doc["state"]),
                      command=command, mission=mission, map_key=dict(doc["map"]),
                      planner_reverses=bool(doc["local_planner"]["reverses"]))


def _check_fits(mission: Mission, shape: tuple[int, ...]) -> None:
    """CheckpointError when the masks are not of the map's size or the indices are out of range."""
    masks = [*mission.sections, *([mission.region] if mission.region is not None else [])]
    if any(mask.shape != shape for mask in masks):
        raise CheckpointError(f"masks of {sorted({mk.shape for mk in masks})}, the map is {shape}")
    if not 0 <= mission.section <= len(mission.sections):
        raise CheckpointError(f"section {mission.section} of {len(mission.sections)}")
    if not 0 <= mission.waypoint <= len(mission.plan):
        raise CheckpointError(f"waypoint {mission.waypoint} of a {len(mission.plan)}-pose plan")


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _unb64(text: str) -> bytes:
    return base64.b64decode(text.encode("ascii"), validate=True)
