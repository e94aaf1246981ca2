"""Fixtures of the multi-process tests; the harness itself is e2e_harness.py."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture
def stack_log(tmp_path: Path) -> Path:
    return tmp_path / "stack.log"
