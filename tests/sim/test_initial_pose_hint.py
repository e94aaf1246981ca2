"""The simulator's initial-pose hint: the world's start with odometry at zero, stamp 0, sent on
the first tick and then unchanged at its key's rate (1 Hz sim), so a localizer that starts late
still gets it; a teleport withdraws it (it would now put a new localizer in the wrong place)."""

import pytest
from simkit import open_world, run, simulator

from common.keys import key


@pytest.fixture
def sim():
    s = simulator(open_world(start=(2.0, -1.0, 0.5)))
    yield s
    s.close()


def test_the_hint_is_the_start_sent_first_and_then_at_one_hertz(sim):
    ticks = run(sim, 0.5, 0.2, 3.0)
    hints = [(t.stamp, t.messages["initial_pose"]) for t in ticks if "initial_pose" in t.messages]
    assert key("initial_pose").rate_hz == 1
    assert [round(stamp, 2) for stamp, _ in hints] == [0.02, 1.0, 2.0, 3.0]
    for _, hint in hints:  # the same message each time, however far the robot has driven
        assert (hint.stamp, hint.x_m, hint.y_m, hint.yaw_rad) == (0.0, 2.0, -1.0, 0.5)
        assert (hint.odom_x_m, hint.odom_y_m, hint.odom_yaw_rad) == (0.0, 0.0, 0.0)
        assert hint.source == "sim world start"


def test_a_teleport_withdraws_the_hint(sim):
    run(sim, 0.0, 0.0, 0.5)
    sim.teleport(5.0, 5.0, 0.0)
    assert not any("initial_pose" in t.messages for t in run(sim, 0.0, 0.0, 2.5))
