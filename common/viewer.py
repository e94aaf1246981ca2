"""The Rerun viewer as a process: find the binary the ``rerun-sdk`` package ships, build its command
line (native window, or the web viewer served on loopback only), and start it for a live view,
checking that it came up. ``covnav view``, ``covnav demo --view`` and the recorder's ``--spawn``
use it; logging data to the viewer is common/rerun_adapter.py's.

The native viewer needs a screen (``DISPLAY`` or ``WAYLAND_DISPLAY`` on Linux); without one it is
refused here with a ``ViewerError`` saying so, rather than left to fail inside the viewer.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LOOPBACK = "127.0.0.1"
WEB_PORT = 9090  # the web viewer's HTTP port (rerun's default)
READY_TIMEOUT_S = 20.0  # until a spawned viewer accepts connections on its port
SURVIVE_S = 1.0  # a spawned viewer that lives this long after binding its port counts as up
ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")  # the viewer colours its log even into a file


class ViewerError(RuntimeError):
    """The viewer cannot start: no binary, no screen, or it exited at once (the message says)."""


def executable() -> str:
    """The rerun binary of the installed rerun-sdk (its ``rerun_cli`` package), else ``rerun`` on
    PATH; ViewerError when there is neither."""
    try:
        import rerun_cli
        bundled = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
        if bundled.is_file():
            return str(bundled)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found is None:
        raise ViewerError("no Rerun viewer: the rerun-sdk package ships none here and 'rerun' is "
                          "not on PATH (pip install rerun-sdk)")
    return found


def has_screen() -> bool:
    """Whether a native window can open (always assumed off Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def command(files: list[str], *, web: bool, port: int | None = None) -> list[str]:
    """The viewer's command line for ``files`` (none: it waits for a recorder to connect, on
    ``port``, default 9876); ``web``: serve the web viewer on loopback instead of a window.
    ViewerError when the native viewer has no screen to open on."""
    argv = [executable(), "--bind", LOOPBACK]
    if port is not None:
        argv += ["--port", str(port)]
    if web:
        argv += ["--web-viewer", "--web-viewer-port", str(WEB_PORT)]
    elif not has_screen():
        raise ViewerError("no screen for the native viewer (neither DISPLAY nor WAYLAND_DISPLAY "
                          "is set): open the .rrd where there is one, or serve the web viewer "
                          f"here with 'covnav view --web [FILE.rrd]' (http://{LOOPBACK}:{WEB_PORT}, "
                          "loopback only)")
    return argv + files


def spawn() -> tuple[subprocess.Popen, str]:
    """A live native viewer on a free loopback port, detached from this process (it outlives it),
    and the URL a recorder streams to; ViewerError when it does not come up (its last log lines)."""
    port = free_port()
    argv = command([], web=False, port=port)
    log_file = tempfile.NamedTemporaryFile(prefix="covnav-viewer-", suffix=".log", delete=False)
    proc = subprocess.Popen([*argv, "--expect-data-soon"], stdin=subprocess.DEVNULL,
                            stdout=log_file, stderr=subprocess.STDOUT, start_new_session=True)
    log_file.close()
    _wait_until_up(proc, port, Path(log_file.name))
    return proc, f"rerun+http://{LOOPBACK}:{port}/relay"


def free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


def _wait_until_up(proc: subprocess.Popen, port: int, log_path: Path) -> None:
    """Until the viewer accepts connections on ``port`` and is still alive ``SURVIVE_S`` later
    (a viewer that cannot open its window binds the port first, then exits)."""
    deadline = time.monotonic() + READY_TIMEOUT_S
    bound_at = None
    while proc.poll() is None:
        now = time.monotonic()
        if bound_at is None and _accepts(port):
            bound_at = now
        if bound_at is not None and now - bound_at >= SURVIVE_S:
            return
        if now > deadline:
            proc.kill()
            raise ViewerError(f"the viewer did not listen on port {port} within "
                              f"{READY_TIMEOUT_S:.0f} s (its log: {log_path})")
        time.sleep(0.1)
    lines = ANSI_ESCAPE.sub("", log_path.read_text(errors="replace")).strip().splitlines()
    said = [line.strip() for line in lines if " INFO " not in line][-1:]
    raise ViewerError(f"the viewer exited with status {proc.returncode}: "
                      + " / ".join(said) + f" (its log: {log_path})")


def _accepts(port: int) -> bool:
    try:
        with socket.create_connection((LOOPBACK, port), timeout=0.2):
            return True
    except OSError:
        return False
