"""The recovery averages (w_slow / w_fast) start as the plain mean of the first samples, so a few
low likelihoods right after (re)initialisation do not hold w_slow below the tracking level."""

from __future__ import annotations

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
