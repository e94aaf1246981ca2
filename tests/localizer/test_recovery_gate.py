"""The evidence gate on random-particle injection (AmclConfig.injection_gate_margin), on the bus-free
particle filter with the service's defaults (scored, refined injection behind the gate).

- A correct belief in a 4-fold symmetric room: the averages dip (forced here, as on-the-spot
  turns do in a mission), the scored candidates land on the mirror poses, which fit the scan
  exactly as well; without the gate they enter the set, with it none does and the estimate stays.
- The same room, turns on the spot then straight lanes (the mission's dips, reproduced): without
  the gate the estimate jumps to a mirror pose, with it nothing is injected and it stays.
- A kidnapping in the furnished room: the belief fits badly, the gate lets the candidates in and
  the filter recovers within 10 s sim; a persistently poor fit opens the gate too.
Everything is seeded and simulated; nothing reads a clock."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.fixtures import localizer as syn
from services.localizer.amcl import AmclConfig, ParticleFilter
from services.localizer.amcl.pose2d import wrap_rad
from services.localizer.config import LocalizerConfig

DT_S = 0.1
N_BEAMS = 360
TRUE_POSE = np.array([1.4, 1.1, 0.3])  # off the centre, so the mirror poses are 1.6-3.2 m away


@pytest.fixture(scope="module")
def square():
    return syn.room_map(furniture=False)


def _defaults(**changes) -> AmclConfig:
    return dataclasses.replace(LocalizerConfig().amcl(), **changes)


def _scan(occ, pose, rng):
    return syn.scan_points(occ, pose, n_beams=N_BEAMS, max_range_m=10.0, range_noise_m=0.01,
                           rng=rng)


def _far(particles: np.ndarray, pose: np.ndarray) -> int:
    d = np.hypot(particles[:, 0] - pose[0], particles[:, 1] - pose[1])
    dyaw = np.abs(wrap_rad(particles[:, 2] - pose[2]))
    return int(((d > 0.5) | (dyaw > 0.5)).sum())


def _tracking_filter(occ, cfg: AmclConfig, seed: int) -> ParticleFilter:
    rng = np.random.default_rng(seed)
    pf = ParticleFilter(occ, cfg, np.random.default_rng(seed))
    pf.initialise(TRUE_POSE, np.diag([0.02**2, 0.02**2, 0.01**2]))
    pf.update(np.zeros(3), _scan(occ, TRUE_POSE, rng), stamp=0.0)
    return pf


@pytest.mark.parametrize("seed", [0, 1])
def test_mirror_poses_of_a_symmetric_room_never_enter(square, seed):
    # a tracking dip as deep as any in the recorded missions (p_random 0.3; they reach 0.16)
    injected = {}
    for margin in (0.0, _defaults().injection_gate_margin):
        pf = _tracking_filter(square, _defaults(injection_gate_margin=margin), seed)
        pf._w_slow, pf._w_fast = 1.0, 0.7
        pf._resample()
        stats = pf.last_recovery
        assert stats is not None and stats.drawn > 100
        # the mirror poses fit as well as the belief: the gap is not above the margin
        assert stats.candidate_ll <= stats.best_ll + 0.01
        injected[margin] = (stats.injected, _far(pf.particles, TRUE_POSE))
    ungated, gated = injected[0.0], injected[_defaults().injection_gate_margin]
    assert ungated[0] > 100 and ungated[1] > 50  # without the gate: mirror poses in the set
    assert gated == (0, 0)


def _turns_then_lanes() -> np.ndarray:
    """On-the-spot turns, then straight lanes. The dips of indoor_square's missions came from
    the straight stretches (p_random vs speed: correlation +0.75, vs turn rate -0.62): the
    filter updates every 0.1 rad while turning, with little motion noise between them, and
    every 0.15 m while driving, with more, so the cloud is wider and its mean likelihood lower
    than the turning-dominated w_slow — while its best particle still fits every beam."""
    poses = [TRUE_POSE.copy()]
    for turn in (2 * np.pi, -2 * np.pi, 2 * np.pi):
        p, n = poses[-1], int(2 * np.pi / (1.0 * DT_S))
        poses += [np.array([p[0], p[1], p[2] + turn * i / n]) for i in range(1, n + 1)]
    lanes = syn.lawnmower_truth((1.1, 1.9, 2.7), x_range_m=(1.4, 4.6), speed_mps=0.6,
                                turn_rate_radps=1.0, dt_s=DT_S)
    return np.vstack([np.array(poses), lanes])


@pytest.mark.parametrize("margin", [0.0, None])  # None: the default gate
def test_driving_after_turns_in_a_symmetric_room_jumps_only_without_the_gate(square, margin):
    gate = _defaults().injection_gate_margin if margin is None else margin
    truth = _turns_then_lanes()
    rng = np.random.default_rng(0)
    odom = syn.simulate_odometry(truth, noise=syn.OdometryNoiseModel(), rng=rng)
    pf = ParticleFilter(square, _defaults(injection_gate_margin=gate), np.random.default_rng(0))
    pf.initialise(truth[0], np.diag([0.02**2, 0.02**2, 0.01**2]))
    res = syn.run_filter(pf, square, truth, odom, dt_s=DT_S, n_beams=N_BEAMS, rng=rng,
                         max_range_m=10.0)
    if gate == 0.0:  # AMCL's injection, scored: the mirror poses enter and win
        assert pf.injected_total > 1000
        assert res.position_error_m.max() > 1.0
    else:
        assert pf.gated_total > 1000  # the dips were there, the gate refused them all
        assert pf.injected_total == 0
        assert res.position_error_m.max() < 0.1


def test_a_kidnapped_robot_passes_the_gate_and_recovers():
    """Furnished room, lawnmower drive, teleported ~3 m back at t = 20 s: below 0.2 m (held 2 s)
    within 10 s sim, and the gate did let the injected particles in."""
    occ = syn.room_map()
    truth = syn.lawnmower_truth((1.0, 1.8, 2.6, 3.4), x_range_m=(1.0, 4.6), speed_mps=0.5,
                                turn_rate_radps=0.8, dt_s=DT_S)
    kidnap_i = int(20.0 / DT_S)
    dist = np.hypot(*(truth[: kidnap_i - 50, :2] - truth[kidnap_i, :2]).T)
    land_j = int(np.argmin(np.abs(dist - 3.0)))
    kidnapped = np.vstack([truth[:kidnap_i], truth[land_j : land_j + 150]])
    rng = np.random.default_rng(0)
    odom = syn.simulate_odometry(kidnapped, noise=syn.OdometryNoiseModel(), rng=rng,
                                 jumps=frozenset({kidnap_i}))
    pf = ParticleFilter(occ, _defaults(), np.random.default_rng(0))
    pf.initialise(kidnapped[0], np.diag([0.05**2, 0.05**2, 0.02**2]))
    res = syn.run_filter(pf, occ, kidnapped, odom, dt_s=DT_S, n_beams=N_BEAMS, rng=rng)
    assert res.position_error_m[kidnap_i - 20 : kidnap_i].max() < 0.1  # tracking before
    assert res.position_error_m[kidnap_i] > 2.0  # the kidnapping itself
    ok = res.position_error_m[kidnap_i:] < 0.2
    hold = int(2.0 / DT_S)
    first = next((i for i in range(ok.size - hold) if ok[i : i + hold].all()), None)
    assert first is not None and first * DT_S <= 10.0
    assert pf.injected_total > 0


def test_a_persistently_poor_fit_opens_the_gate(square):
    """The gate's second way open: the belief's best particle fitting well below its usual
    level for injection_poor_fit_updates updates in a row (a kidnapped filter sitting on a
    mediocre pose), even when no candidate is clearly better than it. Without the trickle,
    which finds the robot after the first of these updates and ends the poor fit."""
    cfg = _defaults(injection_trickle=0)
    pf = _tracking_filter(square, cfg, 0)
    rng = np.random.default_rng(3)
    elsewhere = np.array([3.0, 3.0, 1.0])  # the robot is here, the belief at TRUE_POSE
    runs = []
    for i in range(1, cfg.injection_poor_fit_updates + 1):  # turns in place: updates are due
        pf.update(np.array([0.0, 0.0, 0.2 * i]), _scan(square, elsewhere, rng), stamp=0.1 * i)
        runs.append(pf._poor_fit_run)
    assert runs == list(range(1, cfg.injection_poor_fit_updates + 1))
    # and once it is open, drawn particles enter even with a candidate no better than the belief
    pf = _tracking_filter(square, cfg, 0)
    pf._w_slow, pf._w_fast = 1.0, 0.7
    pf._poor_fit_run = cfg.injection_poor_fit_updates
    pf._resample()
    stats = pf.last_recovery
    assert stats is not None and stats.candidate_ll <= stats.best_ll + cfg.injection_gate_margin
    assert stats.injected == stats.drawn > 100


def test_gate_margin_is_validated():
    with pytest.raises(ValueError):
        AmclConfig(injection_gate_margin=-0.1)
    with pytest.raises(ValueError):
        AmclConfig(injection_poor_fit_updates=0)
