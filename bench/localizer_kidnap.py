"""Kidnapped robot on the live stack: the sim teleports the robot while the amcl localizer runs.

sim + perception + localizer (amcl with the service config plus ``extra_env``, starting from
the sim's initial-pose hint, the world's start) in a private Zenoh group. The robot is
steered on ground truth along the world's lawnmower route (``localizer_mission.WORLDS``). Every
``period_s`` of sim time — once the robot is mid-lane, heading along it, with at least
``distance_m`` of the lane behind it — the sim teleports it ``distance_m`` back along the lane
(so it stays on the obstacle-free route), its heading turned by the next of ``TURNS_RAD``; the
wheels (and odometry) do not notice. Per kidnapping: the
localizer's error just before it, and the sim seconds until the error is below ``recovered_m``
(first time, and first time it then stays below for ``hold_s``), within the time left before
the next kidnapping. Time is sim time throughout (message stamps). The drive is paced on the
localizer (``localizer_drive.ScanPacer``): cmd_vel carries the stamp of its newest filtered scan, so
the sim waits for it and it filters every scan whatever the load (unpaced it dropped ~80 % of
the scans on the loaded 2-core machine).

Run: ``covnav bench localizer --kidnap [--world outdoor_open] [--kidnap-period 30]``.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from bench.localizer_drive import ScanPacer, steer
from common import messages as m
from common.bus import Fifo, Node

TURNS_RAD = (0.0, math.pi / 2, math.pi, -math.pi / 2)


@dataclass(frozen=True)
class Kidnapping:
    stamp: float
    from_xy: tuple[float, float]
    to_pose: tuple[float, float, float]
    turn_rad: float
    error_before_m: float
    first_below_s: float | None  # sim seconds after the teleport; None: not within the window
    held_below_s: float | None
    window_s: float

    def row(self) -> dict:
        return {"t_s": round(self.stamp, 1),
                "jump_m": round(math.dist(self.from_xy, self.to_pose[:2]), 2),
                "turn_deg": round(math.degrees(self.turn_rad)), "err_before_m": round(self.error_before_m, 3),
                "first_below_s": _r(self.first_below_s), "held_below_s": _r(self.held_below_s),
                "window_s": round(self.window_s, 1)}


def run_kidnap(*, world: str, seed: int, period_s: float, distance_m: float,
               recovered_m: float = 0.2, hold_s: float = 2.0, timeout_s: float = 900.0,
               extra_env: dict[str, str] | None = None) -> tuple[list[Kidnapping], float]:
    """The kidnappings of one paced drive, and the share of scans the localizer filtered."""
    from bench import localizer_mission as mb

    env = {"COVNAV_LOCALIZER_SEED": str(seed), **(extra_env or {})}
    with mb.localizer_stack(world, "amcl", seed=seed, extra_env=env, name="kidnap_bench") as node:
        route = mb.WORLDS[world]
        waypoints = mb.lawnmower(list(route.lanes_y_m), x0_m=route.x_range_m[0],
                                 x1_m=route.x_range_m[1])
        pacer = ScanPacer(node)
        log = _drive_and_kidnap(node, pacer, waypoints, period_s=period_s,
                                distance_m=distance_m, timeout_s=timeout_s)
        filtered = float(pacer.summary()["scans_filtered"])
    return score(log, recovered_m=recovered_m, hold_s=hold_s), filtered


@dataclass
class DriveLog:
    truth: list[tuple[float, float, float, float]]
    poses: list[tuple[float, float, float, float]]
    kidnaps: list[tuple[float, tuple[float, float], tuple[float, float, float], float]]
    end_s: float = 0.0


def _drive_and_kidnap(node: Node, pacer: ScanPacer, waypoints: list[tuple[float, float]], *,
                      period_s: float, distance_m: float, timeout_s: float) -> DriveLog:
    all_truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
    poses = node.subscribe("pose", Fifo[m.PoseEstimate](100_000))
    cmd = node.publisher("cmd_vel")
    log = DriveLog([], [], [])
    target, t_start, next_kidnap_s, turn_i = 1, None, None, 0
    pacer.wait_for_localizer()
    while target < len(waypoints):
        gt = pacer.wait(5.0)
        if gt is None:
            raise SystemExit("kidnap bench: no ground truth for 5 s (is the sim running?)")
        t_start = gt.stamp if t_start is None else t_start
        next_kidnap_s = t_start + period_s if next_kidnap_s is None else next_kidnap_s
        if gt.stamp - t_start > timeout_s:
            break
        lane_from, goal = waypoints[target - 1], waypoints[target]
        if gt.stamp >= next_kidnap_s and _mid_lane(gt, lane_from, goal, distance_m):
            to = _back_along_lane(gt, lane_from, goal, distance_m, TURNS_RAD[turn_i % 4])
            reply = node.request("obstacles", m.ObstacleRequest(
                stamp=gt.stamp, action=m.ObstacleAction.TELEPORT, x_m=to[0], y_m=to[1], yaw_rad=to[2]),
                timeout_s=10.0)
            if isinstance(reply, m.Reply) and reply.ok:
                # the sim's stamp when it served the teleport (gt may be a tick or two older)
                log.kidnaps.append((reply.stamp, (gt.x_m, gt.y_m), to, TURNS_RAD[turn_i % 4]))
                turn_i += 1
                next_kidnap_s = gt.stamp + period_s
            else:
                print(f"kidnap bench: teleport refused: {reply}", file=sys.stderr)
                next_kidnap_s = gt.stamp + 1.0
        v, w, arrived = steer(gt, goal, speed_mps=0.6, turn_radps=1.0)
        target += arrived
        cmd.put(m.CmdVel(stamp=pacer.cmd_stamp(gt), v_mps=v, w_radps=w))
        _collect(log, all_truth, poses)
    cmd.put(m.CmdVel(stamp=0.0, v_mps=0.0, w_radps=0.0))
    _collect(log, all_truth, poses)
    log.end_s = log.truth[-1][0] if log.truth else 0.0
    return log


def _mid_lane(gt: m.GroundTruth, lane_from: tuple[float, float], goal: tuple[float, float],
              distance_m: float) -> bool:
    """On the lane (≤ 0.3 m off it), heading along it, with ≥ distance_m + 0.2 m behind."""
    ux, uy = _unit(lane_from, goal)
    along = (gt.x_m - lane_from[0]) * ux + (gt.y_m - lane_from[1]) * uy
    off = abs(-(gt.x_m - lane_from[0]) * uy + (gt.y_m - lane_from[1]) * ux)
    heading_err = abs(math.remainder(gt.yaw_rad - math.atan2(uy, ux), 2 * math.pi))
    return along >= distance_m + 0.2 and off <= 0.3 and heading_err < 0.2


def _back_along_lane(gt: m.GroundTruth, lane_from: tuple[float, float],
                     goal: tuple[float, float], distance_m: float,
                     turn_rad: float) -> tuple[float, float, float]:
    ux, uy = _unit(lane_from, goal)
    yaw = math.remainder(gt.yaw_rad + turn_rad, 2 * math.pi)
    return gt.x_m - distance_m * ux, gt.y_m - distance_m * uy, yaw


def _unit(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    d = math.dist(a, b)
    return (b[0] - a[0]) / d, (b[1] - a[1]) / d


def _collect(log: DriveLog, truth: Fifo, poses: Fifo) -> None:
    log.truth += [(g.stamp, g.x_m, g.y_m, g.yaw_rad) for g in truth.drain()]
    log.poses += [(p.stamp, p.x_m, p.y_m, p.yaw_rad) for p in poses.drain() if p.valid]


def score(log: DriveLog, *, recovered_m: float, hold_s: float) -> list[Kidnapping]:
    """Per kidnapping: error before it and time to recover, from the stamped streams."""
    truth = np.array(log.truth).reshape(-1, 4)
    poses = np.array(log.poses).reshape(-1, 4)
    truth = truth[np.argsort(truth[:, 0], kind="stable")]
    idx = np.clip(np.searchsorted(truth[:, 0], poses[:, 0]), 0, truth.shape[0] - 1)
    ok = np.abs(truth[idx, 0] - poses[:, 0]) <= 0.011  # same tick (50 Hz)
    stamps, ref = poses[ok, 0], truth[idx[ok]]
    err = np.hypot(poses[ok, 1] - ref[:, 1], poses[ok, 2] - ref[:, 2])
    out = []
    ends = [k[0] for k in log.kidnaps[1:]] + [log.end_s]
    for (t_k, from_xy, to, turn), t_end in zip(log.kidnaps, ends, strict=True):
        before = err[(stamps < t_k) & (stamps >= t_k - 1.0)]
        after = (stamps > t_k) & (stamps < t_end)
        s_after, e_after = stamps[after], err[after]
        below = e_after < recovered_m
        first = float(s_after[below][0] - t_k) if below.any() else None
        held = None
        for i in np.flatnonzero(below):
            later = s_after >= s_after[i]
            window = later & (s_after <= s_after[i] + hold_s)
            if s_after[-1] >= s_after[i] + hold_s and below[window].all():
                held = float(s_after[i] - t_k)
                break
        out.append(Kidnapping(t_k, from_xy, to, turn, float(before.max()) if before.size else math.nan,
                              first, held, t_end - t_k))
    return out


def _r(value: float | None) -> float | None:
    return None if value is None else round(value, 2)
