"""The demo's localizer: AMCL by default, one of the localizer's methods or a usage error, no
start pose injected by the demo, and the summary line shows the localizer with its error."""

import pytest

from common.cli import _parser, main
from common.demo import DemoOptions, print_summary, stack_env
from services.localizer.config import METHODS, LocalizerConfig

SUMMARY = {"world": "indoor_square", "algorithm": "boustrophedon", "local_planner": "dwa",
           "localizer": "amcl", "mission_state": "succeeded", "coverage": 0.995,
           "region_m2": 30.0, "coverage_reachable": 1.0, "coverage_tracker": 0.99,
           "sim_time_s": 400.0, "wall_time_s": 200.0, "path_length_m": 150.0, "collisions": 0,
           "waypoints_reached": 100, "waypoints_total": 100, "waypoints_failed": 0, "plans": 2,
           "loc_err_mean_m": 0.0043, "loc_err_p95_m": 0.0086, "loc_yaw_err_mean_deg": 0.12}


def test_amcl_is_the_default_and_the_choices_are_the_localizers_methods():
    demo = _parser()[0].parse_args(["demo"])
    assert demo.localizer == "amcl" == DemoOptions().localizer == LocalizerConfig().method
    for method in METHODS:
        assert _parser()[0].parse_args(["demo", "--localizer", method]).localizer == method


def test_an_unknown_localizer_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--localizer", "oracle"])
    assert exit_info.value.code == 2 and "--localizer" in capsys.readouterr().err


def test_the_demo_injects_no_start_pose():
    env = stack_env(DemoOptions(world="outdoor_open"))
    assert env["COVNAV_LOCALIZER_METHOD"] == "amcl"
    assert not [k for k in env if k.startswith("COVNAV_LOCALIZER_INITIAL")]


def test_summary_line_shows_the_localizer_and_its_mean_error(capsys):
    print_summary(SUMMARY, as_json=False)
    out = capsys.readouterr().out
    assert "localizer amcl: mean localisation error 4.3 mm, p95 8.6 mm" in out
    print_summary({**SUMMARY, "localizer": "ground_truth", "loc_err_mean_m": None}, as_json=False)
    assert "localizer ground_truth: no pose scored" in capsys.readouterr().out
