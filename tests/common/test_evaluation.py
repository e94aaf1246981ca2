"""covnav eval without missions: the table layout, the JSON line, the figure's fidelity check,
option checks, and the resume of an interrupted matrix (``execute`` with a stand-in run)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from common import evaluation as ev
from common.demo import time_limit_s
from common.eval_figures import coverage_plot, mission_figure
from common.eval_report import json_summary, markdown, table
from common.eval_worker import write_record
from common.grid import GridSpec


def record(algorithm: str, seed: int, *, coverage: float, sim_time_s: float, planner: str = "dwa",
           world: str = "indoor_square", error: str | None = None) -> dict:
    summary = None if error else {
        "coverage": coverage, "sim_time_s": sim_time_s, "wall_time_s": sim_time_s / 4,
        "time_limit_s": 45.0, "collisions": seed, "waypoints_failed": 2 * seed,
        "loc_err_mean_m": 0.02, "loc_err_p95_m": 0.05, "mission_state": "succeeded",
        "timed_out": False, "region": None, "coverage_vs_time": [[0, 0.0], [sim_time_s, coverage]]}
    return {"cell": {"world": world, "scenario": "", "local_planner": planner,
                     "algorithm": algorithm, "seed": seed}, "summary": summary, "error": error}


RECORDS = [
    record("boustrophedon", 0, coverage=0.99, sim_time_s=300.0),
    record("boustrophedon", 1, coverage=0.97, sim_time_s=360.0),
    record("boustrophedon", 2, coverage=0.98, sim_time_s=420.0),
    record("grid_tsp", 0, coverage=0.95, sim_time_s=600.0),
    record("grid_tsp", 1, coverage=0.0, sim_time_s=0.0, error="RuntimeError: services died"),
]


def test_table_has_the_thesis_layout_with_ours_beside_the_thesis_numbers():
    rows = table({"grid_tsp": RECORDS[3:], "boustrophedon": RECORDS[:3]},
                 ev.THESIS_TABLES[("indoor_square", "")])
    assert rows[0] == "| metric | | Alg1 grid_tsp | Alg2 boustrophedon |"  # by thesis number
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows[2:]]
    assert [c[:2] for c in cells[:6]] == [  # the thesis' layout: time, then coverage
        ["time [min]", "ours"], ["", "thesis DWA"], ["", "thesis RL"],
        ["coverage [%]", "ours"], ["", "thesis DWA"], ["", "thesis RL"]]
    assert cells[0][2:] == ["10.00", "6.00 (5.00–7.00)"]
    assert cells[1][2:] == ["16.00", "7.45"] and cells[2][2:] == ["3.51", "2.42"]  # Table 5.3
    assert cells[3][2:] == ["95.00", "98.00 (97.00–99.00)"]
    assert cells[4][2:] == ["94.21", "69.11"]
    further = {c[0]: c[2:] for c in cells[6:]}
    assert further["time / physical limit"] == ["13.3", "8.0 (6.7–9.3)"]
    assert further["collisions (max)"] == ["0", "2"]
    assert further["loc. error mean / p95 [mm]"] == ["20 / 50", "20 / 50"]
    assert further["runs (failed, not succeeded)"] == ["2 (1, 0)", "3 (0, 0)"]


def test_markdown_names_each_block_and_lists_failed_runs():
    text = markdown(RECORDS, header=["command line"], figures={}, plots={
        ("indoor_square", "dwa"): "f/coverage.png"})
    assert "## indoor_square — Table 5.3" in text and "### local planner: dwa" in text
    assert "![coverage against sim time, indoor_square, dwa](f/coverage.png)" in text
    assert "failed run grid_tsp seed 1: RuntimeError: services died" in text


def test_json_summary_is_one_object_per_cell_with_spreads():
    line = json.dumps(json_summary(RECORDS, ran=5, cached=0, failed=1))
    doc = json.loads(line)
    assert doc["runs"] == 5 and doc["ran"] == 5 and doc["failed"] == 1
    cell = doc["cells"]["indoor_square/dwa/boustrophedon"]
    assert cell["coverage"] == {"median": 0.98, "min": 0.97, "max": 0.99}
    assert cell["time_min"] == {"median": 6.0, "min": 5.0, "max": 7.0}
    assert cell["collisions_max"] == 2 and cell["runs"] == 3 and cell["failed"] == 0
    assert doc["cells"]["indoor_square/dwa/grid_tsp"]["failed"] == 1


def test_time_limit_is_free_area_over_coverage_width_over_top_speed():
    assert time_limit_s(36.0, "dwa") == pytest.approx(36.0 / 0.8 / 1.0)
    assert time_limit_s(36.0, "pure_pursuit") == pytest.approx(36.0 / 0.8 / 0.8)
    # outdoors at the Panther's 2 m/s: pure pursuit's desired speed scales with the limit
    assert time_limit_s(308.0, "dwa", 2.0) == pytest.approx(308.0 / 0.8 / 2.0)
    assert time_limit_s(308.0, "pure_pursuit", 2.0) == pytest.approx(308.0 / 0.8 / 1.6)


def test_figure_draws_the_covered_share_it_is_given_and_refuses_another(tmp_path):
    spec = GridSpec(0.05, 0.0, 0.0, 60, 40)
    free = np.ones((40, 60), bool)
    free[0, :] = free[-1, :] = False
    area = free.copy()
    covered = np.zeros((40, 60), np.uint8)
    covered[:, :30] = 1
    share = float((covered.astype(bool) & area).sum()) / area.sum()
    path = tmp_path / "run.png"
    mission_figure(path, spec=spec, free=free, area=area, covered=covered,
                   trajectory=[(0, 0.5, 0.5), (1, 2.5, 1.5)], failed_xy=[(2.0, 1.0)],
                   coverage=share, title="Alg2 boustrophedon / dwa\ncoverage 50 %")
    image = cv2.imread(str(path))
    assert image is not None and image.shape[0] > 40 * 10
    with pytest.raises(AssertionError, match="figure coverage"):
        mission_figure(path, spec=spec, free=free, area=area, covered=covered, trajectory=[],
                       failed_xy=[], coverage=share + 0.01, title="")
    plot = tmp_path / "plot.png"
    coverage_plot(plot, [("1 grid_tsp", 0, [[0, 0.0], [120, 0.5]]), ("2 boustrophedon", 1, [])],
                  title="coverage")
    assert cv2.imread(str(plot)) is not None


def args(**kw) -> argparse.Namespace:
    base = dict(worlds=None, scenarios=(), algorithms=("grid_tsp", "boustrophedon"),
                local_planners=("dwa", "pure_pursuit"), seeds=None, localizer="amcl",
                timeout=600.0, quick=False, execution="", navigation="none", max_speed=0.0)
    return argparse.Namespace(**{**base, **kw})


def test_default_matrix_covers_both_worlds_the_outdoor_one_over_its_22_by_14_m_area():
    runs = ev.matrix(args())
    assert len(runs) == 3 * 2 * 2 * 3  # (indoor, outdoor, Table 5.5) x planners x algs x seeds
    outdoor = {r.region for r in runs if r.world == "outdoor_open"}
    assert outdoor == {((6.0, 20.0), (28.0, 20.0), (28.0, 34.0), (6.0, 34.0))}  # 22 x 14 m
    assert {(r.world, r.scenario) for r in runs} == {
        ("indoor_square", ""), ("outdoor_open", ""), ("indoor_square", "table_5_5")}
    quick = ev.matrix(args(quick=True))
    assert {r.world for r in quick} == {"indoor_square"} and {r.seed for r in quick} == {0}
    table_5_5 = {r.algorithm for r in quick if r.scenario == "table_5_5"}
    assert table_5_5 == {"grid_tsp"}  # the thesis' two (grid_tsp, contour_lines) of those asked


def test_an_explicit_scenario_runs_in_the_worlds_it_fits():
    runs = ev.matrix(args(scenarios=("closed_door", "table_5_5"),
                          worlds=("indoor_square", "two_rooms")))
    assert {(r.world, r.scenario) for r in runs} == {
        ("two_rooms", "closed_door"), ("indoor_square", "table_5_5")}


@pytest.mark.parametrize("argv, message", [
    (["--jobs", "0"], "--jobs"), (["--algorithms", "grid_tsp,nope"], "unknown 'nope'"),
    (["--local-planners", "dwa,dwa"], "repeated"), (["--worlds", "no_such_world"], "--worlds"),
    (["--seeds", "0"], "--seeds"), (["--scenarios", "no_such_scenario"], "--scenarios"),
    (["--scenarios", "closed_door", "--worlds", "indoor_square"], "runs in none of the worlds"),
])
def test_bad_options_exit_2_naming_the_option(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        ev.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_an_interrupted_matrix_resumes_with_only_the_runs_without_a_record(tmp_path):
    runs = [r for r in ev.matrix(args(worlds=("indoor_square",), local_planners=("dwa",),
                                      seeds=(0,))) if not r.scenario]  # two runs
    ran: list[str] = []

    def interrupted_on_second(run: ev.Run, stem: Path) -> None:
        if run.algorithm == "boustrophedon":
            raise KeyboardInterrupt  # killed part-way: no record
        ran.append(run.algorithm)
        write_record(stem, {"cell": run.cell(), "summary": None, "error": "a failed run"})

    with pytest.raises(KeyboardInterrupt):
        ev.execute(runs, out=tmp_path, version="v1", jobs=1, run_one=interrupted_on_second)
    assert ran == ["grid_tsp"] and not list(tmp_path.rglob("*.tmp"))

    def completes(run: ev.Run, stem: Path) -> None:
        ran.append(run.algorithm)
        summary = record(run.algorithm, run.seed, coverage=0.9, sim_time_s=60.0)["summary"]
        write_record(stem, {"cell": run.cell(), "summary": summary, "error": None})

    assert ev.execute(runs, out=tmp_path, version="v1", jobs=2, run_one=completes) == {
        "ran": 1, "cached": 1, "failed": 0}
    assert ran == ["grid_tsp", "boustrophedon"]
    stats = ev.execute(runs, out=tmp_path, version="v1", jobs=2, run_one=completes,
                       retry_failed=True)  # the failed grid_tsp run again
    assert stats == {"ran": 1, "cached": 1, "failed": 0} and ran[-1] == "grid_tsp"
    stats = ev.execute(runs, out=tmp_path, version="v2", jobs=1, run_one=completes)  # new code
    assert stats["ran"] == 2


def test_a_run_becomes_the_demo_options_of_its_cell():
    from common.eval_worker import demo_options
    run = ev.matrix(args(worlds=("outdoor_open",), algorithms=("grid_tsp",),
                         local_planners=("pure_pursuit",), seeds=(2,)))[0]
    opts = demo_options(run.cell(), rrd=None)
    assert (opts.world, opts.algorithm, opts.local_planner, opts.localizer, opts.seed) == (
        "outdoor_open", "grid_tsp", "pure_pursuit", "amcl", 2)
    assert opts.region == ((6.0, 20.0), (28.0, 20.0), (28.0, 34.0), (6.0, 34.0))
    assert opts.group.startswith("224.0.0.224:") and opts.record is None
    assert opts.scenario is None
    assert demo_options({**run.cell(), "scenario": "table_5_5"}, rrd=None).scenario == "table_5_5"
    assert (opts.execution, opts.navigation, opts.max_speed_mps) == ("", "none", 0.0)
    fast = ev.matrix(args(worlds=("outdoor_open",), algorithms=("grid_tsp",), seeds=(0,),
                          execution="continuous", navigation="costmap", max_speed=1.5))[0]
    opts = demo_options(fast.cell(), rrd=None)
    assert (opts.execution, opts.navigation, opts.max_speed_mps) == ("continuous", "costmap", 1.5)
    assert fast.key("v") != ev.matrix(args(worlds=("outdoor_open",), algorithms=("grid_tsp",),
                                           seeds=(0,)))[0].key("v")  # a run of its own
