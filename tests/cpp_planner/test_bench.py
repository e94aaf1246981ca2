"""Map loaders on real files, the benchmark end to end, and the golden-metrics regression.

The HouseExpo files are the few in ``tests/data/houseexpo`` (MIT; see its README); the building map
is generated (``bench/fixtures/building_map.py``).

Regenerate the golden file with ``COVNAV_UPDATE_GOLDEN=1 pytest tests/cpp_planner/test_bench.py``.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench import cpp_planner as bench
from bench.fixtures.building_map import BuildingSpec, building_free, save_building
from common.grid import GridSpec, OccupancyMap, save_map_yaml
from services.cpp_planner import maps
from services.cpp_planner.problem import NoCoverableArea

REPO = Path(__file__).resolve().parents[2]
HOUSEEXPO = REPO / "tests" / "data" / "houseexpo"
GOLDEN = Path(__file__).resolve().parent / "golden" / "metrics.json"
SMALL_ORIGINAL = HOUSEEXPO / "json_original" / "1f99717550c31ae321ca2313edceedcc.json"
SMALL_TRACED = HOUSEEXPO / "json_reconstructed" / "0ede02aea8f8f26eafe4ca83568ec2db.json"
GOLDEN_MAPS = (SMALL_ORIGINAL, SMALL_TRACED,
               HOUSEEXPO / "json_reconstructed" / "f96a56c72984907a11d3eacd7cc7515e.json")
GOLDEN_RESOLUTION_M = 0.05
GOLDEN_TOLERANCES = {  # metric: (absolute, relative)
    "coverage_pose_pct": (0.5, 0.0), "coverage_path_pct": (0.5, 0.0),
    "coverage_path_free_pct": (0.5, 0.0),
    "coverage_path_reachable_pct": (0.5, 0.0), "coverage_path_connected_pct": (0.5, 0.0),
    "path_length_m": (0.0, 0.03),
    "rotation_rad": (0.5, 0.05), "density": (0.0, 0.03), "n_poses": (1.0, 0.03),
}


def polygon_area_m2(verts_m: np.ndarray) -> float:
    x, y = verts_m[:, 0], verts_m[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def test_houseexpo_json_is_rasterised_to_its_polygon():
    grid = maps.load_map(SMALL_ORIGINAL, resolution_m=0.015)
    assert grid.free.shape == (315 + 2, 421 + 2)  # index.csv: 421 × 315 px, plus a 1-cell border
    assert not grid.free[0].any() and not grid.free[:, -1].any()
    area_m2 = polygon_area_m2(maps.read_houseexpo_verts(SMALL_ORIGINAL))
    assert grid.free_area_m2 == pytest.approx(area_m2, rel=0.02)
    x_m, y_m = grid.spec.cell_to_world(*np.argwhere(grid.free).min(axis=0))
    assert x_m == pytest.approx(0.1, abs=0.02)  # HouseExpo metres are kept; +y is up
    assert maps.fits_max_px(SMALL_ORIGINAL, max_px=700)
    too_tall = HOUSEEXPO / "json_original" / "0e91907cda3c5a42ee44d2672ba2cad8.json"
    assert not maps.fits_max_px(too_tall, max_px=700)  # 395 × 811 px


def test_png_and_jpg_renderings_agree_with_their_traced_json():
    png = HOUSEEXPO / "png_100ppm" / "00922f91aa09dbdda3a74489ea0e21eb.png"
    from_png = maps.load_map(png, resolution_m=0.01)
    from_json = maps.load_map(HOUSEEXPO / "json_reconstructed" / f"{png.stem}.json",
                              resolution_m=0.01)
    assert from_png.free_area_m2 == pytest.approx(from_json.free_area_m2, rel=0.01)
    jpg = HOUSEEXPO / "jpg_500px" / f"{SMALL_TRACED.stem}.jpg"
    from_jpg = maps.load_map(jpg, resolution_m=0.01)
    assert from_jpg.free.shape == (500, 500)
    assert not from_jpg.free[0].any()  # the white canvas around the plan is not floor
    traced = maps.load_map(SMALL_TRACED, resolution_m=0.01)
    assert from_jpg.free_area_m2 == pytest.approx(traced.free_area_m2, rel=0.02)


def test_a_building_map_loads_as_png_and_as_ros_yaml(tmp_path):
    spec = BuildingSpec(width_m=20.0, height_m=14.0)
    yaml_path = save_building(spec, tmp_path / "building")
    free = building_free(spec)
    from_png = maps.load_map(yaml_path.with_suffix(".png"), resolution_m=0.05)  # ipa: > 250 free
    from_yaml = maps.load_map(yaml_path)
    assert from_png.free.shape == from_yaml.free.shape == free.shape == (332, 452)
    assert (from_png.free == free).all() and (from_yaml.free == free).all()
    assert from_yaml.resolution_m == 0.05


def test_ros_yaml_round_trip(tmp_path):
    image = np.zeros((30, 40), np.uint8)
    image[5:25, 5:35] = 254
    spec = GridSpec(0.05, -1.0, 2.0, 40, 30)
    path = save_map_yaml(OccupancyMap(image, spec, "box"), tmp_path / "box")
    grid = maps.load_map(path)
    assert grid.spec == spec and grid.free.sum() == 20 * 30


def test_select_maps_dedupes_by_stem_and_filters_size(tmp_path):
    folders = [str(HOUSEEXPO / name) for name in ("json_original", "json_reconstructed",
                                                  "jpg_500px")]
    selected = bench.select_maps(bench.BenchConfig(maps=tuple(folders)))
    # 0e91907c (811 px tall) and 00922f91 (727 px wide) are over 700 px at 0.015 m/px;
    # 0ede02ae is a traced JSON and a JPG: the folder given first wins
    assert [(p.parent.name, p.stem[:8]) for p in selected] == [
        ("json_original", "1f997175"), ("json_reconstructed", "0ede02ae"),
        ("json_reconstructed", "f96a56c7")]
    jpg_first = bench.select_maps(bench.BenchConfig(maps=tuple(folders[::-1])))
    assert sorted(p.name for p in jpg_first) == sorted(
        ["0ede02aea8f8f26eafe4ca83568ec2db.jpg"] + [p.name for p in selected[::2]])
    assert bench.select_maps(bench.BenchConfig(maps=tuple(folders), limit=2)) == selected[:2]


def lawnmower_plan(problem):
    """A test planner: every 4th admissible cell of every 8th row, as a zig-zag."""
    rows = []
    for k, r in enumerate(range(0, problem.free.shape[0], 8)):
        cols = np.flatnonzero(problem.centre_free[r])[::4]
        rows += [(r, c, 0.0) for c in (cols if k % 2 == 0 else cols[::-1])]
    return np.array(rows, float)


def refusing_plan(problem):
    raise NoCoverableArea("test planner refuses")


def crashing_plan(problem):
    raise RuntimeError("boom")


def endless_plan(problem):
    while True:
        pass


def test_a_plan_over_its_cpu_budget_is_recorded_as_timeout():
    cfg = bench.BenchConfig(resolution_m=0.05, timeout_s=0.3)
    rows = bench.bench_map(SMALL_ORIGINAL, cfg=cfg, algorithms={"spin": endless_plan},
                           figure_dir=None)
    assert rows[0]["status"] == "TIMEOUT" and "CPU" in rows[0]["message"]


def test_bench_map_records_failures_and_goes_on(tmp_path):
    cfg = bench.BenchConfig(resolution_m=0.05)
    algorithms = {"mow": lawnmower_plan, "refuse": refusing_plan, "crash": crashing_plan}
    rows = bench.bench_map(SMALL_ORIGINAL, cfg=cfg, algorithms=algorithms, figure_dir=tmp_path)
    assert [r["status"] for r in rows] == ["OK", "NO_COVERABLE_AREA", "CRASH"]
    assert rows[0]["coverage_path_pct"] > 50 and rows[0]["n_poses"] > 10
    assert "boom" in rows[2]["message"]
    assert (tmp_path / f"{SMALL_ORIGINAL.stem}__mow.png").is_file()
    summary = bench.summary_json(rows, algorithms=list(algorithms))
    assert summary["maps"] == 1 and summary["algorithms"]["refuse"] == {}
    assert summary["algorithms"]["mow"]["n_poses"]["median"] == rows[0]["n_poses"]


@pytest.mark.e2e  # a covnav process
def test_bench_command_end_to_end(tmp_path):
    available = list(bench.resolve_algorithms("all")[0])[:2]  # the golden test runs them all
    out = tmp_path / "bench"
    cmd = [sys.executable, "-m", "bench.cpp_planner", "--algorithms", ",".join(available),
           "--maps", str(SMALL_ORIGINAL),
           str(SMALL_TRACED), "--jobs", "1", "--resolution", "0.05", "--json", "--out", str(out),
           "--figures", "1", "--timeout-s", "20", "--results", str(tmp_path / "results.md")]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    last = json.loads(done.stdout.strip().splitlines()[-1])
    assert last["maps"] == 2 and set(last["algorithms"]) == set(available)
    with (out / "per_map.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * len(available)
    summary = (out / "summary.md").read_text()
    assert "Table 5.2" in summary and all(f"| {name} | ours |" in summary for name in available)
    assert summary.count("| | | thesis |") == len(set(available) & set(bench.THESIS_TABLE_5_2))
    assert (tmp_path / "results.md").read_text() == summary
    assert len(list((out / "figures").glob("*.png"))) == 2 * len(available)  # and smoothed
    assert "## Plan smoothing" in summary
    assert all(float(r["smoothed_rotation_rad"]) <= float(r["rotation_rad"]) for r in rows)
    assert "2/2 maps" in done.stderr  # the progress bar


def test_param_option_reaches_the_planner_and_bad_ones_are_refused():
    cfg = bench.config_from_args(["--maps", str(SMALL_ORIGINAL), "--resolution", "0.05",
                                  "--param", "boustrophedon.lane_spacing_m=0.57"])
    assert bench.algorithm_params(cfg, "boustrophedon") == {"lane_spacing_m": 0.57}
    assert bench.algorithm_params(cfg, "grid_tsp") == {}
    algorithms = {"boustrophedon": bench.resolve_algorithms("boustrophedon")[0]["boustrophedon"]}
    wide, ipa = (bench.bench_map(SMALL_ORIGINAL, cfg=c, algorithms=algorithms, figure_dir=None)[0]
                 for c in (cfg, bench.BenchConfig(resolution_m=0.05)))
    assert wide["status"] == ipa["status"] == "OK"
    assert wide["path_length_m"] < ipa["path_length_m"]  # lanes 0.57 m apart, not 0.42
    for bad in ("lane_spacing_m=0.5", "nope.lane_spacing_m=0.5", "boustrophedon.x=abc"):
        with pytest.raises(ValueError, match="ALGORITHM.NAME=NUMBER"):
            bench.config_from_args(["--maps", "m", "--param", bad])
    unknown = bench.BenchConfig(resolution_m=0.05, params=("boustrophedon.nope=1",))
    row = bench.bench_map(SMALL_ORIGINAL, cfg=unknown, algorithms=algorithms, figure_dir=None)[0]
    assert row["status"] == "INVALID_REQUEST" and "nope" in row["message"]


def golden_metrics(name: str, plan, map_path: Path) -> dict:
    cfg = bench.BenchConfig(resolution_m=GOLDEN_RESOLUTION_M, smooth=False)  # the plans only
    row = bench.bench_map(map_path, cfg=cfg, algorithms={name: plan}, figure_dir=None)[0]
    keep = ("status",) + tuple(GOLDEN_TOLERANCES)
    return {k: row[k] for k in keep if k in row}


def test_golden_metrics():
    available, skipped = bench.resolve_algorithms("all")
    assert list(available) == list(bench.ALGORITHM_NAMES), skipped
    current = {f"{p.stem}/{name}": golden_metrics(name, plan, p)
               for p in GOLDEN_MAPS for name, plan in available.items()}
    if os.environ.get("COVNAV_UPDATE_GOLDEN") == "1":
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        stored = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        GOLDEN.write_text(json.dumps({**stored, **current}, indent=1, sort_keys=True) + "\n")
        return
    golden = json.loads(GOLDEN.read_text())
    compared = [key for key in current if key in golden]
    missing = sorted(set(current) - set(golden))
    assert not missing, f"no golden entry for {missing}; run with COVNAV_UPDATE_GOLDEN=1"
    problems = [f"{key}: {diff}" for key in compared
                for diff in _differences(golden[key], current[key])]
    assert not problems, "metrics moved (COVNAV_UPDATE_GOLDEN=1 to accept):\n" + "\n".join(problems)


def _differences(expected: dict, actual: dict) -> list[str]:
    if expected["status"] != actual["status"]:
        return [f"status {actual['status']} != golden {expected['status']}"]
    diffs = []
    for metric, (abs_tol, rel_tol) in GOLDEN_TOLERANCES.items():
        if metric not in expected:
            continue
        want, got = float(expected[metric]), float(actual[metric])
        if abs(got - want) > abs_tol + rel_tol * abs(want):
            diffs.append(f"{metric} {got:.4g} != golden {want:.4g}")
    return diffs


def test_plan_cli_prints_poses_in_the_map_frame(capsys):
    from services.cpp_planner import plan_cli

    available = list(bench.resolve_algorithms("all")[0])
    argv = ["--map", str(SMALL_ORIGINAL), "--algorithm", available[0], "--resolution", "0.05",
            "--start", "1.0", "1.0", "--json"]
    assert plan_cli.main(argv) == 0
    reply = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    poses_m = np.array(reply["poses"])
    assert reply["status"] == "OK" and len(poses_m) == reply["stats"]["n_poses"] > 0
    assert poses_m[:, 0].min() > 0.1 and poses_m[:, 0].max() < 6.4  # inside the plan's bbox
    assert poses_m[:, 1].min() > 0.1 and poses_m[:, 1].max() < 4.8
    with pytest.raises(SystemExit) as exited:  # a bad option: argparse's usage error
        plan_cli.main(argv[:3] + ["no_such_planner", "--json"])
    assert exited.value.code == 2 and "--algorithm" in capsys.readouterr().err


def test_scale_run_says_when_the_default_ipa_folder_is_missing(tmp_path, capsys):
    with pytest.raises(ValueError, match="does not exist.*--maps PATH.*building_map"):
        bench.scale_defaults(bench.BenchConfig(is_scale=True), repo_root=tmp_path / "clone")
    given = bench.scale_defaults(bench.BenchConfig(maps=("x",), is_scale=True),
                                 repo_root=tmp_path / "clone")
    assert given.maps == ("x",) and given.resolution_m == 0.05
    from bench import cpp_planner_timing as time_plans

    assert time_plans.main(["--maps", str(tmp_path / "no_such_map")]) == 2
    assert "neither a map file" in capsys.readouterr().err
