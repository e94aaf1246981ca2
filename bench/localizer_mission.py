"""Localisation accuracy of the running stack against the simulator's ground truth.

Two measurements, each run once per localizer method (amcl, odometry = the drift baseline):
- ``drive``: sim + perception + localizer only, the robot steered on ground truth along a
  lawnmower route (``localizer_drive``): mean / p95 / max position error, mean yaw error, lost share
  (error > 0.5 m), and the open-loop odometry drift over the same run.
- ``mission``: a coverage mission (``covnav demo --localizer <method>``): the demo's coverage
  and its ``loc_err_*`` fields, and, from a listener beside the demo in the same Zenoh group,
  the full error statistics (max, lost share) and the odometry-only drift of the same mission.
  The ground_truth localizer is the coverage reference.
Per world (``WORLDS``): the lawnmower route (clear of the world's obstacles). The amcl /
odometry localizers start as in the demo, from the sim's initial-pose hint (the world's start).
Each stack runs in its own Zenoh multicast group, so other stacks on the host are not seen.
Results go to stdout and, with ``--out``, to a markdown file.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from bench.localizer_drive import ScanPacer, drive, lawnmower
from common import messages as m
from common.bus import Fifo, Node, bus_from_env
from common.demo import DemoOptions, private_group, run_demo
from common.launcher import Stack, load_compose
from common.loc_eval import LocalizationErrors

DRIVE_SERVICES = ("sim", "perception", "localizer")
SERVICES_UP_TIMEOUT_S = 60.0
LISTEN_PERIOD_S = 0.5


@dataclass(frozen=True)
class DriveRoute:
    lanes_y_m: tuple[float, ...]
    x_range_m: tuple[float, float]


# Lawnmower routes steered on ground truth (no obstacle avoidance): lanes and the turns between
# them keep >= 0.9 m from every obstacle of the world.
WORLDS: dict[str, DriveRoute] = {
    "indoor_square": DriveRoute((1.0, 2.0, 3.0, 4.0, 5.0), (1.0, 5.0)),
    # outdoor_open: two lanes south of the fountain, one between it and the tree at (10, 31),
    # two along the area's north edge; x over the whole 22 m of the area of interest.
    "outdoor_open": DriveRoute((21.0, 22.0, 29.8, 32.5, 33.5), (7.0, 27.0)),
}


@contextmanager
def localizer_stack(world: str, method: str, *, speed: str = "max", seed: int = 0,
                    extra_env: dict[str, str] | None = None,
                    name: str = "localizer_bench") -> Iterator[Node]:
    """sim + perception + localizer (``method``) in ``world`` on a private Zenoh group (the
    localizer starts from the sim's initial-pose hint); yields a Node on that group once all
    are up."""
    group = private_group()
    env = {"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_WORLD": world, "COVNAV_SIM_SPEED": speed,
           "COVNAV_SIM_SEED": str(seed), "COVNAV_LOCALIZER_METHOD": method,
           "COVNAV_SIM_CHECKPOINT_PATH": "",  # each bench run starts at the world's start
           **(extra_env or {})}
    specs = [s for s in load_compose() if s.name in DRIVE_SERVICES]
    stack = Stack(specs, env=env, quiet=True, log_stream=sys.stderr)
    stack.start()
    try:
        with Node(name, bus_from_env(group=group)) as node:
            wait_for(node, DRIVE_SERVICES)
            yield node
    finally:
        stack.stop()


def run_drive(method: str, *, world: str, speed: str, timeout_s: float, seed: int,
              extra_env: dict[str, str] | None = None) -> dict:
    """One lawnmower drive with ``method`` as the localizer; the LocalizationErrors summary.
    amcl is paced (``ScanPacer``: the sim waits for the localizer, so it filters every scan);
    odometry is cheap and runs unpaced."""
    route = WORLDS[world]
    wall_t0 = time.monotonic()
    with localizer_stack(world, method, speed=speed, seed=seed, extra_env=extra_env) as node:
        waypoints = lawnmower(list(route.lanes_y_m), x0_m=route.x_range_m[0],
                              x1_m=route.x_range_m[1])
        pacer = ScanPacer(node) if method == "amcl" else None
        errors = drive(node, waypoints, speed_mps=0.6, turn_radps=1.0, timeout_s=timeout_s,
                       pacer=pacer)
        paced = pacer.summary() if pacer else {}
    return {"localizer": method, **errors.summary(), **paced,
            "wall_time_s": round(time.monotonic() - wall_t0, 1)}


def run_mission(method: str, *, world: str, timeout_s: float, seed: int, sections: int = 1,
                extra_env: dict[str, str] | None = None) -> dict:
    """One ``covnav demo`` mission with ``method`` as the localizer: its JSON summary, plus the
    full error statistics and the odometry-only drift (``odom_err_*``) of the same mission."""
    group = private_group()
    listener = _Listener(group)
    listener.start()
    try:
        summary = run_demo(DemoOptions(world=world, localizer=method, timeout_s=timeout_s,
                                       seed=seed, sections=sections, group=group,
                                       env=dict(extra_env or {})))
    finally:
        errors = listener.stop()
    full = errors.summary()
    extra = {k: full[k] for k in ("loc_err_max_m", "loc_lost_fraction", "odom_err_mean_m",
                                  "odom_err_max_m", "odom_yaw_err_mean_deg")}
    return {**summary, **extra}


class _Listener:
    """Records ground truth, poses and odometry of one stack's group in a thread."""

    def __init__(self, group: str) -> None:
        self.group = group
        self.errors = LocalizationErrors()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> LocalizationErrors:
        self._stop.set()
        self._thread.join(timeout=10.0)
        return self.errors

    def _run(self) -> None:
        with Node("localizer_bench_listener", bus_from_env(group=self.group)) as node:
            truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
            poses = node.subscribe("pose", Fifo[m.PoseEstimate](100_000))
            odom = node.subscribe("odom", Fifo[m.Odometry](100_000))
            while True:
                stopping = self._stop.wait(LISTEN_PERIOD_S)
                for gt in truth.drain():
                    self.errors.add_truth(gt)
                for pose in poses.drain():
                    self.errors.add_pose(pose)
                for o in odom.drain():
                    self.errors.add_odom(o)
                if stopping:
                    return


def wait_for(node: Node, names: tuple[str, ...]) -> None:
    deadline = time.monotonic() + SERVICES_UP_TIMEOUT_S
    while not set(names) <= node.alive_services():
        if time.monotonic() > deadline:
            raise SystemExit(f"localizer bench: services not up: {names}")
        time.sleep(0.5)


DRIVE_COLUMNS = ("localizer", "loc_err_mean_m", "loc_err_p95_m", "loc_err_max_m",
                 "loc_yaw_err_mean_deg", "loc_lost_fraction", "loc_poses_scored",
                 "odom_err_mean_m", "odom_err_max_m", "odom_yaw_err_mean_deg", "scans_filtered",
                 "wall_time_s")
MISSION_COLUMNS = ("localizer", "mission_state", "coverage", "coverage_reachable",
                   "loc_err_mean_m", "loc_err_p95_m", "loc_err_max_m", "loc_yaw_err_mean_deg",
                   "loc_lost_fraction", "odom_err_mean_m", "odom_err_max_m",
                   "odom_yaw_err_mean_deg", "sim_time_s", "waypoints_reached",
                   "waypoints_total", "collisions", "wall_time_s")


def table(rows: list[dict], columns: tuple[str, ...]) -> str:
    """A markdown table of ``columns`` over ``rows``."""
    lines = ["| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]
    lines += ["| " + " | ".join(str(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines)
