"""The lock: the Makefile installs the pinned, hashed versions of requirements-dev.txt, not the
ranges of pyproject.toml, and what is installed here is what the lock says."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

REPO = Path(__file__).resolve().parents[2]
LOCKS = {"requirements-dev.txt": True, "requirements.txt": False}  # lock → holds the dev extra
BUILD_LOCK = "requirements-build.txt"  # the build-system requirements, for the Dockerfile
PIN = re.compile(r"^([A-Za-z0-9_.\-]+)==([^\s\\;]+)")


def pins(lock: Path) -> dict[str, str]:
    out = {}
    for line in lock.read_text().splitlines():
        if found := PIN.match(line):
            out[canonicalize_name(found.group(1))] = found.group(2)
    return out


def project_requirements(*, with_dev: bool) -> list[Requirement]:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    if with_dev:
        reqs += project["optional-dependencies"]["dev"]
    return [Requirement(r) for r in reqs]


@pytest.mark.parametrize("lock_name", sorted(LOCKS))
def test_every_pin_is_hashed_and_every_requirement_locked(lock_name: str) -> None:
    lock = REPO / lock_name
    text = lock.read_text()
    pinned = pins(lock)
    blocks = re.split(r"\n(?=[A-Za-z0-9])", text.split("\n\n", 1)[-1].strip())
    for block in blocks:
        if PIN.match(block):
            assert "--hash=sha256:" in block, f"{lock_name}: no hash for {block.splitlines()[0]}"
    for req in project_requirements(with_dev=LOCKS[lock_name]):
        name = canonicalize_name(req.name)
        assert name in pinned, f"{lock_name} does not pin {req.name}"
        assert req.specifier.contains(pinned[name], prereleases=True), \
            f"{lock_name}: {name}=={pinned[name]} is outside pyproject's {req}"


def test_makefile_installs_from_the_lock() -> None:
    dry = subprocess.run(["make", "-n", "-B", "-C", str(REPO), ".venv/.installed-stamp"],
                         capture_output=True, text=True, check=True).stdout
    installs = [line for line in dry.splitlines() if " pip install" in line]
    assert any("--require-hashes -r requirements-dev.txt" in line for line in installs), installs
    for line in installs:
        if "requirements-dev.txt" not in line:
            assert "--no-deps" in line, f"an install that resolves outside the lock: {line}"
        assert ".[dev]" not in line and "--upgrade" not in line, line


def test_installed_versions_are_the_locked_ones() -> None:
    if Path(sys.prefix).resolve() != (REPO / ".venv").resolve():
        pytest.skip(f"runs in the Makefile's venv {REPO / '.venv'}, not {sys.prefix}")
    wrong = {}
    for name, version in pins(REPO / "requirements-dev.txt").items():
        installed = metadata.version(name)
        if installed != version:
            wrong[name] = (version, installed)
    assert not wrong, f"installed versions differ from the lock (locked, installed): {wrong}"


def test_the_build_lock_pins_the_build_backend_and_the_dockerfile_uses_the_locks() -> None:
    build = tomllib.loads((REPO / "pyproject.toml").read_text())["build-system"]["requires"]
    pinned = pins(REPO / BUILD_LOCK)
    for req in map(Requirement, build):
        name = canonicalize_name(req.name)
        assert name in pinned and req.specifier.contains(pinned[name]), (req, pinned)
        assert pinned[name] == pins(REPO / "requirements-dev.txt")[name], "one setuptools for both"
    dockerfile = (REPO / "Dockerfile").read_text()
    for lock in ("requirements.txt", BUILD_LOCK):
        assert f"--require-hashes -r {lock}" in dockerfile
    assert "--no-deps --no-build-isolation ." in dockerfile
