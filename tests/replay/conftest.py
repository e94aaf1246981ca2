"""The process-replay tier's switch: ``pytest tests/replay --update-refs`` rewrites the reference
outputs from the current cores (and prints what changed), for a reviewer to accept in the diff."""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-refs", action="store_true", default=False,
                     help="process replay: rewrite tests/data/replay/*.ref.mcap from the cores")


@pytest.fixture
def update_refs(request: pytest.FixtureRequest) -> bool:
    return bool(request.config.getoption("--update-refs"))
