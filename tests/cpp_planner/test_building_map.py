"""The generated building (``bench/fixtures/building_map.py``): deterministic, building scale, doors that join
every room, one room the benchmark robot cannot enter, and a map file the loaders read back."""

from __future__ import annotations

import cv2
import numpy as np

from bench.fixtures.building_map import BuildingSpec, building_free, building_map, main
from services.cpp_planner import geometry as g
from services.cpp_planner.problem import CoverageProblem
from services.cpp_planner.selection import start_cell

RES_M = 0.05


def test_the_same_spec_gives_the_same_map_and_another_seed_another():
    spec = BuildingSpec()
    assert np.array_equal(building_map(spec), building_map(BuildingSpec()))
    assert not np.array_equal(building_map(spec), building_map(BuildingSpec(seed=1)))


def test_the_default_building_is_of_ipa_building_scale():
    image = building_map(BuildingSpec())
    assert image.shape == (612, 852)  # 28 m × 40 m, outer wall 0.3 m, 1 m of unknown round it
    assert set(np.unique(image).tolist()) == {0, 205, 254}
    free_m2 = float((image == 254).sum()) * RES_M**2
    assert 950 < free_m2 < 1100  # the ipa maps: 282–1530 m²
    assert (image[0] == 205).mean() > 0.95  # unknown outside (a scan ray may cross it)


def test_doors_join_every_room_and_one_is_too_narrow_for_the_robot():
    free = building_free(BuildingSpec())
    _, labels, stats, _ = cv2.connectedComponentsWithStats(free.astype(np.uint8), connectivity=4)
    assert stats[1:, cv2.CC_STAT_AREA].max() > 0.999 * free.sum()  # chair rings close a few px
    start = start_cell(free, robot_radius_px=0.3 / RES_M)
    problem = CoverageProblem(free=free, target=free, resolution_m=RES_M, start_rc=start,
                              robot_radius_m=0.3, coverage_radius_m=0.3)
    piece = g.start_piece(problem.centre_free, np.rint(start).astype(int))
    assert piece.sum() > 0.95 * problem.centre_free.sum()
    _, _, rest, _ = cv2.connectedComponentsWithStats(
        (problem.centre_free & ~piece).astype(np.uint8), connectivity=8)
    assert rest[1:, cv2.CC_STAT_AREA].max() * RES_M**2 > 3.0  # the room behind the 0.5 m door


def test_the_command_writes_png_and_yaml(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--sizes", "20x14,12x10", "--seed", "3"]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["building_12x10_seed3.png", "building_12x10_seed3.yaml",
                     "building_20x14_seed3.png", "building_20x14_seed3.yaml"]
    assert "m² free" in capsys.readouterr().out
    written = cv2.imread(str(tmp_path / "building_20x14_seed3.png"), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(written, building_map(BuildingSpec(width_m=20, height_m=14, seed=3)))
