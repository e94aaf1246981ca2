"""When sim time starts again (the sim restarted), the localizers' stamp-ordered state starts
again too: without it every odometry sample of the new run is refused as going back in time. And
one odometry sample stamped ahead (inside the time-sanity margin) holds them for REWIND_AFTER
samples, not until sim time passes it."""

from __future__ import annotations

import numpy as np
import pytest
from localizer_msgs import odom_msg, scan_msg

from bench.fixtures import localizer as syn
from services.localizer.amcl import StampError
from services.localizer.amcl_node import AmclLocalizer
from services.localizer.config import LocalizerConfig
from services.localizer.dead_reckoning import DeadReckoning
from services.localizer.odom_history import REWIND_AFTER, OdomHistory


def test_amcl_restart_takes_the_new_runs_odometry_and_needs_an_initial_pose_again():
    room = syn.room_map()
    loc = AmclLocalizer(room, LocalizerConfig(method="amcl"))
    loc.set_pose(np.array([1.0, 1.0, 0.0]), loc.initial_covariance)
    for k in range(5):
        loc.add_odometry(odom_msg(50.0 + 0.02 * k, (0.0, 0.0, 0.0)))
    with pytest.raises(StampError):
        loc.add_odometry(odom_msg(0.02, (0.0, 0.0, 0.0)))  # the new run, refused
    loc.restart()
    assert not loc.has_belief and loc.pose_at_latest_odom() is None
    loc.add_odometry(odom_msg(0.02, (0.0, 0.0, 0.0)))
    loc.set_pose(np.array([1.0, 1.0, 0.0]), loc.initial_covariance)
    loc.add_odometry(odom_msg(0.1, (0.0, 0.0, 0.0)))
    out = loc.on_scan(scan_msg(room, (1.0, 1.0, 0.0), 0.1))
    assert out.pose.stamp == 0.1
    pose = loc.pose_at_latest_odom()
    assert pose is not None and pose.stamp == 0.1


def test_dead_reckoning_restarts_at_the_start_pose():
    dr = DeadReckoning(np.array([1.0, 2.0, 0.0]))
    dr.pose_in_map(odom_msg(50.0, (0.0, 0.0, 0.0)))
    assert dr.pose_in_map(odom_msg(50.1, (3.0, 0.0, 0.0))) == pytest.approx((4.0, 2.0, 0.0))
    with pytest.raises(StampError):
        dr.pose_in_map(odom_msg(0.02, (0.0, 0.0, 0.0)))
    dr.restart()
    assert dr.pose_in_map(odom_msg(0.02, (0.0, 0.0, 0.0))) == pytest.approx((1.0, 2.0, 0.0))


def test_one_future_odometry_sample_holds_the_history_for_rewind_after_samples_only():
    h = OdomHistory(span_s=2.0, max_gap_s=0.1)
    for k in range(50):
        h.add(10.0 + 0.02 * k, (0.01 * k, 0.0, 0.0))
    h.add(14.0, (9.0, 9.0, 0.0))  # one bad stamp inside the time-sanity margin
    refused = 0
    for k in range(50, 100):
        try:
            h.add(10.0 + 0.02 * k, (0.01 * k, 0.0, 0.0))
        except StampError:
            refused += 1
    assert refused == REWIND_AFTER - 1
    assert h.latest_stamp == pytest.approx(10.0 + 0.02 * 99)
    assert h.pose_at(11.9)[0] == pytest.approx(0.95)  # the bad sample is gone


def test_interleaved_good_samples_are_not_rewound_by_one_bad_one():
    h = OdomHistory(span_s=2.0, max_gap_s=0.1)
    h.add(10.0, (0.0, 0.0, 0.0))
    for k in range(1, 60):
        h.add(10.0 + 0.02 * k, (0.0, 0.0, 0.0))
        with pytest.raises(StampError):
            h.add(5.0 + 0.02 * k, (1.0, 0.0, 0.0))  # a replay of older samples, interleaved
    assert h.latest_stamp == pytest.approx(10.0 + 0.02 * 59)


def test_dead_reckoning_rewinds_after_one_future_sample():
    dr = DeadReckoning(np.array([0.0, 0.0, 0.0]))
    dr.pose_in_map(odom_msg(10.0, (0.0, 0.0, 0.0)))
    dr.pose_in_map(odom_msg(14.0, (5.0, 0.0, 0.0)))
    results = []
    for k in range(1, REWIND_AFTER + 1):
        try:
            results.append(dr.pose_in_map(odom_msg(10.0 + 0.02 * k, (0.01 * k, 0.0, 0.0))))
        except StampError:
            results.append(None)
    assert results[:-1] == [None] * (REWIND_AFTER - 1)
    assert results[-1] == pytest.approx((0.01 * REWIND_AFTER, 0.0, 0.0))
