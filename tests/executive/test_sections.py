import numpy as np
import pytest

from services.executive.sections import split_sections


def test_sections_partition_the_region_in_equal_free_area():
    region = np.zeros((60, 100), bool)
    region[5:55, 10:90] = True
    region[20:40, 40:60] = False  # a hole
    parts = split_sections(region, 4)
    assert len(parts) == 4
    assert np.array_equal(np.logical_or.reduce(parts), region)
    assert sum(p.sum() for p in parts) == region.sum()  # disjoint
    areas = [p.sum() for p in parts]
    assert max(areas) - min(areas) <= 0.05 * region.sum() / 4


def test_one_section_is_the_region_and_empty_region_gives_none():
    region = np.ones((10, 10), bool)
    assert np.array_equal(split_sections(region, 1)[0], region)
    assert split_sections(np.zeros((10, 10), bool), 3) == []
    with pytest.raises(ValueError):
        split_sections(region, 0)
