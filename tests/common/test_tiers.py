"""The tier guard of tests/conftest.py: a test without the e2e marker gets no bus and no covnav
process, and says which test reached for them."""

from __future__ import annotations

import subprocess
import sys

import pytest

from common.bus import BusConfig, Node


def test_a_unit_test_cannot_open_a_zenoh_session():
    with pytest.raises(RuntimeError, match="test_a_unit_test_cannot_open.* not marked e2e"):
        Node("tier_check", BusConfig())


@pytest.mark.parametrize("command", [
    [sys.executable, "-m", "services.sim.main", "--help"],
    [sys.executable, "-m", "common.cli", "demo", "--help"],
    "covnav run sim --help",
])
def test_a_unit_test_cannot_start_a_covnav_process(command):
    with pytest.raises(RuntimeError, match="starts a covnav process"):
        subprocess.run(command, shell=isinstance(command, str), check=False)


def test_other_helper_processes_still_run(tmp_path):
    covnav_dir = tmp_path / "covnav"  # a clone is often called covnav: not a covnav command
    covnav_dir.mkdir()
    done = subprocess.run([sys.executable, "-c", "print('ok')", str(covnav_dir)],
                          capture_output=True, text=True, check=True, cwd=covnav_dir)
    assert done.stdout.strip() == "ok"
