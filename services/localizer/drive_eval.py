"""Drive the simulated robot along a lawnmower route and score the running localizer.

For when a full coverage mission is not available: with ``sim``, ``perception`` and
``localizer`` running (``covnav up sim perception localizer -e COVNAV_LOCALIZER_METHOD=amcl``),
this steers the robot through the route on ground truth (turn on the spot, then drive), with
on-the-spot turns that make the skid-steer odometry slip, and compares every localizer pose with
ground truth (``common.loc_eval``). Paced by the ground-truth stream (sim time), so it works at
any sim speed. Optionally kidnaps nothing: the robot stays where the sim puts it.

Run: ``python -m services.localizer.drive_eval [--robot r1] [--lanes 1,2,3,4,5] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from common import messages as m
from common.bus import BusConfig, Fifo, Latest, Node
from common.loc_eval import LocalizationErrors

TURN_GAIN = 2.5
ARRIVE_M = 0.15
HEADING_OK_RAD = 0.15


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="r1")
    parser.add_argument("--lanes", default="1.0,2.0,3.0,4.0,5.0", help="lane y values [m]")
    parser.add_argument("--x-range", default="1.0,5.0", help="lane x extent [m]")
    parser.add_argument("--speed-mps", type=float, default=0.6)
    parser.add_argument("--turn-radps", type=float, default=1.0)
    parser.add_argument("--timeout-s", type=float, default=400.0, help="sim seconds")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    x0, x1 = (float(v) for v in args.x_range.split(","))
    route = lawnmower([float(v) for v in args.lanes.split(",")], x0_m=x0, x1_m=x1)
    with Node("drive_eval", BusConfig(robot=args.robot)) as node:
        errors = drive(node, route, speed_mps=args.speed_mps, turn_radps=args.turn_radps,
                       timeout_s=args.timeout_s)
    summary = errors.summary()
    if args.json:
        print(json.dumps(summary))
    else:
        for name, value in summary.items():
            print(f"{name:24s} {value}")
    return 0


def lawnmower(lanes_y_m: list[float], *, x0_m: float, x1_m: float) -> list[tuple[float, float]]:
    """Waypoints of a boustrophedon over the lanes, alternating direction."""
    route = []
    for i, y in enumerate(lanes_y_m):
        ends = (x0_m, x1_m) if i % 2 == 0 else (x1_m, x0_m)
        route += [(ends[0], y), (ends[1], y)]
    return route


def drive(node: Node, route: list[tuple[float, float]], *, speed_mps: float, turn_radps: float,
          timeout_s: float) -> LocalizationErrors:
    """Follow ``route`` on ground truth; score every pose published meanwhile."""
    truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
    all_truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
    poses = node.subscribe("pose", Fifo[m.PoseEstimate](100_000))
    odom = node.subscribe("odom", Fifo[m.Odometry](100_000))
    cmd = node.publisher("cmd_vel")
    errors = LocalizationErrors()
    target, t_start = 0, None
    while target < len(route):
        gt = truth.take_new(5.0)
        if gt is None:
            raise SystemExit("drive_eval: no ground truth for 5 s (is the sim running?)")
        t_start = gt.stamp if t_start is None else t_start
        if gt.stamp - t_start > timeout_s:
            print(f"drive_eval: timeout at waypoint {target}", file=sys.stderr)
            break
        v, w, arrived = steer(gt, route[target], speed_mps=speed_mps, turn_radps=turn_radps)
        target += arrived
        cmd.put(m.CmdVel(stamp=gt.stamp, v_mps=v, w_radps=w))
        _collect(errors, all_truth, poses, odom)
    cmd.put(m.CmdVel(stamp=0.0, v_mps=0.0, w_radps=0.0))
    _collect(errors, all_truth, poses, odom)
    return errors


def steer(gt: m.GroundTruth, goal: tuple[float, float], *, speed_mps: float,
          turn_radps: float) -> tuple[float, float, bool]:
    """(v, ω, arrived): turn on the spot towards the goal, then drive with heading correction."""
    dx, dy = goal[0] - gt.x_m, goal[1] - gt.y_m
    dist = math.hypot(dx, dy)
    if dist < ARRIVE_M:
        return 0.0, 0.0, True
    err = (math.atan2(dy, dx) - gt.yaw_rad + math.pi) % (2 * math.pi) - math.pi
    w = float(np.clip(TURN_GAIN * err, -turn_radps, turn_radps))
    if abs(err) > HEADING_OK_RAD:
        return 0.0, w, False
    return min(speed_mps, 0.8 * dist + 0.1), w, False


def _collect(errors: LocalizationErrors, truth: Fifo, poses: Fifo, odom: Fifo) -> None:
    for gt in truth.drain():
        errors.add_truth(gt)
    for pose in poses.drain():
        errors.add_pose(pose)
    for o in odom.drain():
        errors.add_odom(o)


if __name__ == "__main__":
    sys.exit(main())
