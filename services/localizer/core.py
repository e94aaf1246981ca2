"""The localizer's cores on the runner (``common.runner``), one per method: ``make_core`` picks
``amcl`` (``amcl_node.AmclCore``, on the map it asks for at start), ``odometry``
(``dead_reckoning.OdometryCore``) or ``ground_truth`` (``GroundTruthCore`` below)."""

from __future__ import annotations

import numpy as np

from common import messages as m
from common.mapclient import fetch_map
from common.runner import Core, Input, Inputs, Out, Ports, Spec
from services.localizer.amcl_node import AmclCore
from services.localizer.config import LocalizerConfig
from services.localizer.dead_reckoning import OdometryCore

TRUTH_QUEUE = 64  # ground-truth samples between two steps


def make_core(cfg: LocalizerConfig, ports: Ports) -> Core:
    if cfg.method == "amcl":
        return AmclCore(fetch_map(ports).occupancy, cfg)
    if cfg.method == "odometry":
        return OdometryCore(cfg)
    return GroundTruthCore(cfg)


class GroundTruthCore:
    """A debugging aid: every ground-truth sample republished as the pose, with the configured
    covariance. No real robot has it."""

    def __init__(self, cfg: LocalizerConfig) -> None:
        self.cfg = cfg
        self.spec = Spec(inputs=(Input("ground_truth", queue=TRUTH_QUEUE),), trigger="ground_truth",
                         outputs=("pose",))
        self.cov = np.diag([cfg.position_std_m**2, cfg.position_std_m**2, cfg.yaw_std_rad**2])

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        return [("pose", m.PoseEstimate(stamp=gt.stamp, x_m=gt.x_m, y_m=gt.y_m, yaw_rad=gt.yaw_rad,
                                        covariance=self.cov, source=self.cfg.method))
                for gt in inputs.new("ground_truth")]
