"""The perception service's core on the runner (``common.runner``): one lidar revolution in, a
2D laser scan and an obstacle cloud out (``pipeline.process``).

Inputs: the sim clock (the trigger: the core's time) and the newest lidar revolution, which wakes
the core at once (``Spec.wakes``). Outputs carry the revolution's stamp. While no revolution has
come for ``max_input_age_s`` of sim time, an empty scan and cloud marked ``valid=False`` go out at
the scan's registry rate instead of silence; when sim time starts again, so does the wait.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from common import messages as m
from common.keys import key
from common.runner import Input, Inputs, Out, Ports, Spec
from common.timesanity import Every
from services.perception.config import PerceptionServiceConfig
from services.perception.filters import SensorMount
from services.perception.pipeline import PerceptionConfig, PerceptionInputError, process


def make_core(cfg: PerceptionServiceConfig, _ports: Ports) -> PerceptionCore:
    return PerceptionCore(cfg)


class PerceptionCore:
    def __init__(self, cfg: PerceptionServiceConfig) -> None:
        self.cfg = cfg
        self.spec = Spec(inputs=(Input("clock"), Input("lidar", max_age_s=0)), trigger="clock",
                         wakes=("lidar",), outputs=("scan", "cloud2d"))
        self.pipeline = PerceptionConfig(**{f.name: getattr(cfg, f.name)
                                            for f in dataclasses.fields(PerceptionConfig)})
        self.last_stamp_s = -np.inf  # of the newest revolution processed
        self.stale_due = Every(1.0 / key("scan").rate_hz)

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        revolutions = inputs.new("lidar")
        if revolutions:
            return self._process(revolutions[-1], inputs)
        if now_s - self.last_stamp_s <= self.cfg.max_input_age_s or not self.stale_due.due(now_s):
            return []
        return [("scan", m.LaserScan(stamp=now_s, ranges=np.zeros(0, np.float32), valid=False)),
                ("cloud2d", m.Cloud2D(stamp=now_s, points=np.zeros((0, 2), np.float32),
                                      valid=False))]

    def on_time_restart(self) -> None:
        """No revolution of the new run yet."""
        self.last_stamp_s = -np.inf
        self.stale_due.restart()

    def _process(self, msg: m.LidarPoints, inputs: Inputs) -> list[Out]:
        x, y, z, yaw = msg.sensor_in_base
        try:
            result = process(msg.points, sensor_in_base=SensorMount(x, y, z, yaw), cfg=self.pipeline)
        except PerceptionInputError as exc:
            inputs.reject("lidar", str(exc))
            return []
        self.last_stamp_s = msg.stamp
        return [("scan", m.LaserScan(stamp=msg.stamp, ranges=result.scan_ranges_m,
                                     angle_min_rad=result.angle_min_rad,
                                     angle_increment_rad=result.angle_increment_rad,
                                     range_max_m=result.range_max_m)),
                ("cloud2d", m.Cloud2D(stamp=msg.stamp, points=result.cloud2d_m))]
