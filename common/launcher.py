"""``covnav up``: run every service of compose.yaml as a local process (no Docker).

compose.yaml is the single source of truth: each service's ``command`` (``covnav run <name> ...``)
and ``environment`` are used as they are; by default the file installed with the package,
``COMPOSE_FILE`` (the repository's compose.yaml is a symlink to it). Logs are prefixed with the
service name. A service that dies is reported and the others keep running (so one can be replaced
by hand); Ctrl-C or SIGTERM stops them all (SIGTERM, then SIGKILL after a grace period), and
children are also tied to this process with PR_SET_PDEATHSIG so that none outlives it.
"""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

log = logging.getLogger("covnav.up")

COMPOSE_FILE = Path(__file__).with_name("compose.yaml")
GRACE_S = 5.0
PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    argv: tuple[str, ...]
    environment: dict[str, str] = field(default_factory=dict)


class ComposeError(ValueError):
    pass


def load_compose(path: str | Path | None = None, *, profiles: tuple[str, ...] = (),
                 every_profile: bool = False) -> list[ServiceSpec]:
    """The services of a compose file (default ``COMPOSE_FILE``) whose command is
    ``covnav run ...``, in file order. A service with ``profiles`` is left out unless one of
    them is among ``profiles`` (docker compose's ``--profile``) or ``every_profile``."""
    path = Path(path) if path is not None else COMPOSE_FILE
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ComposeError(f"cannot read {path}: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("services"), dict):
        raise ComposeError(f"{path}: no 'services' mapping")
    specs = []
    for name, body in doc["services"].items():
        command = body.get("command") if isinstance(body, dict) else None
        if isinstance(command, str):
            command = command.split()
        if not command or command[:2] != ["covnav", "run"]:
            continue  # e.g. a zenoh router image: not ours to run
        wanted = body.get("profiles") or []
        if wanted and not every_profile and not set(wanted) & set(profiles):
            continue
        env = body.get("environment") or {}
        if isinstance(env, list):
            env = dict(item.split("=", 1) for item in env)
        specs.append(ServiceSpec(name, tuple(str(c) for c in command),
                                 {str(k): str(v) for k, v in env.items()}))
    if not specs:
        raise ComposeError(f"{path}: no service runs 'covnav run ...'")
    return specs


def local_argv(spec: ServiceSpec) -> list[str]:
    """``covnav run <svc> args`` → this interpreter running the service module."""
    service, args = spec.argv[2], list(spec.argv[3:])
    return [sys.executable, "-m", f"services.{service}.main", *args]


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass
    os.setpgrp()


class Stack:
    """A set of running services; ``stop()`` leaves nothing behind."""

    def __init__(self, specs: list[ServiceSpec], *, env: dict[str, str] | None = None,
                 log_stream=None, quiet: bool = False) -> None:
        self.specs = specs
        self.extra_env = env or {}
        self.out = log_stream or sys.stdout
        self.quiet = quiet
        self.procs: dict[str, subprocess.Popen] = {}
        self.unexpected: dict[str, int] = {}
        self.cpu_s: dict[str, float] = {}  # CPU seconds per service, read by stop()
        self.stopping = False
        self._lock = threading.Lock()
        self._width = max(len(s.name) for s in specs)

    def start(self) -> None:
        for spec in self.specs:
            env = {**os.environ, **spec.environment, **self.extra_env, "PYTHONUNBUFFERED": "1"}
            proc = subprocess.Popen(local_argv(spec), env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                    preexec_fn=_die_with_parent, text=True, bufsize=1)
            self.procs[spec.name] = proc
            threading.Thread(target=self._pump, args=(spec.name, proc), daemon=True).start()

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            if not self.quiet:
                with self._lock:
                    self.out.write(f"{name:<{self._width}} | {line}")
                    self.out.flush()
        code = proc.wait()
        if not self.stopping:
            self.unexpected[name] = code
            with self._lock:
                self.out.write(f"{name:<{self._width}} | *** exited unexpectedly with code {code}; "
                               f"the other services keep running\n")
                self.out.flush()

    def running(self) -> list[str]:
        return [n for n, p in self.procs.items() if p.poll() is None]

    def cpu_seconds(self) -> dict[str, float]:
        """User + system CPU seconds each running service has used so far (Linux /proc)."""
        out = {}
        for name, proc in self.procs.items():
            seconds = process_cpu_s(proc.pid) if proc.poll() is None else None
            if seconds is not None:
                out[name] = seconds
        return out

    def stop(self) -> None:
        if not self.stopping:
            self.cpu_s = {**self.cpu_s, **self.cpu_seconds()}
        self.stopping = True
        for proc in self.procs.values():
            _signal_group(proc, signal.SIGTERM)
        deadline = time.monotonic() + GRACE_S
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(proc, signal.SIGKILL)
                proc.wait()


def process_cpu_s(pid: int) -> float | None:
    """utime + stime of a process from /proc/<pid>/stat [s]; None where it cannot be read."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()  # after the command name, which may hold spaces
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass


def up(compose_path: str | Path | None, *, only: list[str] | None, env: dict[str, str]) -> int:
    """Run the stack until Ctrl-C / SIGTERM; non-zero when a service died unexpectedly."""
    specs = load_compose(compose_path, every_profile=bool(only))  # named: started, as compose does
    if only:
        unknown = set(only) - {s.name for s in specs}
        if unknown:
            raise ComposeError(f"unknown services {sorted(unknown)}; known: {[s.name for s in specs]}")
        specs = [s for s in specs if s.name in only]
    stack = Stack(specs, env=env)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    stack.start()
    print(f"covnav up: started {', '.join(s.name for s in specs)} (Ctrl-C stops all)", flush=True)
    try:
        while not stop.is_set() and stack.running():
            stop.wait(0.5)
    finally:
        stack.stop()
    if stack.unexpected:
        print(f"covnav up: services that died: {stack.unexpected}", file=sys.stderr)
        return 1
    return 0
