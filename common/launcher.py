"""``covnav up``: run every service of compose.yaml as a local process (no Docker).

compose.yaml is the single source of truth: each service's ``command`` (``covnav run <name> ...``)
and ``environment`` are used as they are; by default the file installed with the package,
``COMPOSE_FILE`` (the repository's compose.yaml is a symlink to it). Logs are prefixed with the
service name. A service that dies is reported and the others keep running; ``covnav up`` then
honours the service's compose ``restart`` policy (``no``, ``on-failure[:N]``, ``always``,
``unless-stopped``) with a back-off of 1 s doubling to ``BACKOFF_MAX_S`` (back to 1 s after a run
of ``BACKOFF_RESET_S``), and logs every restart. A service stopped on purpose (SIGTERM, exit 0) is
not restarted under ``on-failure``, so one can be replaced by hand. Ctrl-C or SIGTERM stops them
all (SIGTERM, then SIGKILL after a grace period), and children are also tied to this process with
PR_SET_PDEATHSIG so that none outlives it.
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

from common.service import StopFlag

log = logging.getLogger("covnav.up")

COMPOSE_FILE = Path(__file__).with_name("compose.yaml")
GRACE_S = 5.0
PR_SET_PDEATHSIG = 1
BACKOFF_MAX_S = 30.0
BACKOFF_RESET_S = 60.0  # a run this long counts as healthy: the next restart waits 1 s again
RESTART_POLICIES = ("no", "on-failure", "always", "unless-stopped")


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    argv: tuple[str, ...]
    environment: dict[str, str] = field(default_factory=dict)
    restart: str = "no"  # compose's restart policy: no | on-failure[:N] | always | unless-stopped

    def restarts_after(self, code: int, restarts: int) -> bool:
        """Whether an unexpected exit with ``code`` is followed by restart number ``restarts+1``."""
        policy, _, limit = self.restart.partition(":")
        if policy == "no" or (limit and restarts >= int(limit)):
            return False
        return policy in ("always", "unless-stopped") or code != 0


def parse_restart(name: str, value: object) -> str:
    text = "no" if value is None or value is False else str(value)
    policy, _, limit = text.partition(":")
    if policy not in RESTART_POLICIES or (limit and (policy != "on-failure" or not limit.isdigit())):
        raise ComposeError(f"service {name}: restart {text!r} is not one of no, on-failure[:N], "
                           f"always, unless-stopped")
    return text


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
                                 {str(k): str(v) for k, v in env.items()},
                                 parse_restart(name, body.get("restart"))))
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
                 log_stream=None, quiet: bool = False, restart: bool = False) -> None:
        """``restart``: honour each service's restart policy (``covnav up``); off, a dead
        service stays dead (the demo and the tests replace services by hand)."""
        self.specs = specs
        self.extra_env = env or {}
        self.out = log_stream or sys.stdout
        self.quiet = quiet
        self.restart = restart
        self.procs: dict[str, subprocess.Popen] = {}
        self.unexpected: dict[str, int] = {}
        self.restarts: dict[str, int] = {}  # restarts so far, per service
        self.cpu_s: dict[str, float] = {}  # CPU seconds per service, read by stop()
        self.stopping = False
        self._pending: set[str] = set()  # services waiting out their back-off
        self._lock = threading.Lock()
        self._width = max(len(s.name) for s in specs)

    def start(self) -> None:
        for spec in self.specs:
            self._launch(spec)

    def _launch(self, spec: ServiceSpec) -> None:
        """Start the service, and a thread that pumps its output and supervises it."""
        proc = self._spawn(spec)
        threading.Thread(target=self._supervise, args=(spec, proc), daemon=True).start()

    def _spawn(self, spec: ServiceSpec) -> subprocess.Popen:
        env = {**os.environ, **spec.environment, **self.extra_env, "PYTHONUNBUFFERED": "1"}
        proc = subprocess.Popen(local_argv(spec), env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                preexec_fn=_die_with_parent, text=True, bufsize=1)
        self.procs[spec.name] = proc
        return proc

    def _supervise(self, spec: ServiceSpec, proc: subprocess.Popen) -> None:
        """Pump ``proc``'s output until it exits; restart it per its policy, from this same
        thread (PR_SET_PDEATHSIG fires when the thread that started a child ends, so the one
        that restarts a service must outlive it)."""
        name = spec.name
        while True:
            started_s = time.monotonic()
            assert proc.stdout is not None
            for line in proc.stdout:
                if not self.quiet:
                    self._say(name, line)
            code = proc.wait()
            if self.stopping or self.procs.get(name) is not proc:
                return  # stopped on purpose, or replaced by hand
            self.unexpected[name] = code
            restarts = self.restarts.get(name, 0)
            if not (self.restart and spec.restarts_after(code, restarts)):
                self._say(name, f"*** exited unexpectedly with code {code}; the other services "
                          f"keep running\n")
                return
            if time.monotonic() - started_s >= BACKOFF_RESET_S:
                restarts = 0
            delay_s = min(BACKOFF_MAX_S, 2.0 ** restarts)
            self.restarts[name] = restarts + 1
            self._say(name, f"*** exited unexpectedly with code {code}; restart {restarts + 1} in "
                      f"{delay_s:g} s (restart: {spec.restart})\n")
            with self._lock:
                self._pending.add(name)
            deadline = time.monotonic() + delay_s
            while time.monotonic() < deadline and not self.stopping:
                time.sleep(0.1)
            with self._lock:
                self._pending.discard(name)
                if self.stopping:
                    return
                proc = self._spawn(spec)

    def _say(self, name: str, line: str) -> None:
        with self._lock:
            self.out.write(f"{name:<{self._width}} | {line}")
            self.out.flush()

    def running(self) -> list[str]:
        """Services running now, or waiting out a restart back-off."""
        return [n for n, p in self.procs.items() if p.poll() is None or n in self._pending]

    def cpu_seconds(self) -> dict[str, float]:
        """User + system CPU seconds each running service has used so far (Linux /proc)."""
        out = {}
        for name, proc in self.procs.items():
            seconds = process_cpu_s(proc.pid) if proc.poll() is None else None
            if seconds is not None:
                out[name] = seconds
        return out

    def stop(self) -> None:
        with self._lock:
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
    stack = Stack(specs, env=env, restart=True)
    stop = StopFlag.install()
    stack.start()
    print(f"covnav up: started {', '.join(s.name for s in specs)} (Ctrl-C stops all)", flush=True)
    try:
        while not stop.requested and stack.running():
            time.sleep(0.2)
    finally:
        stack.stop()
    if stack.unexpected:
        restarted = {n: c for n, c in stack.restarts.items() if c}
        print(f"covnav up: services that died (last exit code): {stack.unexpected}"
              + (f"; restarts: {restarted}" if restarted else ""), file=sys.stderr)
        return 1
    return 0
