"""The perception core through ``common.runner.Loop``: a revolution processed as it comes and
stamped with its own stamp, valid=False outputs instead of silence once the lidar is stale (at
the scan's rate), a bad revolution refused, and the wait started again after a time restart."""

from __future__ import annotations

import numpy as np

from bench.fixtures.perception import Scene, os0_cloud
from common import messages as m
from common.runner import Loop
from services.perception.config import PerceptionServiceConfig
from services.perception.core import PerceptionCore
from services.perception.filters import SensorMount

MOUNT = SensorMount(x_m=0.05, y_m=0.0, z_m=0.55, yaw_rad=0.0)
CFG = PerceptionServiceConfig()


def revolution(stamp_s: float) -> m.LidarPoints:
    points, rings = os0_cloud(n_rings=32, n_columns=512, mount=MOUNT,
                              rng=np.random.default_rng(3), scene=Scene(furniture=()))
    return m.LidarPoints(stamp=stamp_s, points=points, ring=rings,
                         sensor_in_base=(MOUNT.x_m, MOUNT.y_m, MOUNT.z_m, MOUNT.yaw_rad))


def clock(loop: Loop, t0_s: float, t1_s: float) -> list[tuple[str, m.Message]]:
    """Clock samples at 50 Hz from t0 to t1, each ticked; every output."""
    out: list[tuple[str, m.Message]] = []
    for t in np.arange(t0_s, t1_s, 0.02):
        loop.offer("clock", m.Clock(stamp=float(t)))
        out.extend(loop.tick() or [])
    return out


def test_a_revolution_is_processed_as_it_comes_with_its_own_stamp():
    loop = Loop(PerceptionCore(CFG))
    clock(loop, 0.0, 1.02)
    loop.offer("lidar", revolution(1.0))
    out = loop.tick()  # woken by the lidar, no clock sample needed
    assert out is not None and [name for name, _ in out] == ["scan", "cloud2d"]
    scan, cloud = out[0][1], out[1][1]
    assert isinstance(scan, m.LaserScan) and isinstance(cloud, m.Cloud2D)
    assert scan.stamp == cloud.stamp == 1.0 and scan.valid and cloud.valid
    assert np.isfinite(scan.ranges).sum() > 100 and len(cloud.points) > 100
    assert clock(loop, 1.02, 1.3) == []  # fresh: nothing between revolutions


def test_a_stale_lidar_gives_invalid_outputs_at_the_scan_rate_not_silence():
    loop = Loop(PerceptionCore(CFG))
    assert clock(loop, 0.0, CFG.max_input_age_s - 0.05) != []  # none yet: stale from the start
    loop.offer("lidar", revolution(1.0))
    loop.tick()
    out = clock(loop, 1.0, 1.0 + CFG.max_input_age_s + 1.0)
    scans = [msg for name, msg in out if name == "scan"]
    clouds = [msg for name, msg in out if name == "cloud2d"]
    assert len(scans) == len(clouds) and 9 <= len(scans) <= 11  # 10 Hz over the stale second
    assert all(not s.valid and s.ranges.size == 0 for s in scans)
    assert all(not c.valid and len(c.points) == 0 for c in clouds)
    assert scans[0].stamp > 1.0 + CFG.max_input_age_s


def test_a_revolution_the_pipeline_refuses_is_counted_and_publishes_nothing():
    loop = Loop(PerceptionCore(CFG))
    clock(loop, 0.9, 1.0)
    good = revolution(1.0)
    # decoding checks the dtype on the bus; the pipeline checks it again
    bad = m.LidarPoints(stamp=1.0, points=np.zeros((4, 3)), ring=np.zeros(4, np.uint16))
    loop.offer("lidar", good)
    loop.tick()
    loop.offer("lidar", bad)
    assert loop.tick() == []
    assert loop.rejects and loop.rejects[-1][0] == "lidar"


def test_after_a_time_restart_the_wait_starts_again():
    core = PerceptionCore(CFG)
    loop = Loop(core)
    clock(loop, 99.0, 100.0)
    loop.offer("lidar", revolution(100.0))
    loop.tick()
    loop.forget()
    core.on_time_restart()  # what LiveLoop does when sim time starts again
    out = clock(loop, 0.0, 0.3)
    assert out and all(not msg.valid for _, msg in out)  # no revolution of the new run yet
