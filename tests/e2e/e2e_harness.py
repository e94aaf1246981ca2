"""Real processes on real Zenoh sessions: every test stack gets a private multicast group, so
tests never see each other's (or a developer's) running services."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from common.bus import Node, bus_from_env
from common.demo import private_group
from common.launcher import Stack, load_compose

REPO = Path(__file__).resolve().parents[2]


@contextmanager
def running(services: list[str], log_path: Path, env: dict[str, str] | None = None
            ) -> Iterator[tuple[Stack, Node]]:
    """Start ``services`` from compose.yaml; yield the stack and a Node on the same group. The
    tracker's state and the executive's and the sim's checkpoints live beside ``log_path``: a
    stack never resumes another's mission, nor starts its robot where another's stopped."""
    group = private_group()
    specs = [s for s in load_compose(REPO / "compose.yaml", every_profile=True) if s.name in services]
    stack = Stack(specs, env={"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_SPEED": "max",
                              "COVNAV_SIM_MAP_DIR": str(log_path.parent / "maps"),
                              **private_state_env(log_path.parent), **(env or {})},
                  log_stream=log_path.open("w"))
    stack.start()
    try:
        with Node("test", bus_from_env(group=group)) as node:
            wait_alive(node, services)
            yield stack, node
    finally:
        stack.stop()


def private_state_env(directory: Path) -> dict[str, str]:
    """Env that puts the files a stack keeps across restarts in ``directory``."""
    return {"COVNAV_COVERAGE_TRACKER_STATE_PATH": str(directory / "coverage_state.npz"),
            "COVNAV_EXECUTIVE_CHECKPOINT_PATH": str(directory / "executive_checkpoint.json"),
            "COVNAV_SIM_CHECKPOINT_PATH": str(directory / "sim_checkpoint.json")}


def wait_alive(node: Node, services: list[str], timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while set(services) - node.alive_services():
        if time.monotonic() > deadline:
            missing = set(services) - node.alive_services()
            raise AssertionError(f"services not alive after {timeout_s} s: {missing}")
        time.sleep(0.3)
