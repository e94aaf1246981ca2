"""perception: lidar points → filtered 2D laser scan and voxelised 2D obstacle cloud.

Reads:  covnav/<robot>/sim/lidar/points (LidarPoints), covnav/<robot>/sim/clock (Clock)
Writes: covnav/<robot>/perception/scan (LaserScan), covnav/<robot>/perception/cloud2d (Cloud2D)
Outputs carry the input's stamp. When no lidar revolution arrived for ``max_input_age_s`` of sim
time, an empty scan and cloud with ``valid=False`` are published instead of going silent (when
sim time starts again, the wait starts again too). Lidar stamps ahead of the sim clock are dropped
by the Node.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

from common import messages as m
from common.bus import Latest, Node
from common.service import run
from services.perception.config import PerceptionServiceConfig
from services.perception.filters import SensorMount
from services.perception.pipeline import PerceptionConfig, PerceptionInputError, process


def make_loop(node: Node, cfg: PerceptionServiceConfig):
    lidar = node.subscribe("lidar", Latest[m.LidarPoints]())
    clock = node.subscribe("clock", Latest[m.Clock]())
    scan_pub, cloud_pub = node.publisher("scan"), node.publisher("cloud2d")
    core_cfg = PerceptionConfig(**{f.name: getattr(cfg, f.name)
                                   for f in dataclasses.fields(PerceptionConfig)})
    last_stamp = [-np.inf]
    restarts = [node.time_restarts]

    def step(timeout_s: float) -> bool:
        if node.time_restarts != restarts[0]:  # the sim restarted: no revolution of the new run yet
            restarts[0], last_stamp[0] = node.time_restarts, -np.inf
        msg = lidar.take_new(timeout_s)
        if msg is None:
            return _publish_stale(clock.peek(), last_stamp[0], cfg, scan_pub, cloud_pub)
        x, y, z, yaw = msg.sensor_in_base
        try:
            result = process(msg.points, sensor_in_base=SensorMount(x, y, z, yaw), cfg=core_cfg)
        except PerceptionInputError as exc:
            node.drops.reject("lidar", str(exc))
            return False
        last_stamp[0] = msg.stamp
        scan_pub.put(m.LaserScan(stamp=msg.stamp, ranges=result.scan_ranges_m,
                                 angle_min_rad=result.angle_min_rad,
                                 angle_increment_rad=result.angle_increment_rad,
                                 range_max_m=result.range_max_m))
        cloud_pub.put(m.Cloud2D(stamp=msg.stamp, points=result.cloud2d_m))
        return True

    return step


def _publish_stale(now: m.Clock | None, last_stamp: float, cfg, scan_pub, cloud_pub) -> bool:
    if now is None or now.stamp - last_stamp <= cfg.max_input_age_s:
        return False
    scan_pub.put(m.LaserScan(stamp=now.stamp, ranges=np.zeros(0, np.float32), valid=False))
    cloud_pub.put(m.Cloud2D(stamp=now.stamp, points=np.zeros((0, 2), np.float32), valid=False))
    return False


def main(argv: list[str] | None = None) -> int:
    return run("perception", PerceptionServiceConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
