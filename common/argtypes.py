"""argparse ``type=`` checks for the covnav commands: a bad value fails at parse time (exit 2,
the option named in the message) before anything is started.

Each check returns the value as the command uses it, or raises ``argparse.ArgumentTypeError``
with a one-line reason; argparse prefixes the option's name.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path

ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def positive_int(text: str) -> int:
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    value = _float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    value = _float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def finite_float(text: str) -> float:
    return _float(text)


def speed(text: str) -> str:
    """A real-time factor as the simulator takes it: a positive number or 'max'."""
    from services.sim.config import SimConfig
    return _accepted(text, lambda t: SimConfig(speed=t), ValueError)


def world(text: str) -> str:
    """A world the simulator can load: a name in services/sim/worlds or a world / map yaml path."""
    from services.sim.world import WorldError, load_world
    return _accepted(text, load_world, WorldError)


def scenario(text: str) -> str:
    """A scenario the simulator can load: a bundled name (services/sim/scenarios) or a yaml path
    (returned absolute, since the services may run elsewhere); a bad file names its line."""
    from services.sim.scenario import load_scenario
    from services.sim.world import WorldError
    try:
        load_scenario(text)
    except WorldError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return str(Path(text).absolute()) if Path(text).suffix else text


def compose_file(text: str) -> str:
    """A compose file with at least one ``covnav run`` service."""
    from common.launcher import ComposeError, load_compose
    return _accepted(text, load_compose, ComposeError)


def _accepted(text: str, load: Callable[[str], object], error: type[Exception]) -> str:
    """``text`` when ``load(text)`` takes it; its ``error`` as argparse's usage error."""
    try:
        load(text)
    except error as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def existing_file(text: str) -> str:
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text!r}")
    return text


def writable_file(text: str) -> str:
    """A file path that can be created or overwritten: not a directory, and its nearest existing
    parent is a directory a file can be created in (tried with a temporary file, which also
    catches read-only and virtual file systems; missing parents are created later)."""
    path = Path(text)
    if not text or path.is_dir():
        raise argparse.ArgumentTypeError(f"needs a file path, {text!r} is a directory")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text!r} is not writable")
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot create {text!r}: {parent} is not a writable "
                                         f"directory ({exc.strerror})") from None
    return text


def env_pair(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` with KEY an environment variable name."""
    key, sep, value = text.partition("=")
    if not sep or not ENV_NAME.fullmatch(key):
        raise argparse.ArgumentTypeError(f"takes KEY=VALUE with KEY a variable name, got {text!r}")
    return key, value


def region(text: str) -> tuple[tuple[float, float], ...]:
    """``"x,y x,y ..."`` → polygon vertices; two vertices are the opposite corners of a box."""
    try:
        points = [tuple(float(v) for v in pair.split(",")) for pair in text.replace(";", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not numbers: {text!r} (expected X,Y X,Y ...)") from None
    if any(len(p) != 2 or not all(math.isfinite(v) for v in p) for p in points):
        raise argparse.ArgumentTypeError(f"each vertex is X,Y with finite numbers: {text!r}")
    if len(points) == 2:
        (x0, y0), (x1, y1) = points
        points = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    if len(points) < 3:
        raise argparse.ArgumentTypeError(f"a region needs two box corners or >= 3 vertices: {text!r}")
    return tuple((p[0], p[1]) for p in points)


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value
