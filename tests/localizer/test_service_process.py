"""A real localizer process (``--method amcl``) over a real Zenoh session on loopback.

The test is the rest of the world: a router-mode node serving the synthetic room on covnav/map,
publishing odometry and scans of a straight drive in lockstep with the poses that come back, and
in between bad payloads (NaN / −inf / too-long scans, odometry back in time, undecodable bytes,
an initial pose outside the map). The service must count and log each, and keep publishing good
poses. The router listens on a private port and the service joins it in client mode, so other
stacks running on this host are not seen.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from localizer_msgs import odom_msg, scan_msg

from bench.fixtures import localizer as syn
from common import messages as m
from common.bus import BusConfig, Fifo, Node
from common.grid import encode_png

REPO = Path(__file__).resolve().parents[2]
POSE_TIMEOUT_S = 20.0

pytestmark = pytest.mark.e2e


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class World:
    """The test side: map server, odometry + scan publisher, pose collector."""

    def __init__(self, node: Node, room) -> None:
        self.node, self.room = node, room
        self.poses: Fifo[m.PoseEstimate] = node.subscribe("pose", Fifo(1000))
        self.corrections = node.subscribe("map_from_odom", Fifo(1000))
        self.odom_pub, self.scan_pub = node.publisher("odom"), node.publisher("scan")
        self._raw_scan = node.session.declare_publisher(node.expr("scan"))
        self._raw_odom = node.session.declare_publisher(node.expr("odom"))
        self._stop = threading.Event()
        maps = node.queryable("map")
        reply = m.MapMsg(stamp=0.0, name=room.name, image_png=encode_png(room.image),
                         resolution_m=room.spec.resolution_m, origin_x_m=room.spec.origin_x_m,
                         origin_y_m=room.spec.origin_y_m)
        self._server = threading.Thread(
            target=lambda: [maps.poll(lambda _: reply, lambda _: reply, 0.1)
                            for _ in iter(self._stop.is_set, True)], daemon=True)
        self._server.start()
        self.odom_t = -1.0

    def close(self) -> None:
        self._stop.set()
        self._server.join(2.0)

    def wait_for_subscribers(self, proc: subprocess.Popen) -> None:
        """Until the service has subscribed to odometry and scans (it fetches the map first)."""
        deadline = time.monotonic() + POSE_TIMEOUT_S
        while not (self._raw_scan.matching_status.matching
                   and self._raw_odom.matching_status.matching):
            assert proc.poll() is None and time.monotonic() < deadline, "localizer did not start"
            time.sleep(0.1)

    def drive_to(self, t_end: float) -> list[m.PoseEstimate]:
        """Odometry at 50 Hz and a scan at 10 Hz up to ``t_end``; each scan waits for its pose."""
        out = []
        t = math.floor(self.odom_t * 10 + 1e-6) / 10 + 0.1
        while t <= t_end + 1e-9:
            self.odometry_until(t + 0.02)
            self.scan_pub.put(scan_msg(self.room, (1.0 + 0.5 * t, 1.0, 0.0), round(t, 3)))
            out.append(self.wait_pose(round(t, 3)))
            t += 0.1
        return out

    def odometry_until(self, t_end: float) -> None:
        t = self.odom_t + 0.02
        while t <= t_end + 1e-9:
            self.odom_pub.put(odom_msg(round(t, 3), (0.5 * t, 0.0, 0.0)))
            self.odom_t = t
            t += 0.02

    def wait_pose(self, stamp: float) -> m.PoseEstimate:
        while (pose := self.poses.get(POSE_TIMEOUT_S)) is not None:
            if abs(pose.stamp - stamp) < 1e-6:
                return pose
        raise AssertionError(f"no pose for the scan at {stamp:.2f} s")

    def bad_scans_and_odometry(self) -> None:
        t = round(self.odom_t, 3)
        good = scan_msg(self.room, (1.0 + 0.5 * t, 1.0, 0.0), t)
        nan = good.ranges.copy()
        nan[10] = np.nan
        self._raw_scan.put(m.encode(good).replace(good.ranges.tobytes(), nan.tobytes()))
        neg_inf = good.ranges.copy()
        neg_inf[::3] = -np.inf
        self.scan_pub.put(m.LaserScan(stamp=t, ranges=neg_inf,
                                      angle_increment_rad=good.angle_increment_rad))
        time.sleep(0.3)  # latest value wins: let the idle service take this one first
        self.scan_pub.put(m.LaserScan(stamp=t, ranges=np.ones(900, np.float32),
                                      angle_increment_rad=good.angle_increment_rad))
        self._raw_scan.put(b"\x93not a scan")
        self.odom_pub.put(odom_msg(t - 1.0, (0.0, 0.0, 0.0)))  # back in time
        self._raw_odom.put(b"garbage")


@pytest.fixture(scope="module")
def room():
    return syn.room_map()


@pytest.mark.e2e
def test_running_localizer_rejects_bad_input_and_keeps_tracking(room, tmp_path):
    port, robot = _free_port(), f"t{os.getpid()}"
    bus = BusConfig(robot=robot, mode="router", listen=(f"tcp/127.0.0.1:{port}",),
                    multicast_interface="")
    log_path = tmp_path / "localizer.log"
    with Node("test_world", bus) as node, open(log_path, "w") as log_file:
        world = World(node, room)
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.localizer.main", "--method", "amcl", "--robot", robot,
             "--mode", "client", "--connect", f"tcp/127.0.0.1:{port}", "--listen", "",
             "--initial-pose", "1.1,0.9,0", "--no-pose-at-odom-rate"],
            cwd=REPO, stdout=log_file, stderr=subprocess.STDOUT)
        try:
            world.wait_for_subscribers(proc)
            first = world.drive_to(3.0)
            world.bad_scans_and_odometry()
            reply = node.request("localizer_cmd", m.LocalizerCommand(
                stamp=0.0, x_m=-30.0, y_m=2.0, covariance=np.eye(3) * 0.01), timeout_s=10.0)
            after = world.drive_to(6.0)
        finally:
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(15.0)
            world.close()
    log = log_path.read_text()
    assert code == 0, log
    assert isinstance(reply, m.Reply) and reply.code == "POSE_REJECTED"
    assert all(p.valid and p.source == "amcl" for p in first[1:] + after)
    end = after[-1]
    assert math.hypot(end.x_m - (1.0 + 0.5 * end.stamp), end.y_m - 1.0) < 0.1, end
    assert world.corrections.drain(), "no map_from_odom published"
    for where in ("dropped payload on scan", "dropped payload on odom",
                  "dropped payload on localizer_cmd"):
        assert where in log, log
    counts = next(line for line in log.splitlines() if "dropped payloads:" in line)
    assert "'scan': 4" in counts and "'odom': 2" in counts and "'localizer_cmd': 1" in counts
