"""The test tiers stay honest: only ``e2e`` tests may open a Zenoh session or start a covnav process.

Outside an ``e2e`` test, ``zenoh.open`` and starting a covnav process (``python -m services.…`` or
``-m common.…``, or the ``covnav`` script) raise ``TierError`` naming the test: per test for every
test without the marker, and for the whole session when no ``e2e`` test is selected (``make unit``
= ``-m "not e2e"``), so fixtures of any scope are covered too. Other helper processes (``make -n``,
a busy ``python -c`` child) are not a bus and stay allowed.
"""

from __future__ import annotations

import os
import shlex
import subprocess
from pathlib import Path
from typing import Any

import pytest
import zenoh

REAL_ZENOH_OPEN = zenoh.open
REAL_POPEN = subprocess.Popen
COVNAV_PACKAGES = ("services", "common", "bench")


class TierError(RuntimeError):
    """A test outside the e2e tier reached for the bus or a covnav process."""


def _current_test() -> str:
    return os.environ.get("PYTEST_CURRENT_TEST", "a test").split(" ")[0]


def _refuse(what: str) -> TierError:
    return TierError(f"{_current_test()} {what} but is not marked e2e: mark it "
                     "@pytest.mark.e2e (tests/conftest.py keeps unit tests off the bus)")


def _no_zenoh_session(*args: Any, **kwargs: Any) -> Any:
    raise _refuse("opens a Zenoh session")


def is_covnav_command(args: Any) -> bool:
    """Whether a Popen ``args`` runs covnav code: the ``covnav`` script, or ``-m services.…`` /
    ``-m common.…`` (a shell string is split first)."""
    if isinstance(args, (str, bytes, os.PathLike)):
        words = shlex.split(os.fsdecode(args))
    else:
        words = [os.fsdecode(a) for a in args]
    if words and Path(words[0]).name == "covnav":
        return True
    return any(word == "-m" and following.split(".")[0] in COVNAV_PACKAGES
               for word, following in zip(words, words[1:], strict=False))


class GuardedPopen(REAL_POPEN):  # type: ignore[misc, valid-type]
    """``subprocess.Popen`` that refuses covnav commands (``subprocess.run`` goes through it)
    before any process or Popen object exists."""

    def __new__(cls, args: Any, *rest: Any, **kwargs: Any) -> GuardedPopen:
        if is_covnav_command(args):
            raise _refuse(f"starts a covnav process ({args!r})")
        return super().__new__(cls)


@pytest.fixture(autouse=True)
def _unit_tests_use_no_bus(request: pytest.FixtureRequest,
                           monkeypatch: pytest.MonkeyPatch) -> None:
    if request.node.get_closest_marker("e2e") is None:
        monkeypatch.setattr(zenoh, "open", _no_zenoh_session)
        monkeypatch.setattr(subprocess, "Popen", GuardedPopen)


def pytest_collection_finish(session: pytest.Session) -> None:
    """No e2e test selected: guard the whole session, module- and session-scoped fixtures too."""
    if not any(item.get_closest_marker("e2e") for item in session.items):
        zenoh.open = _no_zenoh_session
        subprocess.Popen = GuardedPopen  # type: ignore[misc]


def pytest_unconfigure(config: pytest.Config) -> None:
    zenoh.open = REAL_ZENOH_OPEN
    subprocess.Popen = REAL_POPEN  # type: ignore[misc]
