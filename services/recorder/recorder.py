"""The recorder's loop: every sample to the raw log, a decimated view of them to Rerun (see
services/recorder/main.py for what it reads and writes)."""

from __future__ import annotations

import logging
import time
import uuid
from collections import deque
from pathlib import Path

from common import messages as m
from common.bus import Fifo, Node, RequestError
from common.keys import KEYS, Key
from common.mcaplog import LogWriter, stamp_of
from common.rerun_adapter import TRUTH_PAIRED, VIEWED, RerunLogger, close_recording, open_recording
from common.viewer import ViewerError, spawn
from services.recorder.config import RecorderConfig

log = logging.getLogger("covnav.recorder")
TRUTHS_KEPT = 64  # recent ground-truth samples (1.3 s at 50 Hz) to pair viewed poses and scans with


class Recorder:
    def __init__(self, node: Node, cfg: RecorderConfig) -> None:
        self.node, self.cfg = node, cfg
        for path in (cfg.rrd, cfg.mcap_path()):
            if path:
                Path(path).parent.mkdir(parents=True, exist_ok=True)
        recording_id = cfg.recording_id or uuid.uuid4().hex
        live_urls = [*_spawned_viewer(cfg), *([cfg.connect_url] if cfg.connect_url else [])]
        log.info("Rerun recording %s to %s", recording_id,
                 ", ".join([cfg.rrd, *live_urls] if cfg.rrd else live_urls) or "no sink")
        open_recording(recording_id=recording_id, rrd_path=cfg.rrd or None, live_urls=live_urls,
                       robot=node.bus.robot)
        self.view = RerunLogger()
        self.raw = LogWriter(cfg.mcap_path()) if cfg.mcap_path() else None
        self.keys = {k.expr(node.bus.robot): k for k in KEYS.values() if k.kind == "pub"}
        self.periods_s = view_periods_s(cfg)
        self.last_viewed: dict[str, float] = {}
        self.truths: deque[tuple[float, bytes]] = deque(maxlen=TRUTHS_KEPT)  # (stamp, payload)
        self.map_logged = False
        self.next_batch = 0.0  # time.monotonic() of the next batch
        self.samples: Fifo[tuple[str, bytes, int]] = Fifo(20_000)
        node.session.declare_subscriber("covnav/**", lambda s: self.samples.put(
            (str(s.key_expr), s.payload.to_bytes(), time.time_ns())))

    def step(self, timeout_s: float) -> bool:
        """Handle what arrived, in batches at most every ``batch_period_s`` (wall clock, absolute
        deadlines): one wake-up per batch instead of one per sample."""
        wait_s = self.next_batch - time.monotonic()
        if wait_s > 0:
            time.sleep(min(wait_s, timeout_s))
        self.next_batch = time.monotonic() + self.cfg.batch_period_s
        if not self.map_logged:
            self.map_logged = _try_log_map(self.node, self.view)
        first = self.samples.get(timeout_s)
        if first is None:
            return False
        for expr, payload, wall_ns in [first, *self.samples.drain()]:
            k = self.keys.get(expr)
            if k is not None:
                self._sample(k, expr, payload, wall_ns)
        return True

    def _sample(self, k: Key, expr: str, payload: bytes, wall_ns: int) -> None:
        stamp_s = stamp_of(payload)
        if self.raw is not None:
            self.raw.write(k, expr, payload, wall_ns=wall_ns, stamp_s=stamp_s)
        if k.name == "ground_truth" and stamp_s is not None:
            self.truths.append((stamp_s, payload))
        if k.message not in VIEWED or (stamp_s is not None and not self._due(k, stamp_s)):
            return
        try:
            msg = m.decode(payload, k.message)
        except m.MessageError as exc:
            self.node.drops.reject(k.name, str(exc))
            return
        if self.node.judge(k.name, msg):
            self.last_viewed[k.name] = msg.stamp
            truth = self._truth_at(msg.stamp) if isinstance(msg, TRUTH_PAIRED) else None
            self.view.log(expr, msg, truth=truth)

    def _truth_at(self, stamp_s: float) -> m.GroundTruth | None:
        """The ground truth nearest in stamp, if one is close enough (decoded only here)."""
        if not self.truths:
            return None
        truth_s, payload = min(self.truths, key=lambda t: abs(t[0] - stamp_s))
        if abs(truth_s - stamp_s) > self.cfg.truth_max_dt_s:
            return None
        try:
            return m.decode(payload, m.GroundTruth)
        except m.MessageError as exc:
            self.node.drops.reject("ground_truth", str(exc))
            return None

    def _due(self, k: Key, stamp_s: float) -> bool:
        """Whether the view takes this sample (its key's period has passed, or time went back)."""
        last_s = self.last_viewed.get(k.name)
        return last_s is None or not 0.0 <= stamp_s - last_s < self.periods_s[k.message]

    def close(self) -> None:
        if self.raw is not None:
            self.raw.close()
            log.info("raw log %s: %d lidar revolutions as range images, %d verbatim, "
                     "%d undecodable samples", self.cfg.mcap_path(), self.raw.range_images,
                     self.raw.raw_lidar, self.raw.undecodable)
        close_recording()


def view_periods_s(cfg: RecorderConfig) -> dict[type[m.Message], float]:
    """The view's period per viewed message type [sim s]: a lidar revolution every
    ``view_lidar_period_s``, a planar scan or cloud every ``view_scan_period_s``, the rest every
    ``view_period_s``."""
    special = {m.LidarPoints: cfg.view_lidar_period_s, m.LaserScan: cfg.view_scan_period_s,
               m.Cloud2D: cfg.view_scan_period_s}
    return {cls: special.get(cls, cfg.view_period_s) for cls in VIEWED}


def _spawned_viewer(cfg: RecorderConfig) -> list[str]:
    """The URL of the viewer ``--spawn`` started, or none (an ERROR: the live view is lost, the
    .rrd is still written)."""
    if not cfg.spawn:
        return []
    try:
        proc, url = spawn()
    except ViewerError as exc:
        log.error("no live viewer: %s", exc)
        return []
    log.info("spawned a Rerun viewer (pid %d) at %s", proc.pid, url)
    return [url]


def _try_log_map(node: Node, logger: RerunLogger) -> bool:
    try:
        reply = node.request("map", m.MapRequest(stamp=0.0), timeout_s=0.5)
    except RequestError:
        return False
    if isinstance(reply, m.MapMsg) and reply.image_png:
        logger.log_map(reply)
        return True
    return False
