"""AMCL-class particle filter on a synthetic room map: models, convergence, determinism, input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.fixtures import localizer as syn
from common.grid import FREE_PX, OCCUPIED_PX, GridSpec, OccupancyMap
from services.localizer.amcl import (
    AmclConfig,
    InitialPoseError,
    NotInitialisedError,
    OdometryInputError,
    ParticleFilter,
    ScanInputError,
    StampError,
    points_from_ranges,
)
from services.localizer.amcl.kld import kld_bound, kld_sample_count
from services.localizer.amcl.likelihood_field import LikelihoodField, obstacle_distance_m
from services.localizer.amcl.motion_model import OdometryNoise, sample_odometry_motion
from services.localizer.amcl.pose2d import compose, invert, relative, wrap_rad
from services.localizer.amcl.resampling import low_variance_indices

DT_S = 0.1


@pytest.fixture(scope="module")
def room() -> OccupancyMap:
    return syn.room_map()


@pytest.fixture(scope="module")
def first_lanes() -> np.ndarray:
    return syn.lawnmower_truth((1.0, 1.8), x_range_m=(1.0, 4.6), speed_mps=0.5,
                               turn_rate_radps=0.8, dt_s=DT_S)  # fmt: skip


def _scan(room, pose, seed=0, n_beams=720):
    rng = np.random.default_rng(seed)
    return syn.scan_points(room, pose, n_beams=n_beams, max_range_m=5.0, range_noise_m=0.01,
                           rng=rng)  # fmt: skip


# --- pieces ----------------------------------------------------------------------------------


def test_pose_algebra_round_trips():
    a, b = np.array([1.0, -2.0, 2.5]), np.array([0.3, 0.4, -3.0])
    np.testing.assert_allclose(compose(a, invert(a)), [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(compose(a, relative(a, b)), b, atol=1e-12)
    assert wrap_rad(math.pi) == pytest.approx(-math.pi)


def test_motion_model_mean_and_spread_follow_the_alphas():
    noise = OdometryNoise(alpha1=0.1, alpha2=0.05, alpha3=0.02, alpha4=0.3)
    rng = np.random.default_rng(0)
    start = np.zeros((20000, 3))
    # pure translation of 1 m: trans sd = √α3·d, final yaw sd = √(2·α2)·d (rot1 and rot2)
    moved = sample_odometry_motion(start, odom_from=np.zeros(3), odom_to=np.array([1.0, 0, 0]),
                                   noise=noise, rng=rng)  # fmt: skip
    distance = np.hypot(moved[:, 0], moved[:, 1])
    assert distance.mean() == pytest.approx(1.0, abs=0.005)
    assert distance.std() == pytest.approx(math.sqrt(0.02), rel=0.05)
    heading = np.arctan2(moved[:, 1], moved[:, 0])
    assert heading.std() == pytest.approx(math.sqrt(0.05), rel=0.05)  # rot1 alone
    assert moved[:, 2].std() == pytest.approx(math.sqrt(2 * 0.05), rel=0.05)
    # pure rotation by 1 rad: yaw sd = √α1·θ, translation sd = √α4·θ (a pivot has no heading)
    turned = sample_odometry_motion(start, odom_from=np.zeros(3), odom_to=np.array([0, 0, 1.0]),
                                    noise=noise, rng=rng)  # fmt: skip
    assert turned[:, 2].mean() == pytest.approx(1.0, abs=0.01)
    assert turned[:, 2].std() == pytest.approx(math.sqrt(0.1), rel=0.05)
    radius = np.hypot(turned[:, 0], turned[:, 1])
    assert math.sqrt((radius**2).mean()) == pytest.approx(math.sqrt(0.3), rel=0.05)


def test_motion_model_driving_backwards_is_not_two_half_turns():
    noise = OdometryNoise(0.2, 0.0, 0.01, 0.0)
    start = np.tile([0.0, 0.0, 0.0], (5000, 1))
    moved = sample_odometry_motion(start, odom_from=np.zeros(3), odom_to=np.array([-0.5, 0, 0]),
                                   noise=noise, rng=np.random.default_rng(1))  # fmt: skip
    assert moved[:, 0].mean() == pytest.approx(-0.5, abs=0.01)
    assert np.abs(wrap_rad(moved[:, 2])).max() < 1e-9  # α2 = 0: no yaw noise from translation


def test_obstacle_distance_is_signed_to_the_cell_edges():
    image = np.full((20, 20), FREE_PX, np.uint8)
    image[8:13, 8:13] = OCCUPIED_PX  # a 0.5 m block, cells 0.1 m
    occ = OccupancyMap(image, GridSpec(0.1, 0.0, 0.0, 20, 20))
    dist = obstacle_distance_m(occ, max_dist_m=0.5)
    assert dist[10, 13] == pytest.approx(0.05, abs=1e-3)  # first free cell: half a cell out
    assert dist[10, 15] == pytest.approx(0.25, abs=1e-3)
    assert dist[10, 12] == pytest.approx(-0.05, abs=1e-3)  # edge cell of the block: inside
    assert dist[10, 10] == pytest.approx(-0.25, abs=1e-3)  # the block's centre
    assert dist[0, 0] == pytest.approx(0.5)  # capped


def test_field_is_symmetric_about_the_obstacle_surface():
    image = np.full((20, 20), FREE_PX, np.uint8)
    image[:, :8] = OCCUPIED_PX  # a wall whose surface is the line x = 0.8 m
    occ = OccupancyMap(image, GridSpec(0.1, 0.0, 0.0, 20, 20))
    field = LikelihoodField.from_map(occ, z_hit=0.5, z_rand=0.5, sigma_hit_m=0.2,
                                     max_dist_m=2.0, range_max_m=5.0)  # fmt: skip
    xs = np.array([0.62, 0.77, 0.83, 0.98, 1.21])
    points = np.column_stack([xs, np.full(xs.size, 1.0)])
    d = field.distance_at(np.zeros((1, 3)), points)[0]
    np.testing.assert_allclose(d, [-0.15, -0.05, 0.05, 0.15, 0.45], atol=1e-5)  # cell centres


def test_sensor_model_prefers_the_true_pose(room):
    field = LikelihoodField.from_map(room, z_hit=0.5, z_rand=0.5, sigma_hit_m=0.2,
                                     max_dist_m=2.0, range_max_m=5.0)  # fmt: skip
    truth = np.array([2.0, 1.5, 0.4])
    points = _scan(room, truth)[::12]
    candidates = np.array([truth, truth + [0.2, 0, 0], truth + [0, -0.2, 0], truth + [0, 0, 0.09],
                           truth + [3.0, 2.5, 2.0]])  # fmt: skip
    for combination in ("product", "cube_sum"):
        scores = field.log_weights(candidates, points, combination=combination)
        assert np.argmax(scores) == 0
        assert scores[0] > scores[4]


def test_low_variance_resampling_copies_in_proportion():
    idx = low_variance_indices(np.array([0.5, 0.25, 0.25, 0.0]), 8, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(np.bincount(idx, minlength=4), [4, 2, 2, 0])


def test_kld_bound_and_adaptive_count():
    # Fox 2003 with k = 11 bins, ε = 0.05, z = 0.99: 10/0.1 · (1 − 2/90 + √(2/90)·0.99)³
    expected = math.ceil(100 * (1 - 2 / 90 + math.sqrt(2 / 90) * 0.99) ** 3)
    assert kld_bound(np.array([11]), err=0.05, z=0.99, n_min=1)[0] == expected
    rng = np.random.default_rng(0)
    tight = np.column_stack([rng.normal(2.2, 0.05, (2000, 2)), rng.normal(0.1, 0.02, 2000)])
    spread = np.column_stack([rng.uniform(0, 6, (2000, 2)), rng.uniform(-np.pi, np.pi, 2000)])
    kw = dict(bin_xy_m=0.5, bin_yaw_rad=math.radians(10), err=0.05, z=0.99, n_min=500)
    assert kld_sample_count(tight, **kw) == 500
    assert kld_sample_count(spread, **kw) == 2000


def test_points_from_ranges_skips_no_returns_and_rejects_nan():
    angles = np.array([0.0, math.pi / 2, math.pi])
    points = points_from_ranges(np.array([1.0, np.inf, 2.0]), angles, range_max_m=5.0)
    np.testing.assert_allclose(points, [[1.0, 0.0], [-2.0, 0.0]], atol=1e-12)
    with pytest.raises(ScanInputError):
        points_from_ranges(np.array([1.0, np.nan, 2.0]), angles, range_max_m=5.0)
    with pytest.raises(ScanInputError):
        points_from_ranges(np.array([1.0, 2.0]), angles, range_max_m=5.0)


# --- the filter ------------------------------------------------------------------------------


def test_updates_only_after_moving_enough(room):
    pf = ParticleFilter(room, AmclConfig(), np.random.default_rng(0))
    truth = np.array([2.0, 1.5, 0.0])
    pf.initialise(truth, np.diag([0.01, 0.01, 0.003]))
    points = _scan(room, truth)
    assert pf.update(np.zeros(3), points, stamp=0.0) is not None  # first scan forces an update
    assert pf.update(np.array([0.2, 0.0, 0.1]), points, stamp=0.1) is None
    assert pf.update(np.array([0.26, 0.0, 0.0]), points, stamp=0.2) is not None
    assert pf.update(np.array([0.26, 0.0, 0.21]), points, stamp=0.3) is not None


def test_converges_from_a_wrong_initial_guess(room, first_lanes):
    odom = syn.simulate_odometry(first_lanes, noise=syn.OdometryNoiseModel(),
                                 rng=np.random.default_rng(4))  # fmt: skip
    pf = ParticleFilter(room, AmclConfig(), np.random.default_rng(5))
    guess = first_lanes[0] + [0.5 * math.cos(2.0), 0.5 * math.sin(2.0), math.radians(20)]
    pf.initialise(guess, np.diag([0.5**2, 0.5**2, math.radians(25) ** 2]))
    errors, yaw_errors = [], []
    for i in range(first_lanes.shape[0]):
        est = pf.update(odom[i], _scan(room, first_lanes[i], seed=i, n_beams=360), stamp=i * DT_S)
        if est is not None:
            errors.append(np.hypot(est.x_m - first_lanes[i, 0], est.y_m - first_lanes[i, 1]))
            yaw_errors.append(abs(wrap_rad(est.yaw_rad - first_lanes[i, 2])))
    assert len(errors) > 20
    assert max(errors[5:]) < 0.1  # converged within 5 updates and held
    assert max(yaw_errors[5:]) < math.radians(3)
    assert pf.particles.shape[0] == 500  # KLD shrank the set to min_particles


def test_same_seed_replays_identical_poses(room, first_lanes):
    short = first_lanes[:120]
    odom = syn.simulate_odometry(short, noise=syn.OdometryNoiseModel(),
                                 rng=np.random.default_rng(6))  # fmt: skip
    scans = [_scan(room, pose, seed=i, n_beams=360) for i, pose in enumerate(short)]

    def replay(seed):
        pf = ParticleFilter(room, AmclConfig(), np.random.default_rng(seed))
        pf.initialise(short[0] + [0.2, 0.1, 0.1], np.diag([0.1, 0.1, 0.03]))
        out = [pf.update(odom[i], scans[i], stamp=i * DT_S) for i in range(len(scans))]
        return np.array([[e.x_m, e.y_m, e.yaw_rad, *e.covariance.ravel()] for e in out if e])

    first, again, other = replay(11), replay(11), replay(12)
    assert first.shape[0] > 10
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_global_localisation_spreads_particles_over_free_space(room):
    pf = ParticleFilter(room, AmclConfig(), np.random.default_rng(8))
    pf.initialise([2.0, 1.5, 0.0], np.eye(3) * 1e-4)
    pf.global_localise()
    particles = pf.particles
    assert particles.shape[0] == 2000
    rows, cols = room.spec.world_to_cell(particles[:, 0], particles[:, 1])
    r, c = np.floor(rows + 0.5).astype(int), np.floor(cols + 0.5).astype(int)
    assert room.free[r, c].all()
    assert particles[:, 0].std() > 1.4 and particles[:, 1].std() > 1.4  # uniform over 6 m: 1.7
    assert np.histogram(particles[:, 2], bins=4, range=(-np.pi, np.pi))[0].min() > 400


def test_map_from_odom_carries_the_pose_between_updates(room):
    pf = ParticleFilter(room, AmclConfig(), np.random.default_rng(0))
    truth = np.array([2.0, 1.5, 0.3])
    pf.initialise(truth, np.diag([1e-4, 1e-4, 1e-5]))
    odom0 = np.array([5.0, -1.0, 1.0])  # the odom frame is anywhere
    est = pf.update(odom0, _scan(room, truth), stamp=0.0)
    np.testing.assert_allclose(pf.pose_in_map(odom0), est.pose, atol=1e-9)
    step = np.array([0.1, 0.0, 0.05])
    np.testing.assert_allclose(pf.pose_in_map(compose(odom0, step)), compose(est.pose, step),
                               atol=1e-9)  # fmt: skip
    assert est.covariance.shape == (3, 3) and np.all(np.linalg.eigvalsh(est.covariance) >= 0)


def _snapshot(pf):
    mfo = pf.map_from_odom
    return pf.particles, pf.weights, None if mfo is None else mfo, pf.estimate


@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda pf, ok: pf.update([0.3, 0, 0], np.array([[1.0, np.nan]]), stamp=1.0),
         ScanInputError),
        (lambda pf, ok: pf.update([0.3, 0, 0], np.array([[1.0, np.inf]]), stamp=1.0),
         ScanInputError),
        (lambda pf, ok: pf.update([0.3, 0, 0], ok[:, :1], stamp=1.0), ScanInputError),
        (lambda pf, ok: pf.update([0.3, 0, 0], ok.astype(int), stamp=1.0), ScanInputError),
        (lambda pf, ok: pf.update([np.nan, 0, 0], ok, stamp=1.0), OdometryInputError),
        (lambda pf, ok: pf.update([0.3, 0], ok, stamp=1.0), OdometryInputError),
        (lambda pf, ok: pf.update([0.3, 0, 0], ok, stamp=0.5), StampError),
        (lambda pf, ok: pf.update([0.3, 0, 0], ok, stamp=math.nan), StampError),
        (lambda pf, ok: pf.initialise([40.0, 1.0, 0.0], np.eye(3) * 0.01), InitialPoseError),
        (lambda pf, ok: pf.initialise([2.0, 1.0, 0.0], -np.eye(3)), InitialPoseError),
        (lambda pf, ok: pf.initialise([2.0, 1.0, 0.0], np.eye(2)), InitialPoseError),
    ],
)  # fmt: skip
def test_bad_input_is_rejected_and_the_state_kept(room, call, error):
    pf = ParticleFilter(room, AmclConfig(), np.random.default_rng(0))
    truth = np.array([2.0, 1.5, 0.0])
    pf.initialise(truth, np.diag([0.01, 0.01, 0.003]))
    points = _scan(room, truth)
    pf.update(np.zeros(3), points, stamp=0.9)
    before = _snapshot(pf)
    with pytest.raises(error):
        call(pf, points)
    after = _snapshot(pf)
    for a, b in zip(before[:3], after[:3], strict=True):
        np.testing.assert_array_equal(a, b)
    assert after[3] is before[3]
    assert pf.update(np.array([0.3, 0.0, 0.0]), points, stamp=1.0) is not None  # still works


def test_update_before_initialisation_is_a_typed_error(room):
    pf = ParticleFilter(room, AmclConfig(), np.random.default_rng(0))
    with pytest.raises(NotInitialisedError):
        pf.update(np.zeros(3), np.zeros((10, 2)), stamp=0.0)


def test_config_rejects_inconsistent_values():
    with pytest.raises(ValueError):
        AmclConfig(min_particles=3000)
    with pytest.raises(ValueError):
        AmclConfig(beam_combination="sum")
