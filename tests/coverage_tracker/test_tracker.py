import math

import numpy as np

from common.grid import GridSpec
from common.robot import PANTHER
from services.coverage_tracker.tracker import CoverageTrack, covered_fraction

SPEC = GridSpec(0.05, 0.0, 0.0, 200, 100)  # 10 m × 5 m


def test_a_straight_drive_covers_a_band_as_wide_as_the_robot():
    track = CoverageTrack(SPEC, PANTHER, max_jump_m=10.0)
    track.add_pose(1.0, 2.5, 0.0)
    track.add_pose(9.0, 2.5, 0.0)  # one big step: the sweep must leave no gap
    band_m2 = track.covered.sum() * SPEC.cell_area_m2
    res = SPEC.resolution_m  # a touched cell counts whole: at most one cell more per side
    assert (8.0 + PANTHER.length_m) * PANTHER.width_m <= band_m2
    assert band_m2 <= (8.0 + PANTHER.length_m + 2 * res) * (PANTHER.width_m + 2 * res)
    assert np.array_equal(np.unique(track.covered.sum(axis=0)), [0, 18])  # no holes, no gaps
    row, col = SPEC.world_to_index(5.0, 2.5)
    assert track.covered[row, col]


def test_turning_in_place_sweeps_the_circumscribed_disc():
    track = CoverageTrack(SPEC, PANTHER)
    for k in range(13):
        track.add_pose(5.0, 2.5, k * math.pi / 12)
    area = track.covered.sum() * SPEC.cell_area_m2
    disc = math.pi * PANTHER.robot_radius_m**2
    grown = math.pi * (PANTHER.robot_radius_m + SPEC.resolution_m) ** 2
    assert 0.95 * disc < area < grown


def test_a_jump_is_not_swept_across():
    track = CoverageTrack(SPEC, PANTHER, max_jump_m=1.0)
    track.add_pose(1.0, 2.5, 0.0)
    track.add_pose(9.0, 2.5, 0.0)  # a relocalisation, not a drive
    assert track.jumps == 1
    row, col = SPEC.world_to_index(5.0, 2.5)
    assert not track.covered[row, col]


def test_covered_fraction_counts_only_the_region():
    covered = np.zeros((10, 10), np.uint8)
    covered[:, :5] = 1
    region = np.zeros((10, 10), bool)
    region[:, 3:7] = True
    assert covered_fraction(covered, region) == 0.5
    assert covered_fraction(covered, np.zeros_like(region)) == 0.0
