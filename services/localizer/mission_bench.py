"""Localisation accuracy of the running stack against the simulator's ground truth.

Two measurements, each run once per localizer method (amcl, odometry = the drift baseline):
- ``drive``: sim + perception + localizer only, the robot steered on ground truth along a
  lawnmower route (``drive_eval``): mean / p95 / max position error, mean yaw error, lost share
  (error > 0.5 m), and the open-loop odometry drift over the same run.
- ``mission``: a full coverage mission (``covnav demo --localizer <method>``): the demo's
  ``loc_err_*`` fields and its ground-truth coverage, with the ground_truth localizer as the
  coverage reference.
Each stack runs in its own Zenoh multicast group, so other stacks on the host are not seen.
Results go to stdout and, with ``--out``, to a markdown file.
"""

from __future__ import annotations

import sys
import time

from common.bus import Node, bus_from_env
from common.demo import DemoOptions, private_group, run_demo
from common.launcher import Stack, load_compose
from services.localizer.drive_eval import drive, lawnmower

DRIVE_SERVICES = ("sim", "perception", "localizer")
SERVICES_UP_TIMEOUT_S = 60.0


def run_drive(method: str, *, world: str, speed: str, lanes_y_m: list[float],
              x_range_m: tuple[float, float], timeout_s: float, seed: int) -> dict:
    """One lawnmower drive with ``method`` as the localizer; the LocalizationErrors summary."""
    group = private_group()
    env = {"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_WORLD": world, "COVNAV_SIM_SPEED": speed,
           "COVNAV_SIM_SEED": str(seed), "COVNAV_LOCALIZER_METHOD": method}
    specs = [s for s in load_compose("compose.yaml") if s.name in DRIVE_SERVICES]
    stack = Stack(specs, env=env, quiet=True, log_stream=sys.stderr)
    stack.start()
    try:
        with Node("localizer_bench", bus_from_env(group=group)) as node:
            _wait_for(node, DRIVE_SERVICES)
            route = lawnmower(lanes_y_m, x0_m=x_range_m[0], x1_m=x_range_m[1])
            errors = drive(node, route, speed_mps=0.6, turn_radps=1.0, timeout_s=timeout_s)
    finally:
        stack.stop()
    return {"localizer": method, **errors.summary()}


def run_mission(method: str, *, world: str, timeout_s: float, seed: int) -> dict:
    """One ``covnav demo`` mission with ``method`` as the localizer; its JSON summary."""
    return run_demo(DemoOptions(world=world, localizer=method, timeout_s=timeout_s, seed=seed))


def _wait_for(node: Node, names: tuple[str, ...]) -> None:
    deadline = time.monotonic() + SERVICES_UP_TIMEOUT_S
    while not set(names) <= node.alive_services():
        if time.monotonic() > deadline:
            raise SystemExit(f"localizer bench: services not up: {names}")
        time.sleep(0.5)


DRIVE_COLUMNS = ("localizer", "loc_err_mean_m", "loc_err_p95_m", "loc_err_max_m",
                 "loc_yaw_err_mean_deg", "loc_lost_fraction", "loc_poses_scored",
                 "odom_err_mean_m", "odom_err_max_m", "odom_yaw_err_mean_deg")
MISSION_COLUMNS = ("localizer", "mission_state", "coverage", "coverage_reachable",
                   "loc_err_mean_m", "loc_err_p95_m", "loc_yaw_err_mean_deg", "sim_time_s",
                   "waypoints_reached", "waypoints_total", "collisions", "wall_time_s")


def table(rows: list[dict], columns: tuple[str, ...]) -> str:
    """A markdown table of ``columns`` over ``rows``."""
    lines = ["| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]
    lines += ["| " + " | ".join(str(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines)
