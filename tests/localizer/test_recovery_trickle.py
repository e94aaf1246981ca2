"""The trickle and the copies of the best injected candidates (AmclConfig.injection_trickle /
injection_copies), on the bus-free particle filter with the service's defaults.

- A filter settled on a wrong mode with no dip left in w_fast / w_slow (the kidnap e2e test's
  failure: nothing was drawn any more): without the trickle it stays there, with it the true
  pose is found and the filter recovers.
- The best drawn candidates enter as copies, so one on the true pose outlives the next motion
  noise.
A correct belief in the symmetric room is never pulled away by the trickle: that is
test_recovery_gate's turns-then-lanes test, which runs with these defaults.
Everything is seeded and simulated; nothing reads a clock."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench.fixtures import localizer as syn
from services.localizer.amcl import AmclConfig, ParticleFilter
from services.localizer.config import LocalizerConfig

N_BEAMS = 360
TRUE_POSE = np.array([2.0, 2.5, 0.4])
WRONG_POSE = TRUE_POSE + np.array([1.0, 1.0, 0.0])  # the heading right, 1.4 m off


@pytest.fixture(scope="module")
def room():
    return syn.room_map()


def _defaults(**changes) -> AmclConfig:
    return dataclasses.replace(LocalizerConfig().amcl(), **changes)


def _settled_on_the_wrong_mode(occ, cfg: AmclConfig, seed: int) -> tuple[ParticleFilter, list]:
    """Turns on the spot at TRUE_POSE for 6 s sim while the belief starts tight at WRONG_POSE
    with averages that never dip (w_slow below anything the wrong mode scores); the errors."""
    rng = np.random.default_rng(seed)
    pf = ParticleFilter(occ, cfg, np.random.default_rng(seed))
    pf.initialise(WRONG_POSE, np.diag([0.02**2, 0.02**2, 0.01**2]))
    pf._w_slow = pf._w_fast = 1e-3
    pf._n_weighed = 10**6  # long settled: the averages move at their alpha rates
    errors = []
    for i in range(60):
        truth = TRUE_POSE + np.array([0.0, 0.0, 0.12 * i])
        scan = syn.scan_points(occ, truth, n_beams=N_BEAMS, max_range_m=10.0,
                               range_noise_m=0.01, rng=rng)
        est = pf.update(np.array([0.0, 0.0, 0.12 * i]) + WRONG_POSE - TRUE_POSE, scan,
                        stamp=0.1 * i)
        if est is not None:
            errors.append(float(np.hypot(est.x_m - truth[0], est.y_m - truth[1])))
    return pf, errors


@pytest.mark.parametrize("seed", [0, 1])
def test_a_wrong_mode_without_a_dip_is_left_only_with_the_trickle(room, seed):
    pf, errors = _settled_on_the_wrong_mode(room, _defaults(injection_trickle=0), seed)
    assert pf.injected_total == 0  # no dip: nothing drawn, so nothing injected
    assert min(errors) > 1.0
    pf, errors = _settled_on_the_wrong_mode(room, _defaults(), seed)
    stats = pf.last_recovery
    assert pf.injected_total > 0 and stats is not None and stats.p_random == 0.0
    assert max(errors[-20:]) < 0.05  # recovered, and stays recovered


def test_the_best_drawn_candidates_enter_as_copies(room):
    """A forced dip with the gate off: with copies, the particles drawn far from the belief
    hold repeated poses (the 5 best candidates, 20 times each before KLD trimming); without,
    every drawn pose is its own."""
    far_unique = {}
    for copies in (1, 20):
        cfg = _defaults(injection_copies=copies, injection_gate_margin=0.0, injection_trickle=0)
        rng = np.random.default_rng(0)
        pf = ParticleFilter(room, cfg, np.random.default_rng(0))
        pf.initialise(TRUE_POSE, np.diag([0.02**2, 0.02**2, 0.01**2]))
        pf.update(np.zeros(3), syn.scan_points(room, WRONG_POSE, n_beams=N_BEAMS,
                                               max_range_m=10.0, range_noise_m=0.01, rng=rng),
                  stamp=0.0)  # the robot is at WRONG_POSE: the drawn candidates go there
        pf._w_slow, pf._w_fast = 1.0, 0.7
        pf._resample()
        p = pf.particles
        far = p[np.hypot(p[:, 0] - TRUE_POSE[0], p[:, 1] - TRUE_POSE[1]) > 0.3]
        far_unique[copies] = (far.shape[0], np.unique(far, axis=0).shape[0])
    assert far_unique[1][0] == far_unique[1][1] > 50
    n_far, n_unique = far_unique[20]
    assert n_unique < n_far - 20


def test_copies_and_trickle_are_validated():
    with pytest.raises(ValueError):
        AmclConfig(injection_copies=0)
    with pytest.raises(ValueError):
        AmclConfig(injection_trickle=-1)
    with pytest.raises(ValueError):
        AmclConfig(injection_trickle_local_share=1.5)
