"""compose.yaml is the single source of truth, and `covnav up` leaves no process behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from common.cli import SERVICES
from common.demo import private_group
from common.launcher import load_compose

REPO = Path(__file__).resolve().parents[2]


def test_compose_file_is_valid_and_runs_every_service():
    doc = yaml.safe_load((REPO / "compose.yaml").read_text())
    specs = load_compose(REPO / "compose.yaml", every_profile=True)
    assert {s.name for s in specs} == set(SERVICES)
    by_default = {s.name for s in load_compose(REPO / "compose.yaml")}
    assert by_default == set(SERVICES) - {"navigation"}, "navigation is opt-in (its profile)"
    assert "navigation" in {s.name for s in load_compose(REPO / "compose.yaml",
                                                         profiles=("navigation",))}
    for name, body in doc["services"].items():
        assert body["command"][:3] == ["covnav", "run", name]
        assert body["image"] and body["network_mode"] == "host"
        assert set(body["x-covnav-io"]) <= {"in", "out", "serves"}
        assert set(body.get("profiles", [])) <= {"navigation"}
    assert (REPO / "Dockerfile").is_file()


def _descendants(pid: int) -> set[int]:
    out = subprocess.run(["ps", "-e", "-o", "pid=,ppid=,pgid="], capture_output=True, text=True)
    rows = [tuple(int(v) for v in line.split()) for line in out.stdout.splitlines() if line.strip()]
    children, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, ppid, _ in rows if ppid in frontier} - children
        children |= frontier
    return children


def _restarted(up_pid: int, victim: int) -> list[int]:
    """The cpp_planner processes under ``up`` other than ``victim``."""
    return [p for p in _descendants(up_pid) if p != victim and _cmdline_has(p, b"cpp_planner")]


def _cmdline_has(pid: int, text: bytes) -> bool:
    try:
        return text in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


@pytest.mark.e2e
def test_up_restarts_a_dead_service_and_ctrl_c_leaves_nothing(tmp_path):
    env = {**os.environ, "COVNAV_ZENOH_GROUP": private_group(), "COVNAV_SIM_SPEED": "1",
           "COVNAV_SIM_MAP_DIR": str(tmp_path / "maps"),
           "COVNAV_SIM_CHECKPOINT_PATH": str(tmp_path / "sim_checkpoint.json")}
    log = (tmp_path / "up.log").open("w")
    up = subprocess.Popen([sys.executable, "-m", "common.cli", "up", "-f", str(REPO / "compose.yaml"),
                           "sim", "cpp_planner", "perception"], cwd=REPO, env=env, stdout=log,
                          stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while len(_descendants(up.pid)) < 3 and time.monotonic() < deadline:
            time.sleep(0.5)
        services = _descendants(up.pid)
        assert len(services) >= 3
        time.sleep(3.0)
        victim = next(p for p in services if b"cpp_planner" in Path(f"/proc/{p}/cmdline").read_bytes())
        os.kill(victim, signal.SIGKILL)
        deadline = time.monotonic() + 30  # restart: on-failure brings it back after 1 s
        while time.monotonic() < deadline and not _restarted(up.pid, victim):
            time.sleep(0.3)
        assert up.poll() is None, "up must keep the other services running"
        restarted = _restarted(up.pid, victim)
        services |= set(restarted)
        # a second signal while the first is handled must not deadlock anything (issue 18)
        up.send_signal(signal.SIGINT)
        up.send_signal(signal.SIGINT)
        code = up.wait(timeout=30)
    finally:
        if up.poll() is None:
            up.kill()
    text = (tmp_path / "up.log").read_text()
    assert "cpp_planner" in text and "exited unexpectedly" in text
    assert restarted, "the restart policy did not bring cpp_planner back"
    assert "restart 1 in 1 s (restart: on-failure)" in text
    assert code != 0  # a service died
    time.sleep(0.5)
    alive = [p for p in services if Path(f"/proc/{p}").exists()
             and b"zombie" not in Path(f"/proc/{p}/status").read_bytes().lower()]
    assert not alive, f"left behind: {alive}"
