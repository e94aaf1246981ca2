"""Where the amcl localizer's belief starts when nobody injects a pose: the initial-pose hint
while there is no belief, a command always winning over it, global localisation when no hint
comes in time or the hint is unusable (services/localizer/initial_pose.py, AmclLocalizer.start).
Pure: the policy on its own, then the bus-free AmclLocalizer on the synthetic room."""

from __future__ import annotations

import math

import numpy as np
import pytest
from localizer_msgs import odom_msg, scan_msg

from bench.fixtures import localizer as syn
from common import messages as m
from services.localizer.amcl_node import AmclLocalizer
from services.localizer.config import LocalizerConfig
from services.localizer.dead_reckoning import DeadReckoning
from services.localizer.initial_pose import StartAction, StartPolicy, pose_from_hint

HINT = m.InitialPose(stamp=0.0, x_m=1.0, y_m=1.0, yaw_rad=0.0, source="sim world start")
WAIT_S = 3.0


@pytest.fixture(scope="module")
def room():
    return syn.room_map()


def odom_at(stamp: float, pose=(0.0, 0.0, 0.0)) -> tuple[float, np.ndarray]:
    return stamp, np.array(pose, dtype=float)


def test_pose_from_hint_follows_the_odometry_since_the_hint():
    hint = m.InitialPose(stamp=5.0, x_m=2.0, y_m=3.0, yaw_rad=math.pi / 2,
                         odom_x_m=10.0, odom_y_m=0.0, odom_yaw_rad=0.0)
    # odometry moved 1 m forward and turned 0.2 rad since the hint
    pose = pose_from_hint(hint, np.array([11.0, 0.0, 0.2]))
    np.testing.assert_allclose(pose, [2.0, 4.0, math.pi / 2 + 0.2], atol=1e-12)


def test_policy_waits_for_odometry_then_takes_the_hint():
    policy = StartPolicy(wait_s=WAIT_S)
    assert policy.decide(has_belief=False, hint=HINT, odom=None).action is StartAction.KEEP
    assert policy.decide(has_belief=False, hint=None, odom=odom_at(7.0)).action is StartAction.WAIT
    late = policy.decide(has_belief=False, hint=HINT, odom=odom_at(9.0, (0.5, 0.0, 0.0)))
    assert late.action is StartAction.HINT and "sim world start" in late.reason
    np.testing.assert_allclose(late.pose, [1.5, 1.0, 0.0])  # the robot moved on since stamp 0


def test_policy_goes_global_when_no_hint_comes_in_time():
    policy = StartPolicy(wait_s=WAIT_S)
    assert policy.decide(has_belief=False, hint=None, odom=odom_at(100.0)).action is StartAction.WAIT
    assert policy.decide(has_belief=False, hint=None,
                         odom=odom_at(100.0 + WAIT_S - 0.02)).action is StartAction.WAIT
    late = policy.decide(has_belief=False, hint=None, odom=odom_at(100.0 + WAIT_S))
    assert late.action is StartAction.GLOBAL and "no initial-pose hint" in late.reason


def test_policy_ignores_the_hint_once_there_is_a_belief_and_a_refused_hint_means_global():
    policy = StartPolicy(wait_s=WAIT_S)
    assert policy.decide(has_belief=True, hint=HINT, odom=odom_at(1.0)).action is StartAction.KEEP
    policy.refuse_hint("off the map")
    refused = policy.decide(has_belief=False, hint=HINT, odom=odom_at(1.1))
    assert refused.action is StartAction.GLOBAL and "off the map" in refused.reason
    with pytest.raises(ValueError):
        StartPolicy(wait_s=-1.0)


def amcl(room, **overrides) -> AmclLocalizer:
    return AmclLocalizer(room, LocalizerConfig(method="amcl", initial_pose_wait_s=WAIT_S,
                                               **overrides))


def estimate(loc: AmclLocalizer, room, truth, stamp: float, odom=None) -> m.PoseEstimate:
    """Odometry at the scan's stamp (by default truth − (1, 1): it started at the hint) and one
    scan of the room from ``truth``; the pose the localizer publishes for it."""
    odom = (truth[0] - 1.0, truth[1] - 1.0, truth[2]) if odom is None else odom
    loc.add_odometry(odom_msg(stamp, odom))
    return loc.on_scan(scan_msg(room, truth, stamp)).pose


def test_localizer_starts_from_the_hint_only_while_it_has_no_belief(room):
    loc = amcl(room)
    assert not loc.has_belief
    loc.start(HINT)  # no odometry yet: nothing to move the hint on with
    assert not loc.has_belief
    first = estimate(loc, room, (1.0, 1.0, 0.0), 0.1)
    assert not first.valid  # no belief: the pose is published as invalid
    assert loc.start(HINT) == "" and loc.has_belief
    pose = estimate(loc, room, (1.0, 1.0, 0.0), 0.2)
    assert pose.valid and math.hypot(pose.x_m - 1.0, pose.y_m - 1.0) < 0.1
    # carried to (4, 4.5) unseen by odometry, then a set_pose command: it wins, and the hint
    # (which, moved on by odometry, still says (1, 1)) is not taken again
    reply = loc.handle(m.LocalizerCommand(stamp=0.3, x_m=4.0, y_m=4.5, yaw_rad=0.0,
                                          covariance=np.diag([1e-4, 1e-4, 1e-4])))
    assert reply.ok
    loc.start(HINT)
    moved = estimate(loc, room, (4.0, 4.5, 0.0), 0.3, odom=(0.0, 0.0, 0.0))
    assert math.hypot(moved.x_m - 4.0, moved.y_m - 4.5) < 0.05, moved


def test_a_set_pose_before_the_hint_keeps_the_hint_out(room):
    loc = amcl(room)
    loc.add_odometry(odom_msg(0.0, (0.0, 0.0, 0.0)))
    assert loc.handle(m.LocalizerCommand(stamp=0.0, x_m=2.0, y_m=2.0, yaw_rad=0.0,
                                         covariance=np.diag([1e-4, 1e-4, 1e-4]))).ok
    loc.start(HINT)  # the belief came from the command: the hint (at (1, 1)) is not looked at
    pose = estimate(loc, room, (2.0, 2.0, 0.0), 0.1, odom=(0.0, 0.0, 0.0))
    assert math.hypot(pose.x_m - 2.0, pose.y_m - 2.0) < 0.05, pose


def test_no_hint_means_global_localisation_after_the_wait(room):
    loc = amcl(room)
    for k in range(int(WAIT_S * 10)):
        estimate(loc, room, (1.5, 2.0, 0.3), 0.1 * k)
        loc.start(None)
        assert not loc.has_belief, f"went global at {0.1 * k:.1f} s, before the wait was over"
    estimate(loc, room, (1.5, 2.0, 0.3), WAIT_S)
    loc.start(None)
    assert loc.has_belief  # spread over the free space: global localisation


def test_a_hint_off_the_map_is_refused_and_the_localizer_goes_global(room):
    loc = amcl(room)
    loc.add_odometry(odom_msg(0.0, (0.0, 0.0, 0.0)))
    off_map = m.InitialPose(stamp=0.0, x_m=-40.0, y_m=1.0, yaw_rad=0.0)
    reason = loc.start(off_map)
    assert "outside the map" in reason and not loc.has_belief
    assert loc.start(off_map) == "" and loc.has_belief  # global, the same hint is not retried


def test_an_explicit_initial_pose_option_is_three_numbers():
    assert LocalizerConfig(initial_pose=(1.0, 2.0, 0.5)).initial_pose == (1.0, 2.0, 0.5)
    with pytest.raises(ValueError):
        LocalizerConfig(initial_pose=(1.0, 2.0))
    with pytest.raises(ValueError):
        LocalizerConfig(initial_pose=(1.0, 2.0, 0.0), start_global=True)
    assert LocalizerConfig().method == "amcl" and LocalizerConfig().initial_pose == ()


def test_dead_reckoning_from_the_hint_starts_at_the_hints_odometry_not_the_first_sample():
    hint = m.InitialPose(stamp=0.0, x_m=7.0, y_m=21.0, yaw_rad=0.0)  # odometry read zero then
    reckoner = DeadReckoning.from_hint(hint)
    # the first sample this localizer sees is 1 m on from the start (it started late)
    assert reckoner.pose_in_map(odom_msg(30.0, (1.0, 0.0, 0.0))) == pytest.approx((8.0, 21.0, 0.0))
