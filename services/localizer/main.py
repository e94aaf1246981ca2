"""localizer: publishes the robot's pose in the map frame on covnav/<robot>/localizer/pose.

method amcl (the default) — AMCL-class particle filter on odometry, perception/scan and the map;
also writes covnav/<robot>/localizer/map_from_odom and serves covnav/<robot>/localizer/command
(``set_pose`` / ``global_localise``). Nobody has to tell it where the robot starts: it takes the
simulator's initial-pose hint (covnav/<robot>/sim/initial_pose) while it has no belief, and
localises globally when none comes; see ``services/localizer/amcl_node.py``.
method odometry — dead reckoning from the initial pose (the drift baseline, no correction).
method ground_truth — a debugging aid: reads covnav/<robot>/sim/ground_truth (GroundTruth) and
republishes it as the pose, with the configured covariance. No real robot has it.
Writes: covnav/<robot>/localizer/pose (PoseEstimate), stamped with the input's stamp.
"""

from __future__ import annotations

import sys

import numpy as np

from common import messages as m
from common.bus import Fifo, Node
from common.service import run
from services.localizer.amcl_node import make_amcl_loop
from services.localizer.config import LocalizerConfig
from services.localizer.dead_reckoning import make_odometry_loop


def make_loop(node: Node, cfg: LocalizerConfig):
    loops = {"amcl": make_amcl_loop, "odometry": make_odometry_loop,
             "ground_truth": make_ground_truth_loop}
    return loops[cfg.method](node, cfg)


def make_ground_truth_loop(node: Node, cfg: LocalizerConfig):
    truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](64))
    pose_pub = node.publisher("pose")
    cov = np.diag([cfg.position_std_m**2, cfg.position_std_m**2, cfg.yaw_std_rad**2])

    def step(timeout_s: float) -> bool:
        gt = truth.get(timeout_s)
        if gt is None:
            return False
        pose_pub.put(m.PoseEstimate(stamp=gt.stamp, x_m=gt.x_m, y_m=gt.y_m, yaw_rad=gt.yaw_rad,
                                    covariance=cov, source=cfg.method))
        return True

    return step


def main(argv: list[str] | None = None) -> int:
    return run("localizer", LocalizerConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
