"""The amcl method's message handling without a bus: odometry history, scan checks, commands,
bad input keeping the filter's state, tracking a drive on the synthetic room; localisation
scoring (common.loc_eval); the localizer's message types round-trip."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from localizer_msgs import INCREMENT_RAD, N_BEAMS, odom_msg, scan_msg

from bench.fixtures import localizer as syn
from common import messages as m
from common.loc_eval import LocalizationErrors
from services.localizer.amcl import ScanInputError, StampError
from services.localizer.amcl_node import AmclLocalizer, scan_points
from services.localizer.config import LocalizerConfig
from services.localizer.dead_reckoning import DeadReckoning
from services.localizer.odom_history import OdomHistory


@pytest.fixture(scope="module")
def room():
    return syn.room_map()


def straight_drive(room, loc: AmclLocalizer, *, t0_s: float, seconds: float, y_m: float = 1.0):
    """Drive east at 0.5 m/s from x = 1 + 0.5·t0; odometry = truth − (1, y) (odom starts at 0)."""
    out = []
    for k in range(int(seconds * 10)):
        t = t0_s + 0.1 * k
        for j in range(5):
            ts = t - 0.08 + 0.02 * j
            if ts > loc.latest_stamp:
                loc.add_odometry(odom_msg(ts, (0.5 * ts, y_m - 1.0, 0.0)))
        loc.add_odometry(odom_msg(t + 0.02, (0.5 * (t + 0.02), y_m - 1.0, 0.0)))
        out.append(loc.on_scan(scan_msg(room, (1.0 + 0.5 * t, y_m, 0.0), t, seed=k)))
    return out


def test_odom_history_interpolates_and_rejects_time_going_back():
    h = OdomHistory(span_s=1.0, max_gap_s=0.1)
    h.add(0.0, (0.0, 0.0, math.pi - 0.1))
    h.add(0.1, (1.0, 2.0, -math.pi + 0.1))  # crosses ±π
    x, y, yaw = h.pose_at(0.05)
    assert (x, y) == pytest.approx((0.5, 1.0))
    assert abs(abs(yaw) - math.pi) < 1e-9  # the short way round, not through 0
    assert h.pose_at(0.15)[0] == pytest.approx(1.0)  # nearest, within the gap
    with pytest.raises(StampError):
        h.pose_at(0.35)
    with pytest.raises(StampError):
        h.add(0.05, (0.0, 0.0, 0.0))
    for k in range(2, 40):
        h.add(0.1 * k, (k, 0.0, 0.0))
    with pytest.raises(StampError):  # older than the kept span
        h.pose_at(0.5)


def test_scan_points_checks_length_and_values(room):
    scan = scan_msg(room, (3.0, 3.0, 0.0), 0.0)
    points = scan_points(scan)
    assert points.shape[1] == 2 and 600 < points.shape[0] <= N_BEAMS
    r = np.hypot(points[:, 0], points[:, 1])
    assert r.min() > 2.3 and r.max() < 5.0  # cabinet 2.4 m, walls 3 m, corners beyond the crop
    too_long = m.LaserScan(stamp=0.0, ranges=np.ones(N_BEAMS + 40, np.float32),
                           angle_increment_rad=INCREMENT_RAD)
    neg_inf = m.LaserScan(stamp=0.0, ranges=np.full(N_BEAMS, -np.inf, np.float32),
                          angle_increment_rad=INCREMENT_RAD)
    for bad in (too_long, neg_inf):
        with pytest.raises(ScanInputError):
            scan_points(bad)


def test_tracks_a_drive_from_an_offset_start_and_publishes_the_correction(room):
    cfg = LocalizerConfig(method="amcl", initial_pose=(1.2, 0.85, 0.08))
    loc = AmclLocalizer(room, cfg)
    loc.set_pose(np.array([1.2, 0.85, 0.08]), loc.initial_covariance)
    out = straight_drive(room, loc, t0_s=0.0, seconds=6.0)
    last = out[-1]
    truth_x = 1.0 + 0.5 * last.pose.stamp
    assert last.pose.valid and last.pose.source == "amcl"
    assert math.hypot(last.pose.x_m - truth_x, last.pose.y_m - 1.0) < 0.08
    assert abs(last.pose.yaw_rad) < math.radians(2.0)
    assert last.pose.covariance.shape == (3, 3) and last.pose.covariance[0, 0] < 0.05
    # map_from_odom maps odometry (which started at 0, 0) onto the map: ≈ (1, 1, 0)
    c = last.correction
    assert c is not None and (c.x_m, c.y_m) == pytest.approx((1.0, 1.0), abs=0.08)


def test_bad_input_leaves_the_belief_unchanged(room):
    loc = AmclLocalizer(room, LocalizerConfig(method="amcl"))
    loc.set_pose(np.array([1.0, 1.0, 0.0]), loc.initial_covariance)
    straight_drive(room, loc, t0_s=0.0, seconds=2.0)
    before = (loc._pf.particles.copy(), loc._pf.map_from_odom)
    with pytest.raises(StampError):
        loc.add_odometry(odom_msg(0.5, (0.0, 0.0, 0.0)))  # back in time
    with pytest.raises(StampError):
        loc.on_scan(scan_msg(room, (2.0, 1.0, 0.0), 99.0))  # no odometry near that stamp
    with pytest.raises(ScanInputError):
        loc.on_scan(m.LaserScan(stamp=1.95, ranges=np.ones(N_BEAMS * 2, np.float32),
                                angle_increment_rad=INCREMENT_RAD))
    reply = loc.handle(m.LocalizerCommand(stamp=0.0, action="set_pose", x_m=40.0, y_m=1.0,
                                          covariance=np.eye(3) * 0.01))
    assert reply.code == "POSE_REJECTED" and "outside the map" in reply.message
    assert loc.handle(m.LocalizerCommand(stamp=0.0, action="teleport",
                                         covariance=np.eye(3))).code == "UNKNOWN_ACTION"
    np.testing.assert_array_equal(loc._pf.particles, before[0])
    np.testing.assert_array_equal(loc._pf.map_from_odom, before[1])


def test_no_belief_means_invalid_poses_until_a_command(room):
    loc = AmclLocalizer(room, LocalizerConfig(method="amcl"))
    loc.add_odometry(odom_msg(0.0, (0.0, 0.0, 0.0)))
    out = loc.on_scan(scan_msg(room, (1.0, 1.0, 0.0), 0.0))
    assert not out.pose.valid and out.correction is None
    reply = loc.handle(m.LocalizerCommand(stamp=0.0, action="set_pose", x_m=1.0, y_m=1.0,
                                          covariance=np.diag([0.01, 0.01, 0.003])))
    assert reply.ok
    loc.add_odometry(odom_msg(0.1, (0.0, 0.0, 0.0)))
    assert loc.on_scan(scan_msg(room, (1.0, 1.0, 0.0), 0.1)).pose.valid


def test_loc_eval_scores_against_the_nearest_truth():
    ev = LocalizationErrors()
    for k in range(100):
        t = 0.02 * k
        ev.add_truth(m.GroundTruth(stamp=t, x_m=t, y_m=0.0, yaw_rad=0.0))
        ev.add_odom(m.Odometry(stamp=t, x_m=5.0 + 1.1 * t, y_m=0.0, yaw_rad=0.0))  # 10 % long
    for k in range(10):
        t = 0.2 * k + 0.001
        ev.add_pose(m.PoseEstimate(stamp=t, x_m=t + 0.03, y_m=0.04, yaw_rad=math.radians(1.0),
                                   covariance=np.eye(3)))
    ev.add_pose(m.PoseEstimate(stamp=50.0, x_m=9.0, covariance=np.eye(3)))  # no truth: unscored
    ev.add_pose(m.PoseEstimate(stamp=0.5, covariance=np.eye(3), valid=False))
    s = ev.summary()
    assert s["loc_err_mean_m"] == pytest.approx(0.05, abs=2e-3)
    assert s["loc_yaw_err_mean_deg"] == pytest.approx(1.0, abs=1e-3)
    assert s["loc_poses_scored"] == 10 and s["loc_poses_invalid"] == 1
    assert s["loc_lost_fraction"] == 0.0
    assert s["odom_err_max_m"] == pytest.approx(0.1 * 1.98, abs=1e-3)


@pytest.mark.parametrize("msg", [
    m.MapFromOdom(stamp=1.5, x_m=0.2, y_m=-0.1, yaw_rad=0.05, source="amcl"),
    m.LocalizerCommand(stamp=2.0, action="global_localise", covariance=np.eye(3)),
])
def test_localizer_messages_round_trip(msg):
    back = m.decode(m.encode(msg), type(msg))
    for name in ("stamp", "x_m", "y_m", "yaw_rad"):
        assert getattr(back, name) == getattr(msg, name)
    other = m.LocalizerCommand if isinstance(msg, m.MapFromOdom) else m.MapFromOdom
    with pytest.raises(m.MessageError):
        m.decode(m.encode(msg), other)
    with pytest.raises(m.MessageError):  # non-finite pose fields never decode
        m.decode(m.encode(dataclasses.replace(msg, x_m=math.nan)), type(msg))


def test_dead_reckoning_follows_odometry_from_the_start_pose():
    reckoner = DeadReckoning(np.array([1.0, 2.0, math.pi / 2]))
    assert reckoner.pose_in_map(odom_msg(0.0, (5.0, 5.0, 0.0))) == pytest.approx((1.0, 2.0, math.pi / 2))
    x, y, yaw = reckoner.pose_in_map(odom_msg(0.1, (6.0, 5.0, 0.1)))  # 1 m forward in odom
    assert (x, y, yaw) == pytest.approx((1.0, 3.0, math.pi / 2 + 0.1))
    with pytest.raises(StampError):
        reckoner.pose_in_map(odom_msg(0.1, (7.0, 5.0, 0.1)))


def test_pose_at_the_latest_odometry_follows_between_scans(room):
    loc = AmclLocalizer(room, LocalizerConfig(method="amcl"))
    assert loc.pose_at_latest_odom() is None  # no belief yet
    loc.set_pose(np.array([1.0, 1.0, 0.0]), loc.initial_covariance)
    straight_drive(room, loc, t0_s=0.0, seconds=3.0)  # last scan at 2.9 s, odometry to 2.92 s
    loc.add_odometry(odom_msg(3.5, (1.75, 0.0, 0.0)))  # truth (2.75, 1.0), no scan since
    pose = loc.pose_at_latest_odom()
    assert pose is not None and pose.stamp == 3.5 and pose.valid
    assert (pose.x_m, pose.y_m) == pytest.approx((2.75, 1.0), abs=0.06)
