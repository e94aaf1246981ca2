"""Config dataclass fields: a default and its ``--help`` text in one place (no other imports, so
pure cores may use config classes without pulling in the bus)."""

from __future__ import annotations

import dataclasses
from typing import Any


def option(default: Any, help_text: str) -> Any:
    """A config dataclass field with its default and its ``--help`` text (units in the text)."""
    return dataclasses.field(default=default, metadata={"help": help_text})
