"""Files a service keeps across its own restarts (checkpoints): written whole or not at all.

``write_atomically`` writes beside the final name, fsyncs and renames over it (``os.replace`` is
atomic on POSIX), so a reader finds the previous file or the new one, never half of one — a
SIGKILL in the middle of a write loses that write only. ``move_aside`` puts a file that is not to
be read back out of the way (``<name>.corrupt`` by default), so the next start does not trip over
it again and a person can still look at it. ``decode_versioned`` reads a checkpoint's JSON
document back: its format and version checked, any malformed content one error of the caller's.
Pure file I/O.
"""

from __future__ import annotations

import json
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
