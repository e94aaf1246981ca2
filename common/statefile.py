"""Files a service keeps across its own restarts (checkpoints): written whole or not at all.

``write_atomically`` writes beside the final name, fsyncs and renames over it (``os.replace`` is
atomic on POSIX), so a reader finds the previous file or the new one, never half of one — a
SIGKILL in the middle of a write loses that write only. ``move_aside`` puts a file that is not to
be read back out of the way (``<name>.corrupt`` by default), so the next start does not trip over
it again and a person can still look at it. ``decode_versioned`` reads a checkpoint's JSON
document back: its format and version checked, any malformed content one error of the caller's.
``read_if_any`` and ``set_aside`` are a loader's two ends: the file's bytes (None, with one
warning, when it cannot be read), and a checkpoint not resumed moved aside with one warning.
Pure file I/O.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from common import messages as m

T = TypeVar("T")

CORRUPT_SUFFIX = ".corrupt"


def write_atomically(path: Path, data: bytes) -> None:
    """``data`` as the whole content of ``path`` (its directory is made when missing)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def move_aside(path: Path, suffix: str = CORRUPT_SUFFIX) -> Path:
    """Rename ``path`` to ``<name><suffix>`` (over an older one) and return the new path;
    OSError when it cannot be moved."""
    aside = path.with_name(path.name + suffix)
    os.replace(path, aside)
    return aside


def decode_versioned(data: bytes, *, fmt: str, version: int, decode: Callable[[dict[str, Any]], T],
                     error: type[Exception]) -> T:
    """``decode`` of the JSON document in ``data`` whose ``format`` is ``fmt`` and ``version`` is
    ``version``; ``error`` (with what is wrong) for another document, another version, or content
    ``decode`` cannot read (a missing key, a wrong type, a bad value)."""
    try:
        doc = json.loads(data)
        if not isinstance(doc, dict) or doc.get("format") != fmt:
            raise error(f"not a {fmt} document")
        if doc.get("version") != version:
            raise error(f"version {doc.get('version')!r}, this build reads {version}")
        return decode(doc)
    except error:
        raise
    except (ValueError, KeyError, TypeError, AttributeError, m.MessageError) as exc:
        raise error(f"{type(exc).__name__}: {exc}") from None


def read_if_any(path: Path, log: logging.Logger, *, then: str) -> bytes | None:
    """The bytes of ``path``; None when there is no such file, or (with a warning ending in
    ``then``, what the service does instead) when it cannot be read."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        log.warning("cannot read the checkpoint %s (%s): %s", path, exc, then)
        return None


def set_aside(path: Path, why: str, log: logging.Logger, *, then: str,
              suffix: str = CORRUPT_SUFFIX) -> None:
    """Move the checkpoint ``path`` that is not resumed (``why``) aside, with one warning ending in
    ``then``; if it cannot be moved, the warning says so and it stays."""
    try:
        aside = move_aside(path, suffix)
    except OSError as exc:
        log.warning("checkpoint %s not resumed: %s; it cannot be moved aside (%s), the next "
                    "write replaces it; %s", path, why, exc, then)
        return
    log.warning("checkpoint %s not resumed: %s; moved to %s, %s", path, why, aside, then)
