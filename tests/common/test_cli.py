"""Every `covnav run <service>` and `covnav bench <name>` answers --help (the CLI wiring holds);
bad options of every command fail at parse time; the demo's exit status and summary."""

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

import services.cpp_planner.algorithms  # noqa: F401 - imported here, not inside a timed parse
import services.localizer.config  # noqa: F401
import services.sim.world  # noqa: F401
from common.cli import BENCHES, SERVICES, main

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("argv", [["run", s, "--help"] for s in SERVICES]
                         + [["bench", b, "--help"] for b in BENCHES]
                         + [["demo", "--help"], ["up", "--help"], ["plan", "--help"],
                            ["sim", "--help"], ["sim", "obstacle", "--help"],
                            ["sim", "obstacle", "add", "--help"], ["sim", "obstacle", "list", "--help"]])
def test_help_exits_cleanly(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
    assert "usage" in capsys.readouterr().out.lower()


def test_unknown_service_is_a_usage_error(capsys):
    assert main(["run", "teleporter"]) == 2
    assert "usage: covnav run" in capsys.readouterr().err


def test_demo_region_takes_a_box_or_a_polygon():
    from common.argtypes import region
    assert region("1,2 3,4") == ((1.0, 2.0), (3.0, 2.0), (3.0, 4.0), (1.0, 4.0))
    assert region("0,0;4,0;2,3") == ((0.0, 0.0), (4.0, 0.0), (2.0, 3.0))


@pytest.mark.parametrize("text", ["1,2", "1,2 3", "a,b c,d", "nan,0 1,1", "1,2,3 4,5"])
def test_demo_region_rejects_what_is_not_a_region(text, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--region", text])
    assert exit_info.value.code == 2
    assert "--region" in capsys.readouterr().err


def test_polygon_mask_fills_the_cells_inside():
    import numpy as np

    from common.grid import GridSpec, polygon_mask
    spec = GridSpec(0.1, 0.0, 0.0, 50, 40)  # 5 m × 4 m
    mask = polygon_mask(spec, [(1.0, 1.0), (3.0, 1.0), (3.0, 2.0), (1.0, 2.0)])
    assert abs(mask.sum() * 0.01 - 2.0) < 0.35  # 2 m², up to one cell row/column more
    x, y = spec.cell_to_world(*np.nonzero(mask))
    assert x.min() > 0.9 and x.max() < 3.1 and y.min() > 0.9 and y.max() < 2.1
    with pytest.raises(ValueError):
        polygon_mask(spec, [(0.0, 0.0), (1.0, 1.0)])


# --- bad options fail at parse time: exit 2, the option named, nothing started ---------------

REJECTED = [
    (["demo", "--algorithm", "nope"], "--algorithm"),
    (["demo", "--algorithm", "wall_lanes"], "--algorithm"),  # a finishing pass, not a planner
    (["demo", "--speed", "fast"], "--speed"),
    (["demo", "--speed", "0"], "--speed"),
    (["demo", "--speed", "-2"], "--speed"),
    (["demo", "--speed", "nan"], "--speed"),
    (["demo", "--speed", "inf"], "--speed"),
    (["demo", "--sections", "0"], "--sections"),
    (["demo", "--sections", "two"], "--sections"),
    (["demo", "--timeout", "0"], "--timeout"),
    (["demo", "--timeout", "-5"], "--timeout"),
    (["demo", "--timeout", "inf"], "--timeout"),
    (["demo", "--seed", "1.5"], "--seed"),
    (["demo", "--seed", "-1"], "--seed"),
    (["demo", "--world", "mars"], "--world"),
    (["demo", "--world", "no/such/world.yaml"], "--world"),
    (["demo", "--localizer", "magic"], "--localizer"),
    (["demo", "--local-planner", "teb"], "--local-planner"),
    (["demo", "--record", "/proc/covnav.rrd"], "--record"),
    (["demo", "--record", "."], "--record"),
    (["demo", "--region", "100,100 120,120"], "--region"),  # outside indoor_square
    (["demo", "-f", "no_such_compose.yaml"], "--file"),
    (["demo", "--scenario", "earthquake"], "--scenario"),
    (["demo", "--scenario", "no/such/scenario.yaml"], "--scenario"),
    (["demo", "--scenario", "closed_door", "--world", "indoor_square"], "--scenario"),
    (["demo", "--scenario", "table_5_5", "--world", "outdoor_open"], "--scenario"),
    (["sim", "obstacle", "add", "b1", "--at", "1,2"], "--box"),  # no shape
    (["sim", "obstacle", "add", "b1", "--box", "1,2", "--at", "1,2"], "--box"),
    (["sim", "obstacle", "add", "b1", "--box", "1,1,-1", "--at", "1,2"], "--box"),
    (["sim", "obstacle", "add", "b1", "--cylinder", "0.3,1", "--at", "1"], "--at"),
    (["sim", "obstacle", "add", "b1", "--cylinder", "0.3,1"], "--at"),
    (["sim", "obstacle", "add", "b1", "--cylinder", "0.3,1", "--at", "1,2", "--z", "-1"], "--z"),
    (["sim", "obstacle", "remove"], "id"),
    (["sim", "obstacle", "list", "--timeout", "0"], "--timeout"),
    (["sim", "obstacle", "paint"], "ACTION"),
    (["up", "teleporter"], "services"),
    (["up", "-e", "COVNAV_SIM_SPEED"], "--env"),
    (["up", "-f", "no_such_compose.yaml"], "--file"),
    (["plan", "--map", "no_such_map.yaml", "--algorithm", "boustrophedon"], "--map"),
    (["plan", "--map", "compose.yaml", "--algorithm", "nope"], "--algorithm"),
    (["plan", "--map", "compose.yaml", "--algorithm", "boustrophedon", "--robot-radius", "0"],
     "--robot-radius"),
    (["plan", "--map", "compose.yaml", "--algorithm", "boustrophedon", "--coverage-radius", "-1"],
     "--coverage-radius"),
    (["plan", "--map", "compose.yaml", "--algorithm", "boustrophedon", "--resolution", "0"],
     "--resolution"),
    (["plan", "--map", "compose.yaml", "--algorithm", "boustrophedon", "--map-correction", "-1"],
     "--map-correction"),
    (["plan", "--map", "compose.yaml", "--algorithm", "boustrophedon", "--start", "1", "nan"],
     "--start"),
    (["plan", "--map", "compose.yaml", "--algorithm", "boustrophedon", "--region", "nope.png"],
     "--region"),
    (["plan", "--map", "compose.yaml", "--algorithm", "boustrophedon", "--png", "/proc/p.png"],
     "--png"),
    (["run", "sim", "--speed", "fast"], "speed"),
    (["run", "sim", "--max-steps", "-1"], "--max-steps"),
    (["run", "sim", "--log-level", "loud"], "--log-level"),
    (["run", "executive", "--max-plans-per-section", "0"], "max_plans_per_section"),
    (["run", "executive", "--tick-hz", "fast"], "--tick-hz"),
]


@pytest.fixture
def nothing_starts(monkeypatch):
    """Fail the test if a stack, a service or a planner would start."""
    import common.launcher
    import common.service
    from services.cpp_planner import maps

    def refuse(*args, **kwargs):
        raise AssertionError("started something for a bad option")

    monkeypatch.setattr(common.launcher.Stack, "start", refuse)
    monkeypatch.setattr(common.service, "Node", refuse)
    monkeypatch.setattr(maps, "load_map", refuse)


@pytest.mark.parametrize("argv, option", REJECTED, ids=[" ".join(a) for a, _ in REJECTED])
def test_a_bad_option_exits_2_naming_it_before_anything_starts(argv, option, capsys,
                                                                 nothing_starts):
    with pytest.raises(SystemExit) as exit_info:  # nothing_starts fails the test otherwise
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    assert option in err and "error" in err, err


@pytest.mark.e2e  # a real covnav process (it fails before opening a session)
def test_the_bad_option_fails_in_a_real_process_too():
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "common.cli", "demo", "--algorithm", "nope"],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "argument --algorithm: invalid choice: 'nope'" in proc.stderr
    assert "boustrophedon" in proc.stderr  # the names it could have been
    assert time.monotonic() - t0 < 20.0  # no stack: nothing waits for services


def test_a_broken_scenario_file_fails_at_parse_time_naming_its_line(tmp_path, capsys,
                                                                   nothing_starts):
    bad = tmp_path / "bad.yaml"
    bad.write_text("events:\n  - add: {id: a, shape: box, x: 1, y: 1, size: [1, 1, 1]}\n"
                   "  - add: {id: b, shape: cone, x: 2, y: 2}\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--scenario", str(bad)])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2
    assert f"argument --scenario: scenario {bad} line 3: unknown obstacle shape 'cone'" in err


def test_the_demo_takes_the_scenario_s_world_unless_told(monkeypatch):
    import common.cli
    seen = {}
    monkeypatch.setattr(common.cli, "_demo", lambda args: seen.setdefault("args", args) and 0)
    main(["demo", "--scenario", "closed_door"])
    assert seen["args"].world == "two_rooms" and seen["args"].scenario == "closed_door"
    seen.clear()
    main(["demo"])
    assert seen["args"].world == "indoor_square" and seen["args"].scenario is None


def test_plan_help_lists_the_algorithm_names(capsys):
    from services.cpp_planner import algorithms
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    out = capsys.readouterr().out
    assert all(name in out for name in algorithms.names())


# --- the demo's exit status ----------------------------------------------------------------

def outcome(state: str, *, timed_out: bool = False, died: dict | None = None) -> dict:
    return {"mission_state": state, "timed_out": timed_out, "services_died": died or {}}


@pytest.mark.parametrize("summary, code", [
    (outcome("succeeded"), 0),
    (outcome("incomplete"), 1),
    (outcome("failed"), 1),
    (outcome("canceled"), 1),
    (outcome("unknown"), 1),  # no executive state ever arrived
    (outcome("running", timed_out=True), 1),  # the cancel at the time limit got no answer
    (outcome("canceled", timed_out=True), 1),
    (outcome("succeeded", died={"perception": -9}), 1),
])
def test_demo_exit_code(summary, code):
    from common.demo import exit_code
    assert exit_code(summary) == code


def test_the_summary_says_what_was_given_up_and_why_waypoints_failed(capsys):
    from common.demo import print_summary
    summary = {
        "world": "indoor_square", "algorithm": "boustrophedon", "local_planner": "pure_pursuit",
        "localizer": "ground_truth", "mission_state": "incomplete", "coverage": 0.95,
        "region_m2": 36.0, "coverage_reachable": 0.97, "coverage_tracker": 0.95,
        "sim_time_s": 400.0, "wall_time_s": 40.0, "path_length_m": 300.0, "collisions": 0,
        "waypoints_reached": 150, "waypoints_total": 153, "waypoints_failed": 3,
        "waypoints_failed_by_reason": {"timed_out": 2, "no_progress": 1}, "plans": 4,
        "sections_given_up": [{"section": 0, "reason": "plan_cap", "plans": 4,
                               "detail": "still uncovered after 4 plans"}],
        "timed_out": False, "services_died": {}, "rrd": None}
    print_summary(summary, as_json=True)
    out, err = capsys.readouterr()
    assert "mission incomplete" in err
    assert "(3 failed: 1 no_progress, 2 timed_out)" in err
    assert "section 0 given up (plan_cap) after 4 plan(s): still uncovered after 4 plans" in err
    assert json.loads(out)["waypoints_failed_by_reason"] == {"timed_out": 2, "no_progress": 1}


def test_run_demo_refuses_a_scenario_for_another_world_before_anything_starts(nothing_starts):
    from common.demo import DemoOptions, run_demo
    with pytest.raises(ValueError, match="written for world two_rooms, not indoor_square"):
        run_demo(DemoOptions(world="indoor_square", scenario="closed_door"))
    with pytest.raises(ValueError, match="unknown scenario 'earthquake'"):
        run_demo(DemoOptions(scenario="earthquake"))
