"""The recorder's raw log against real processes on a real Zenoh session: a short session of the
sim is recorded; the MCAP holds every key seen on the bus, a query record for the
map query the test sends (request and reply verbatim); ``covnav replay --live`` re-publishes its
clock in order and paced by sim time; ``covnav log info`` reads it."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from e2e_harness import running

from common import messages as m
from common.bus import Fifo, Node, bus_from_env
from common.demo import private_group
from common.keys import by_expr
from common.logtools import replay_live
from common.mcaplog import log_info, read_log

pytestmark = pytest.mark.e2e

SERVICES = ["sim", "recorder"]
RECORD_S = 3.0  # wall seconds of recording


def test_the_raw_log_holds_every_key_and_the_map_query(tmp_path, stack_log):
    rrd = tmp_path / "session.rrd"
    seen: set[str] = set()
    with running(SERVICES, stack_log, env={"COVNAV_RECORDER_RRD": str(rrd)}) as (_stack, node):
        samples: Fifo[str] = Fifo(100_000)
        node.session.declare_subscriber("covnav/**", lambda s: samples.put(str(s.key_expr)))
        lidar = node.subscribe("lidar", Fifo[m.LidarPoints](64))
        deadline = time.monotonic() + 30.0
        while lidar.get(0.5) is None:
            assert time.monotonic() < deadline, "no lidar from the sim"
        reply = node.request("map", m.MapRequest(stamp=0.0), timeout_s=10.0)
        time.sleep(RECORD_S)
        seen = {expr for expr in samples.drain() if by_expr(expr, "r1") is not None}
    assert isinstance(reply, m.MapMsg)
    mcap = rrd.with_suffix(".mcap")
    topics = {c.topic for c in log_info(mcap).channels}
    assert {"covnav/r1/sim/lidar/points", "covnav/r1/sim/clock", "covnav/r1/log/query"} <= seen
    assert seen <= topics, f"on the bus but not in the log: {sorted(seen - topics)}"

    records = [r.message() for r in read_log(mcap, keys=["query_log"])]
    ours = [r for r in records if isinstance(r, m.QueryRecord) and r.key == "map"
            and r.service == "sim" and m.decode(r.reply, m.MapMsg).name == reply.name]
    assert ours, f"no map query record among {[(r.service, r.key) for r in records]}"
    assert m.decode(ours[0].request, m.MapRequest).stamp == 0.0

    revolutions = [r.message() for r in read_log(mcap, keys=["lidar"])]
    assert revolutions and all(isinstance(x, m.LidarPoints) and len(x.points) > 1000
                               for x in revolutions)

    with Node("replay-test", bus_from_env(group=private_group()), announce=False) as node:
        clocks = node.subscribe("clock", Fifo[m.Clock](10_000))
        logged = [r.message().stamp for r in read_log(mcap, keys=["clock"])]
        t0 = time.monotonic()
        assert replay_live(node, mcap, speed=10.0, keys=["clock"]) == len(logged)
        wall_s = time.monotonic() - t0
        time.sleep(0.3)
        replayed = [c.stamp for c in clocks.drain()]
    assert replayed == logged  # in order, none lost on loopback
    assert wall_s >= 0.8 * (logged[-1] - logged[0]) / 10.0  # paced by sim time

    out = subprocess.run([sys.executable, "-m", "common.cli", "log", "info", str(mcap)],
                         capture_output=True, text=True, timeout=30, check=True).stdout
    assert "covnav/r1/log/query" in out and "sim time" in out
