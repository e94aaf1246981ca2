"""Files a service keeps across its own restarts (checkpoints): written whole or not at all.

``write_atomically`` writes beside the final name, fsyncs and renames over it (``os.replace`` is
atomic on POSIX), so a reader finds the previous file or the new one, never half of one — a
SIGKILL in the middle of a write loses that write only. ``move_aside`` puts a file that is not to
be read back out of the way (``<name>.corrupt`` by default), so the next start does not trip over
it again and a person can still look at it. Pure file I/O.
"""

from __future__ import annotations

import os
from pathlib import Path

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
