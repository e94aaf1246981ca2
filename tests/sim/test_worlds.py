"""Worlds and their a-priori maps: outdoor_open contents, from_map round trip, bad world files."""

import shutil

import cv2
import numpy as np
import pytest
import yaml

from bench.fixtures.building_map import BuildingSpec, building_map
from common.grid import load_map_yaml, save_map_yaml
from services.sim import world as world_module
from services.sim.export import main as export_main
from services.sim.maps import build_map, build_region, iou
from services.sim.world import WORLDS_DIR, WorldError, load_world, occupied_rectangles

FROM_MAP_IMAGE = WORLDS_DIR / "maps" / "building_30x21_seed0.png"  # what from_map.yaml extrudes


def test_outdoor_open_yard_region_and_obstacles():
    world = load_world("outdoor_open")
    occ = build_map(world)
    region = build_region(world, occ)
    assert occ.spec.resolution_m == 0.05
    assert world.bounds_m == (-1.0, -1.0, 35.0, 56.0)
    assert abs(region.sum() * 0.05**2 - 22 * 14) < 2.0
    # the fountain: flat west face at x = 15.4 with square corners, curved east side to x = 19.0
    assert occ.occupied[occ.spec.world_to_index(15.45, 27.0)]
    assert not occ.occupied[occ.spec.world_to_index(15.35, 27.0)]
    assert occ.occupied[occ.spec.world_to_index(15.5, 28.7)]  # the flat side's corner
    assert occ.occupied[occ.spec.world_to_index(18.95, 27.0)]
    assert not occ.occupied[occ.spec.world_to_index(18.9, 28.5)]  # the curve has receded there
    # the table: its legs are in the map, its top (above the 0.55 m scan plane) is not
    assert occ.free[occ.spec.world_to_index(21.0, 26.5)]
    assert occ.occupied[occ.spec.world_to_index(20.47, 26.17)]
    values = set(np.unique(occ.image).tolist())
    assert values == {0, 205, 254}  # free, occupied and unknown (outside the fences)


def test_rectangles_cover_a_mask_exactly():
    rng = np.random.default_rng(0)
    mask = rng.random((40, 60)) > 0.7
    rebuilt = np.zeros_like(mask)
    for r0, c0, r1, c1 in occupied_rectangles(mask):
        assert not rebuilt[r0:r1 + 1, c0:c1 + 1].any()
        rebuilt[r0:r1 + 1, c0:c1 + 1] = True
    assert np.array_equal(mask, rebuilt)


def test_from_map_round_trip_iou(tmp_path):
    shutil.copy(FROM_MAP_IMAGE, tmp_path / "building.png")
    (tmp_path / "building.yaml").write_text(yaml.safe_dump({
        "image": "building.png", "resolution": 0.05, "origin": [-3.0, 2.0, 0.0], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196}))
    original = load_map_yaml(tmp_path / "building.yaml")
    world = load_world(str(tmp_path / "building.yaml"))  # map -> world (extruded walls)
    exported = load_map_yaml(save_map_yaml(build_map(world), tmp_path / "out" / "building"))
    assert exported.spec == original.spec
    assert iou(exported.occupied, original.occupied) >= 0.98
    assert iou(exported.free, original.free) >= 0.98
    assert len(world.obstacles) < original.occupied.sum() / 5  # merged, not one box per cell
    assert original.free[original.spec.world_to_index(*world.start[:2])]


def test_from_map_world_file_by_name():
    world = load_world("from_map")
    assert world.source_map is not None and len(world.obstacles) > 100
    assert all(o.height_m == 1.2 for o in world.obstacles)
    assert world.bounds_m == (0.0, 0.0, 32.6, 23.6)  # 30 m × 21 m inside the wall and the margin


def test_from_map_reads_its_map_beside_the_world_file(tmp_path, monkeypatch):
    shutil.copytree(WORLDS_DIR, tmp_path / "worlds")
    monkeypatch.chdir(tmp_path)  # the map path is relative to the world file, not to the cwd
    world = load_world(str(tmp_path / "worlds" / "from_map.yaml"))
    assert world.source_map is not None
    assert world.source_map.spec == load_world("from_map").source_map.spec


def test_the_shipped_from_map_image_is_the_generated_building():
    shipped = cv2.imread(str(FROM_MAP_IMAGE), cv2.IMREAD_GRAYSCALE)
    spec = BuildingSpec(width_m=30.0, height_m=21.0, seed=0, n_scan_rays=0)  # see from_map.yaml
    assert np.array_equal(shipped, building_map(spec))


@pytest.mark.parametrize("text, reason", [
    ("just a string", "mapping"),
    ("name: x\nstart: [0, 0, 0]\n", "bounds"),
    ("bounds: [0, 0, 5, 5]\nstart: [1, .nan, 0]\n", "finite"),
    ("bounds: [0, 0, 5, 5]\nstart: [9, 1, 0]\n", "outside"),
    ("bounds: [5, 0, 0, 5]\nstart: [1, 1, 0]\n", "max > min"),
    ("bounds: [0, 0, 5, 5]\nstart: [1, 1, 0]\nobstacles: [{shape: cone, x: 1, y: 1}]\n", "cone"),
    ("bounds: [0, 0, 5, 5]\nstart: [1, 1, 0]\nobstacles: [{shape: box, x: 1, y: 1, "
     "size: [1, -1, 1]}]\n", "positive"),
    ("bounds: [0, 0, 5, 5\n", "world file"),
    ("from_map: {map: missing.yaml}\n", "missing"),
])
def test_malformed_world_files_give_a_clear_error(tmp_path, text, reason):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(WorldError, match=reason):
        load_world(str(path))


def test_unknown_world_name_lists_the_known_ones():
    with pytest.raises(WorldError, match=r"known: (\w+, )*indoor_square, (\w+, )*outdoor_open"):
        load_world("no_such_world")


def test_no_bundled_worlds_says_the_package_data_is_missing(tmp_path, monkeypatch):
    monkeypatch.setattr(world_module, "WORLDS_DIR", tmp_path)
    with pytest.raises(WorldError, match="holds no world files: is covnav installed without"):
        load_world("indoor_square")


def test_export_writes_map_yaml_and_region_mask(tmp_path):
    assert export_main(["indoor_square", "--out", str(tmp_path)]) == 0
    occ = load_map_yaml(tmp_path / "indoor_square.yaml")
    region = cv2.imread(str(tmp_path / "indoor_square_region.png"), cv2.IMREAD_GRAYSCALE)
    assert region.shape == occ.image.shape
    assert abs((region == 255).sum() * 0.05**2 - 36.0) < 1.0
    assert occ.free.sum() * 0.05**2 == pytest.approx(36.0, abs=0.5)


def test_a_world_gives_its_speed_limit_and_a_wrong_one_is_refused(tmp_path):
    assert load_world("indoor_square").max_speed_mps == 1.0  # indoors: the default
    assert load_world("outdoor_open").max_speed_mps == 2.0  # the Panther's rated top speed
    bad = tmp_path / "fast.yaml"
    bad.write_text("bounds: [0, 0, 5, 5]\nstart: [1, 1, 0]\nmax_speed: 3.5\n")
    with pytest.raises(WorldError, match="max_speed"):
        load_world(str(bad))
