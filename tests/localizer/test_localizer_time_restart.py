"""When sim time starts again (the sim restarted), the localizers' stamp-ordered state starts
again too: without it every odometry sample of the new run is refused as going back in time."""

from __future__ import annotations

import numpy as np
import pytest
from localizer_msgs import odom_msg, scan_msg

from services.localizer import synthetic as syn
from services.localizer.amcl import StampError
from services.localizer.amcl_node import AmclLocalizer
from services.localizer.config import LocalizerConfig
from services.localizer.dead_reckoning import DeadReckoning


def test_amcl_restart_takes_the_new_runs_odometry_and_needs_an_initial_pose_again():
    room = syn.room_map()
    loc = AmclLocalizer(room, LocalizerConfig(method="amcl"))
    loc.set_pose(np.array([1.0, 1.0, 0.0]), loc.initial_covariance)
    for k in range(5):
        loc.add_odometry(odom_msg(50.0 + 0.02 * k, (0.0, 0.0, 0.0)))
    with pytest.raises(StampError):
        loc.add_odometry(odom_msg(0.02, (0.0, 0.0, 0.0)))  # the new run, refused
    loc.restart()
    assert loc.awaiting_initial_pose and loc.pose_at_latest_odom() is None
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
