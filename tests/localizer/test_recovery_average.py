"""The recovery averages (w_slow / w_fast) start as the plain mean of the first samples, so a few
low likelihoods right after (re)initialisation do not hold w_slow below the tracking level."""

from __future__ import annotations

import numpy as np
import pytest

from services.localizer.amcl import AmclConfig
from services.localizer.amcl.particle_filter import _smoothed


def test_average_is_the_mean_until_one_over_alpha_samples():
    avg = 0.0
    samples = [0.02, 0.05] + [0.3] * 98  # two spread-out first updates, then tracking
    for n, s in enumerate(samples, start=1):
        avg = _smoothed(avg, s, alpha=0.01, n=n)
    assert avg == pytest.approx(sum(samples) / len(samples))
    assert avg > 0.29  # the old EMA started at 0.02 was still at ~0.19 here


def test_refine_options_are_validated():
    with pytest.raises(ValueError):
        AmclConfig(injection_refine=-1)
    with pytest.raises(ValueError):
        AmclConfig(injection_refine_xy_m=-0.1)


def test_small_likelihood_dips_inject_nothing_above_injection_min_p():
    """p_random = 1 - w_fast / w_slow = 0.05 (a tracking dip): injected with min_p 0, not with
    min_p 0.1 (where a symmetric room's mirror poses would otherwise be injected)."""
    from bench.fixtures import localizer as syn
    from services.localizer.amcl import ParticleFilter

    far = {}
    for min_p in (0.0, 0.1):
        pf = ParticleFilter(syn.room_map(), AmclConfig(injection_min_p=min_p),
                            np.random.default_rng(0))
        pf.initialise(np.array([2.0, 2.0, 0.0]), np.diag([1e-6, 1e-6, 1e-6]))
        pf._w_slow, pf._w_fast = 1.0, 0.95
        pf._resample()
        particles = pf._particles
        assert particles is not None
        far[min_p] = int((np.hypot(particles[:, 0] - 2.0, particles[:, 1] - 2.0) > 0.5).sum())
    assert far[0.0] > 5  # ~5 % of the resampled particles, uniform over the room (18 here)
    assert far[0.1] == 0
    with pytest.raises(ValueError):
        AmclConfig(injection_min_p=1.0)
