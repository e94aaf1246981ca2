"""Messages of a drive through the synthetic room, as the sim and perception would publish them."""

from __future__ import annotations

import math

import numpy as np

from bench.fixtures import localizer as syn
from common import messages as m

N_BEAMS = 720
ANGLE_MIN_RAD = -math.pi
INCREMENT_RAD = 2 * math.pi / N_BEAMS


def scan_msg(room, pose, stamp: float, *, seed: int = 0) -> m.LaserScan:
    """A LaserScan as perception publishes it: 720 bins, inf where nothing is within 5 m."""
    angles = ANGLE_MIN_RAD + INCREMENT_RAD * np.arange(N_BEAMS)
    ranges = syn.raycast_ranges(room, np.asarray(pose, float), angles, max_range_m=4.99)
    noisy = ranges + np.random.default_rng(seed).normal(0.0, 0.01, N_BEAMS)
    return m.LaserScan(stamp=stamp, ranges=noisy.astype(np.float32), angle_min_rad=ANGLE_MIN_RAD,
                       angle_increment_rad=INCREMENT_RAD, range_max_m=5.0)


def odom_msg(stamp: float, pose) -> m.Odometry:
    return m.Odometry(stamp=stamp, x_m=float(pose[0]), y_m=float(pose[1]), yaw_rad=float(pose[2]))
