"""Robot physics without the bus: straight drive, turn in place with documented slip, walls,
limits, collisions."""

import math

import numpy as np
import pytest
from simkit import drive_by_odometry, open_world, run, simulator

from services.sim.world import load_world


def test_straight_5_m_ground_truth_within_2_cm():
    sim = simulator(open_world(), seed=3)
    tick = drive_by_odometry(sim, distance_m=5.0)
    gt = tick.messages["ground_truth"]
    assert abs(math.hypot(gt.x_m, gt.y_m) - 5.0) < 0.02
    assert abs(gt.y_m) < 0.02 and gt.collisions == 0


@pytest.mark.parametrize("slip", [0.01, 0.03])
def test_turn_in_place_odometry_yaw_error_inside_the_slip_band(slip):
    """Documented band: odometry over-reports a full turn by slip·360° (±0.5° of encoder noise)."""
    sim = simulator(open_world(start=(1.0, 2.0, 0.3)), seed=5, odom_yaw_slip=slip)
    gt = drive_by_odometry(sim, turn_rad=2 * math.pi).messages["ground_truth"]
    true_turn_rad = 2 * math.pi + math.remainder(gt.yaw_rad - 0.3, 2 * math.pi)  # just under 360°
    error_deg = math.degrees(2 * math.pi - true_turn_rad)
    expected_deg = 360.0 * slip / (1 + slip)
    assert abs(error_deg - expected_deg) < 0.5, (error_deg, expected_deg)
    assert math.hypot(gt.x_m - 1.0, gt.y_m - 2.0) < 0.05


def test_driving_into_a_wall_stops_with_one_collision_and_no_penetration():
    sim = simulator(load_world("indoor_square"))  # start (1, 1), facing the wall at x = 6
    ticks = run(sim, 1.0, 0.0, 9.0)
    gt = ticks[-1].messages["ground_truth"]
    front_m = gt.x_m + 0.40
    assert 5.98 < front_m < 6.0 + 0.01
    assert sim.physics.penetration_m() < 0.01
    assert gt.collisions == 1 and gt.in_contact
    assert max(t.messages["ground_truth"].collisions for t in ticks) == 1


def test_backing_off_and_hitting_again_counts_two():
    sim = simulator(load_world("indoor_square"))
    run(sim, 1.0, 0.0, 7.0)
    run(sim, -0.5, 0.0, 2.0)
    assert not sim.physics.in_contact
    ticks = run(sim, 1.0, 0.0, 3.0)
    assert ticks[-1].messages["ground_truth"].collisions == 2


def test_sliding_along_a_wall_at_an_angle_never_passes_through():
    sim = simulator(load_world("indoor_square"))
    run(sim, 0.0, 0.8, 1.0)  # turn to about 40° (north-east)
    ticks = run(sim, 1.0, 0.0, 12.0)
    xs = [t.messages["ground_truth"].x_m for t in ticks]
    ys = [t.messages["ground_truth"].y_m for t in ticks]
    assert max(xs) < 6.0 - 0.38 and max(ys) < 6.0 - 0.38
    assert sim.physics.penetration_m() < 0.01


def test_velocity_and_acceleration_limits():
    sim = simulator(open_world(), max_speed_mps=1.0, max_accel_mps2=1.5)
    ticks = run(sim, 5.0, 9.0, 0.2)  # within the sane range, beyond the limits
    v = [t.messages["odom"].v_mps for t in ticks]
    assert v[-1] <= 1.5 * 0.2 + 0.02  # ramped at 1.5 m/s²
    ticks = run(sim, 5.0, 9.0, 2.0)
    gt = [t.messages["ground_truth"] for t in ticks]
    w_true = np.diff(np.unwrap([g.yaw_rad for g in gt])) * sim.cfg.odom_hz
    assert np.max(np.abs(w_true)) <= 1.5 + 1e-3
    assert max(abs(t.messages["odom"].v_mps) for t in ticks) < 1.0 * 1.05


def test_odometry_runs_at_the_configured_rate():
    sim = simulator(open_world(), odom_hz=25.0)
    ticks = run(sim, 0.5, 0.0, 1.0)
    stamps = [t.stamp for t in ticks]
    assert len(ticks) == 25 and np.allclose(np.diff(stamps), 0.04)
    assert sum("lidar" in t.messages for t in ticks) == 10
