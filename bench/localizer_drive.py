"""Drive the simulated robot along a lawnmower route and score the running localizer.

For when a full coverage mission is not available: with ``sim``, ``perception`` and
``localizer`` running (``covnav up sim perception localizer -e COVNAV_LOCALIZER_METHOD=amcl``),
this steers the robot through the route on ground truth (turn on the spot, then drive), with
on-the-spot turns that make the skid-steer odometry slip, and compares every localizer pose with
ground truth (``common.loc_eval``). Paced by the ground-truth stream (sim time), so it works at
any sim speed. With a ``ScanPacer`` (``--paced``; the live benches always use one for amcl) every
cmd_vel carries the stamp of the newest scan the localizer has filtered, so the sim's
back-pressure holds sim time until the localizer has caught up and the filter sees every scan
whatever the machine's load.

Run: ``python -m bench.localizer_drive [--robot r1] [--lanes 1,2,3,4,5] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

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
    parser.add_argument("--paced", action="store_true",
                        help="stamp cmd_vel with the localizer's newest filtered scan (amcl)")
    args = parser.parse_args(argv)
    x0, x1 = (float(v) for v in args.x_range.split(","))
    route = lawnmower([float(v) for v in args.lanes.split(",")], x0_m=x0, x1_m=x1)
    with Node("drive_eval", BusConfig(robot=args.robot)) as node:
        pacer = ScanPacer(node) if args.paced else None
        errors = drive(node, route, speed_mps=args.speed_mps, turn_radps=args.turn_radps,
                       timeout_s=args.timeout_s, pacer=pacer)
    summary = {**errors.summary(), **(pacer.summary() if pacer else {})}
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


class ScanPacer:
    """Paces a ground-truth controller on the localizer: ``cmd_stamp`` is the stamp of the
    newest scan the localizer has filtered (its map_from_odom, one per scan), and ``wait``
    returns as soon as ground truth *or* that stamp advanced. The sim's controller back-pressure
    (``max_control_lag_s``) then holds sim time until the localizer has caught up, so it filters
    every scan at any load — unpaced (ground-truth stamps, COVNAV_SIM_SPEED=max) it filtered
    ~20 % of the scans on the loaded 2-core machine and a bench measured the machine, not the
    filter. ``summary`` gives the share of scans the localizer filtered."""

    def __init__(self, node: Node) -> None:
        self.truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
        self._filtered = node.subscribe("map_from_odom", Latest[m.MapFromOdom]())
        self._scans = node.subscribe("scan", Fifo[m.LaserScan](100_000))
        self._corrections = node.subscribe("map_from_odom", Fifo[m.MapFromOdom](100_000))
        self._scan_stamps: set[float] = set()
        self._done_stamps: set[float] = set()
        self.stamp: float | None = None

    def wait_for_localizer(self, timeout_s: float = 60.0) -> None:
        """Until the localizer has filtered its first scan (the robot stands still meanwhile)."""
        if self._filtered.peek() is None and self._filtered.take_new(timeout_s) is None:
            raise SystemExit(f"pacer: no map_from_odom from the localizer in {timeout_s:.0f} s")
        self.stamp = self._filtered.peek().stamp  # type: ignore[union-attr]

    def wait(self, timeout_s: float) -> m.GroundTruth | None:
        """The newest ground truth once it or the filtered stamp advanced; None after timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            gt = self.truth.take_new(0.01)
            correction = self._filtered.take_new(0.0)
            if correction is not None:
                self.stamp = correction.stamp
            if gt is not None or correction is not None:
                self._collect()
                return gt or self.truth.peek()
        return None

    def cmd_stamp(self, gt: m.GroundTruth) -> float:
        return gt.stamp if self.stamp is None else self.stamp

    def _collect(self) -> None:
        self._scan_stamps.update(round(s.stamp, 2) for s in self._scans.drain())
        self._done_stamps.update(round(c.stamp, 2) for c in self._corrections.drain())

    def summary(self) -> dict[str, float | int]:
        """Scans published by perception and the share of them the localizer filtered."""
        self._collect()
        share = len(self._scan_stamps & self._done_stamps) / max(1, len(self._scan_stamps))
        return {"scans": len(self._scan_stamps), "scans_filtered": round(share, 3)}


def drive(node: Node, route: list[tuple[float, float]], *, speed_mps: float, turn_radps: float,
          timeout_s: float, pacer: ScanPacer | None = None) -> LocalizationErrors:
    """Follow ``route`` on ground truth; score every pose published meanwhile. With ``pacer``
    the commands are stamped with the localizer's newest filtered scan (see ScanPacer)."""
    truth = pacer.truth if pacer else node.subscribe("ground_truth", Latest[m.GroundTruth]())
    all_truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
    poses = node.subscribe("pose", Fifo[m.PoseEstimate](100_000))
    odom = node.subscribe("odom", Fifo[m.Odometry](100_000))
    cmd = node.publisher("cmd_vel")
    errors = LocalizationErrors()
    if pacer:
        pacer.wait_for_localizer()
    target, t_start = 0, None
    while target < len(route):
        gt = pacer.wait(5.0) if pacer else truth.take_new(5.0)
        if gt is None:
            raise SystemExit("drive_eval: no ground truth for 5 s (is the sim running?)")
        t_start = gt.stamp if t_start is None else t_start
        if gt.stamp - t_start > timeout_s:
            print(f"drive_eval: timeout at waypoint {target}", file=sys.stderr)
            break
        v, w, arrived = steer(gt, route[target], speed_mps=speed_mps, turn_radps=turn_radps)
        target += arrived
        stamp = pacer.cmd_stamp(gt) if pacer else gt.stamp
        cmd.put(m.CmdVel(stamp=stamp, v_mps=v, w_radps=w))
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
