"""`covnav eval` through the real stack on tiny_room (a 3 m x 2 m area): a two-run matrix
interrupted during its second run, resumed (only that run is run again), then served from the
cache. Each mission is cut at 60 s wall (the demo cancels it and reports it timed out): what is
tested is the evaluation around the missions, and the suite's time stays bounded on a loaded
machine."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]
MATRIX = ["--worlds", "tiny_room", "--algorithms", "boustrophedon,grid_tsp", "--local-planners",
          "dwa", "--seeds", "1", "--localizer", "ground_truth", "--timeout", "60"]


def covnav_eval(tmp: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "common.cli", "eval", *MATRIX, "--out", str(tmp / "out"),
            "--results", str(tmp / "results.md"), *extra]


def records(tmp: Path) -> list[Path]:
    return sorted((tmp / "out" / "runs").rglob("*.json"))


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory) -> dict:
    """The matrix stopped (SIGTERM) once its first record is written, then resumed with 2 jobs."""
    tmp = tmp_path_factory.mktemp("eval")
    proc = subprocess.Popen(covnav_eval(tmp, "--jobs", "1"), cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600
    while not records(tmp) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.5)
    time.sleep(5.0)  # the second run's stack is starting or running
    proc.send_signal(signal.SIGTERM)
    _, interrupted_err = proc.communicate(timeout=120)
    after_kill = records(tmp)
    resumed = subprocess.run(covnav_eval(tmp, "--jobs", "2", "--json"), cwd=REPO,
                             capture_output=True, text=True, timeout=900)
    return {"tmp": tmp, "interrupted_rc": proc.returncode, "interrupted_err": interrupted_err,
            "after_kill": after_kill, "resumed": resumed}


def test_an_interrupted_run_leaves_no_record_and_the_resume_runs_only_it(evaluated):
    assert evaluated["interrupted_rc"] == 130, evaluated["interrupted_err"][-2000:]
    assert len(evaluated["after_kill"]) == 1, evaluated["interrupted_err"][-2000:]
    tmp = evaluated["tmp"]
    assert not list((tmp / "out").rglob("*.tmp"))
    resumed = evaluated["resumed"]
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    doc = json.loads(resumed.stdout.strip().splitlines()[-1])
    assert (doc["runs"], doc["ran"], doc["cached"], doc["failed"]) == (2, 1, 1, 0), doc


def test_two_runs_give_records_figures_and_a_markdown_then_the_cache_serves_a_rerun(evaluated):
    tmp = evaluated["tmp"]
    doc = json.loads(evaluated["resumed"].stdout.strip().splitlines()[-1])
    assert set(doc["cells"]) == {"tiny_room/dwa/boustrophedon", "tiny_room/dwa/grid_tsp"}
    for cell in doc["cells"].values():
        assert set(cell["coverage"]) == {"median", "min", "max"} and cell["coverage"]["median"] > 0.3
        assert cell["time_min"]["median"] > 0 and cell["collisions_max"] is not None
    for path in records(tmp):
        rec = json.loads(path.read_text())
        summary = rec["summary"]
        assert rec["error"] is None and summary["time_limit_s"] > 0, rec
        assert summary["coverage_vs_time"][-1][1] == pytest.approx(summary["coverage"], abs=1e-3)
        assert summary["service_cpu_s"] and path.with_suffix(".png").stat().st_size > 0
        assert not path.with_suffix(".rrd").exists()  # only with --record
    text = (tmp / "results.md").read_text()
    assert "| metric | | Alg1 grid_tsp | Alg2 boustrophedon |" in text
    assert "covnav eval --worlds tiny_room" in text and "Load average" in text
    images = sorted(p.name for p in (tmp / "results_files").glob("*.png"))
    assert images == ["coverage_tiny_room_dwa.png", "tiny_room_dwa_boustrophedon.png",
                      "tiny_room_dwa_grid_tsp.png"]
    t0 = time.monotonic()
    again = subprocess.run(covnav_eval(tmp, "--json"), cwd=REPO, capture_output=True, text=True,
                           timeout=120)
    assert again.returncode == 0, again.stderr[-2000:]
    doc = json.loads(again.stdout.strip().splitlines()[-1])
    assert (doc["ran"], doc["cached"]) == (0, 2) and time.monotonic() - t0 < 60
