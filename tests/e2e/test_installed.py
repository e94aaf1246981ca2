"""An installed covnav works without the repository: the wheel, built from what the Dockerfile
copies, goes without its dependencies into a fresh venv outside the repository, and runs there
from a directory outside it: the bundled worlds and scenario, a short sim, the packaged
compose.yaml, and a coverage plan over Zenoh from a cpp_planner that `covnav up` starts.

Nothing is downloaded: the wheel is built with this venv's locked setuptools, and the fresh venv
sees this venv's locked dependencies through a .pth file that names this site-packages. A path
line in a .pth only extends sys.path; the .pth files in the named directory (this venv's editable
covnav finder among them) are not run, so ``common`` has to come from the wheel — checked below.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest
from e2e_harness import wait_alive

from common import messages as m
from common.bus import Node, bus_from_env
from common.cli import SERVICES
from common.demo import private_group
from common.grid import encode_png
from services.sim.maps import build_map
from services.sim.world import load_world

pytestmark = pytest.mark.e2e

REPO = Path(__file__).resolve().parents[2]
SOURCES = ("pyproject.toml", "README.md", "bench", "common", "services")  # what the Dockerfile copies
NOT_PACKAGE_DATA = ("README.md",)  # docs beside the code, not read at run time
STEP_TIMEOUT_S = 60.0

INTROSPECT = """
import json, os, sys
import common, services.sim.scenario as scenario, services.sim.world as world
from common.launcher import COMPOSE_FILE
print(json.dumps({"common": common.__file__, "worlds_dir": str(world.WORLDS_DIR),
                  "worlds": world.known_worlds(), "scenarios_dir": str(scenario.SCENARIOS_DIR),
                  "compose": str(COMPOSE_FILE), "compose_is_file": COMPOSE_FILE.is_file(),
                  "sys_path": [os.path.abspath(p) for p in sys.path],
                  "editable_finders": [n for n in sys.modules if n.startswith("__editable__")]}))
"""


@dataclass(frozen=True)
class Installed:
    wheel: Path
    venv: Path
    workdir: Path  # outside the repository: the cwd of every run

    @property
    def python(self) -> Path:
        return self.venv / "bin" / "python"

    @property
    def covnav(self) -> Path:
        return self.venv / "bin" / "covnav"

    def run(self, *argv: str | Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([str(a) for a in argv], cwd=self.workdir, env={**clean_env(), **(env or {})},
                              capture_output=True, text=True, timeout=STEP_TIMEOUT_S)


def clean_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}


def check(proc: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert proc.returncode == 0, f"{proc.args} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    root = tmp_path_factory.mktemp("installed")
    assert not root.resolve().is_relative_to(REPO), "the install must live outside the repository"
    src = root / "src"
    src.mkdir()
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(REPO / name, src / name)
    check(subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-index",
                          "--no-build-isolation", "-w", str(root / "dist"), str(src)],
                         capture_output=True, text=True, timeout=STEP_TIMEOUT_S))
    (wheel,) = (root / "dist").glob("covnav-*.whl")
    venv = root / "venv"
    check(subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)],
                         capture_output=True, text=True, timeout=STEP_TIMEOUT_S))
    inst = Installed(wheel, venv, root / "work")
    inst.workdir.mkdir()
    check(subprocess.run([sys.executable, "-m", "pip", "--python", str(inst.python), "install",
                          "--quiet", "--no-deps", "--no-index", str(wheel)],
                         capture_output=True, text=True, timeout=STEP_TIMEOUT_S))
    site = check(inst.run(inst.python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"))
    deps = sorted({sysconfig.get_path("purelib"), sysconfig.get_path("platlib")})
    (Path(site.stdout.strip()) / "covnav-locked-deps.pth").write_text("\n".join(deps) + "\n")
    return inst


def test_the_wheel_holds_every_data_file_of_the_packages(installed: Installed) -> None:
    src = installed.wheel.parents[1] / "src"
    data = {p.relative_to(src).as_posix() for name in ("bench", "common", "services")
            for p in (src / name).rglob("*")
            if p.is_file() and p.suffix not in (".py", ".pyc") and p.name not in NOT_PACKAGE_DATA}
    with zipfile.ZipFile(installed.wheel) as whl:
        names = set(whl.namelist())
    assert {"common/compose.yaml", "services/sim/worlds/indoor_square.yaml",
            "services/sim/scenarios/table_5_5.yaml"} <= data
    assert data <= names, f"not in the wheel: {sorted(data - names)}"


def test_covnav_runs_from_the_installed_package_not_the_repository(installed: Installed) -> None:
    found = json.loads(check(installed.run(installed.python, "-c", INTROSPECT)).stdout)
    venv = installed.venv.resolve()
    for field in ("common", "worlds_dir", "scenarios_dir", "compose"):
        assert Path(found[field]).resolve().is_relative_to(venv), (field, found[field])
    assert not found["editable_finders"], found["editable_finders"]
    deps = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    from_repo = [p for p in found["sys_path"] if p not in deps and Path(p).resolve().is_relative_to(REPO)]
    assert not from_repo, f"the repository is on the installed venv's sys.path: {from_repo}"
    assert found["compose_is_file"]
    assert {"indoor_square", "outdoor_open"} <= set(found["worlds"])


def test_a_short_sim_runs_on_a_bundled_world_and_scenario(installed: Installed) -> None:
    group = {"COVNAV_ZENOH_GROUP": private_group()}
    sim = check(installed.run(installed.covnav, "run", "sim", "--world", "indoor_square",
                              "--scenario", "table_5_5", "--speed", "max", "--max-steps", "100",
                              "--map-dir", "maps", env=group))
    assert "unknown world" not in sim.stderr + sim.stdout
    assert "stopped after 100 steps" in sim.stderr + sim.stdout
    assert (installed.workdir / "maps" / "indoor_square.yaml").is_file()
    wrong = installed.run(installed.covnav, "run", "sim", "--world", "no_such_world", "--max-steps", "1",
                          env=group)
    assert wrong.returncode != 0
    known = re.search(r"unknown world 'no_such_world' \(known: ([^;]*);", wrong.stderr)
    assert known and {"indoor_square", "outdoor_open"} <= set(known.group(1).split(", ")), wrong.stderr


def test_up_finds_the_packaged_compose_file(installed: Installed) -> None:
    check(installed.run(installed.covnav, "up", "--help"))
    unknown = installed.run(installed.covnav, "up", "no_such_service")
    assert unknown.returncode == 2
    assert f"known: {', '.join(SERVICES)}" in unknown.stderr, unknown.stderr
    assert "site-packages/common/compose.yaml" in unknown.stderr, unknown.stderr  # the packaged one


def test_up_starts_a_planner_that_answers_a_coverage_query(installed: Installed, tmp_path: Path) -> None:
    group = private_group()
    occ = build_map(load_world("indoor_square"))
    request = m.CoveragePlanRequest(stamp=0.0, free_png=encode_png(occ.free),
                                    resolution_m=occ.spec.resolution_m, origin_x_m=occ.spec.origin_x_m,
                                    origin_y_m=occ.spec.origin_y_m, start_x_m=1.0, start_y_m=1.0,
                                    algorithm="boustrophedon")
    log = (tmp_path / "up.log").open("w")
    up = subprocess.Popen([str(installed.covnav), "up", "cpp_planner"], cwd=installed.workdir,
                          env={**clean_env(), "COVNAV_ZENOH_GROUP": group}, stdout=log,
                          stderr=subprocess.STDOUT, start_new_session=True)
    try:
        with Node("test", bus_from_env(group=group)) as node:
            wait_alive(node, ["cpp_planner"], timeout_s=STEP_TIMEOUT_S)
            reply = node.request("coverage_plan", request, timeout_s=STEP_TIMEOUT_S)
        assert isinstance(reply, m.CoveragePlanReply) and reply.code == "OK", reply
        assert len(reply.poses) > 10
        planners = [p for p in Path("/proc").glob("[0-9]*")
                    if _parent(p) == up.pid and b"services.cpp_planner.main" in _cmdline(p)]
        assert planners and all(_cmdline(p).split(b"\0")[0] == bytes(installed.python)
                                for p in planners), "the planner does not run on the installed venv"
    finally:
        up.send_signal(signal.SIGINT)
        try:
            up.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait()
        log.close()
    assert "started cpp_planner" in (tmp_path / "up.log").read_text()


def _cmdline(proc: Path) -> bytes:
    try:
        return (proc / "cmdline").read_bytes()
    except OSError:
        return b""


def _parent(proc: Path) -> int:
    try:
        return int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return -1
