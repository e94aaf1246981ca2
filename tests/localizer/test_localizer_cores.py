"""The localizer's cores ticked through ``common.runner.Loop``: amcl paced by the odometry (a pose
per odometry step, the correction per scan) or by the scans, bad input and refused commands
reported, the time restart; dead reckoning from the hint; ground truth republished."""

from __future__ import annotations

import math

import numpy as np
import pytest
from localizer_msgs import odom_msg, scan_msg

from bench.fixtures import localizer as syn
from common import messages as m
from common.runner import Loop
from services.localizer.amcl_node import AmclCore
from services.localizer.config import LocalizerConfig
from services.localizer.core import GroundTruthCore
from services.localizer.dead_reckoning import OdometryCore


@pytest.fixture(scope="module")
def room():
    return syn.room_map()


def drive(loop: Loop, room, *, t0_s: float, seconds: float) -> list[tuple[str, m.Message]]:
    """East at 0.5 m/s from (1, 1): 50 Hz odometry (= truth - (1, 1)), a scan every 0.1 s
    offered after the odometry of its stamp, one tick per odometry sample; every output."""
    out: list[tuple[str, m.Message]] = []
    for k in range(int(seconds * 50)):
        t = round(t0_s + 0.02 * k, 4)
        loop.offer("odom", odom_msg(t, (0.5 * t, 0.0, 0.0)))
        if k % 5 == 0:
            loop.offer("scan", scan_msg(room, (1.0 + 0.5 * t, 1.0, 0.0), t, seed=k))
        out.extend(loop.tick() or [])
    return out


def of(out, name: str) -> list:
    return [msg for n, msg in out if n == name]


def test_amcl_at_the_odometry_rate_tracks_a_drive_and_corrects_per_scan(room):
    loop = Loop(AmclCore(room, LocalizerConfig(method="amcl", initial_pose=(1.1, 0.9, 0.0))))
    assert loop.spec.trigger == "odom"
    out = drive(loop, room, t0_s=0.0, seconds=4.0)
    poses, corrections = of(out, "pose"), of(out, "map_from_odom")
    assert len(poses) == 200 and [p.stamp for p in poses] == sorted(p.stamp for p in poses)
    assert 30 <= len(corrections) <= 40  # one per scan, once the filter has an estimate
    end = poses[-1]
    assert end.valid and end.source == "amcl"
    assert math.hypot(end.x_m - (1.0 + 0.5 * end.stamp), end.y_m - 1.0) < 0.1


def test_amcl_at_the_scan_rate_publishes_one_pose_per_scan_with_its_stamp(room):
    cfg = LocalizerConfig(method="amcl", initial_pose=(1.1, 0.9, 0.0), pose_at_odom_rate=False)
    loop = Loop(AmclCore(room, cfg))
    assert loop.spec.trigger == "scan"
    out = drive(loop, room, t0_s=0.0, seconds=2.0)
    poses = of(out, "pose")
    assert [p.stamp for p in poses] == pytest.approx([0.1 * k for k in range(20)])


def test_amcl_reports_bad_input_and_refused_commands_with_the_next_step(room):
    loop = Loop(AmclCore(room, LocalizerConfig(method="amcl", initial_pose=(1.1, 0.9, 0.0))))
    drive(loop, room, t0_s=0.0, seconds=1.0)
    reply = loop.answer("localizer_cmd", m.LocalizerCommand(
        stamp=0.0, action="set_pose", x_m=-30.0, y_m=2.0, covariance=np.eye(3) * 0.01))
    assert isinstance(reply, m.Reply) and reply.code == "POSE_REJECTED"
    loop.offer("odom", odom_msg(0.5, (0.0, 0.0, 0.0)))  # back in time
    loop.offer("scan", m.LaserScan(stamp=1.0, ranges=np.ones(900, np.float32),
                                   angle_increment_rad=2 * math.pi / 720))  # more than a turn
    loop.tick()
    assert sorted(where for where, _ in loop.rejects) == ["localizer_cmd", "odom", "scan"]
    invalid = loop.invalid("localizer_cmd", "not msgpack")
    assert isinstance(invalid, m.Reply) and invalid.code == "INVALID_REQUEST"


def test_amcl_without_a_start_takes_the_hint_and_restarts_with_sim_time(room):
    core = AmclCore(room, LocalizerConfig(method="amcl"))
    loop = Loop(core)
    loop.offer("initial_pose", m.InitialPose(stamp=0.0, x_m=1.0, y_m=1.0, yaw_rad=0.0,
                                             odom_x_m=0.0, odom_y_m=0.0, odom_yaw_rad=0.0))
    drive(loop, room, t0_s=0.0, seconds=1.0)
    assert core.loc.has_belief
    loop.forget()
    core.on_time_restart()  # what LiveLoop does when sim time starts again
    assert not core.loc.has_belief
    out = drive(loop, room, t0_s=0.0, seconds=0.5)  # no hint of the new run yet
    assert of(out, "pose") == []  # no belief: nothing at the odometry rate


def test_dead_reckoning_starts_from_the_hint_and_publishes_a_pose_per_sample():
    loop = Loop(OdometryCore(LocalizerConfig(method="odometry")))
    loop.offer("odom", odom_msg(0.0, (0.0, 0.0, 0.0)))
    assert loop.tick() == []  # no start known yet
    loop.offer("initial_pose", m.InitialPose(stamp=0.0, x_m=2.0, y_m=1.0, yaw_rad=0.0,
                                             odom_x_m=0.0, odom_y_m=0.0, odom_yaw_rad=0.0))
    for k in range(1, 4):
        loop.offer("odom", odom_msg(0.02 * k, (0.01 * k, 0.0, 0.0)))
    poses = of(loop.tick(), "pose")
    assert [p.stamp for p in poses] == pytest.approx([0.02, 0.04, 0.06])
    assert poses[-1].x_m == pytest.approx(2.03) and poses[-1].source == "odometry"
    loop.offer("odom", odom_msg(0.01, (0.0, 0.0, 0.0)))  # back in time
    assert loop.tick() == [] and loop.rejects[-1][0] == "odom"


def test_ground_truth_is_republished_as_the_pose():
    cfg = LocalizerConfig(method="ground_truth")
    loop = Loop(GroundTruthCore(cfg))
    for k in range(3):
        loop.offer("ground_truth", m.GroundTruth(stamp=0.02 * k, x_m=1.0 + k, y_m=2.0))
    poses = of(loop.tick(), "pose")
    assert [p.x_m for p in poses] == [1.0, 2.0, 3.0] and poses[0].source == "ground_truth"
    assert poses[0].covariance[0, 0] == pytest.approx(cfg.position_std_m**2)
