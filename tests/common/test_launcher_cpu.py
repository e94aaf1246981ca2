"""Per-service CPU seconds read from /proc (the demo's summary line)."""

import os
import subprocess
import sys
import time

import pytest

from common.launcher import process_cpu_s


def test_process_cpu_s_counts_a_busy_child_and_refuses_a_missing_pid():
    child = subprocess.Popen([sys.executable, "-c",
                              "import time\nt = time.process_time()\n"
                              "while time.process_time() - t < 0.3: pass\ntime.sleep(30)"])
    try:
        deadline = time.monotonic() + 20.0
        seconds = process_cpu_s(child.pid)
        while (seconds is None or seconds < 0.3) and time.monotonic() < deadline:
            time.sleep(0.05)
            seconds = process_cpu_s(child.pid)
        assert seconds is not None and seconds >= 0.3
    finally:
        child.kill()
        child.wait()
    assert process_cpu_s(child.pid) is None  # reaped: no /proc entry
    assert process_cpu_s(os.getpid()) is not None


def test_restart_policies_follow_compose():
    from common.launcher import ComposeError, ServiceSpec, parse_restart

    def spec(policy: str) -> ServiceSpec:
        return ServiceSpec("svc", ("covnav", "run", "svc"), restart=parse_restart("svc", policy))

    assert not spec("no").restarts_after(-9, 0)
    assert spec("on-failure").restarts_after(-9, 0) and not spec("on-failure").restarts_after(0, 0)
    assert spec("on-failure:2").restarts_after(1, 1) and not spec("on-failure:2").restarts_after(1, 2)
    assert spec("always").restarts_after(0, 10) and spec("unless-stopped").restarts_after(0, 0)
    assert parse_restart("svc", None) == "no" and parse_restart("svc", False) == "no"
    for bad in ("sometimes", "always:3", "on-failure:x"):
        with pytest.raises(ComposeError, match="restart"):
            parse_restart("svc", bad)
