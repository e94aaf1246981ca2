"""recorder: subscribes to every covnav stream and logs it to Rerun (.rrd file or live viewer).

Reads: covnav/** (every key of the registry; unknown keys are ignored), covnav/map (query, once)
Writes: the Rerun recording; nothing on the bus. Entity paths mirror the keys; time = sim stamps.
Time sanity as in every service (``Node.judge``): clock samples that jump without a declared reset,
and messages stamped ahead of the sim clock, are dropped and counted, not logged to the timeline.
Not on ``common.runner``: a generic logger of every key, not a core with a fixed spec.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from common import messages as m
from common.bus import Fifo, Node, RequestError
from common.keys import by_expr
from common.rerun_adapter import RerunLogger, close_recording, open_recording
from common.service import run
from services.recorder.config import RecorderConfig

log = logging.getLogger("covnav.recorder")


def make_loop(node: Node, cfg: RecorderConfig):
    if cfg.rrd:
        Path(cfg.rrd).parent.mkdir(parents=True, exist_ok=True)
    open_recording(application_id="covnav", recording_id=cfg.recording_id, rrd_path=cfg.rrd or None,
                   spawn=cfg.spawn, connect_url=cfg.connect_url or None)
    logger = RerunLogger()
    samples: Fifo[tuple[str, bytes]] = Fifo(20_000)
    node.session.declare_subscriber(
        "covnav/**", lambda s: samples.put((str(s.key_expr), s.payload.to_bytes())))
    state = {"map_logged": False, "lidar_seen": 0}

    def step(timeout_s: float) -> bool:
        if not state["map_logged"]:
            state["map_logged"] = _try_log_map(node, logger)
        first = samples.get(timeout_s)
        if first is None:
            return False
        for expr, payload in [first, *samples.drain()]:
            k = by_expr(expr, node.bus.robot)
            if k is None or k.kind != "pub":
                continue
            if k.name == "lidar":
                state["lidar_seen"] += 1
                if state["lidar_seen"] % cfg.lidar_every:
                    continue
            try:
                msg = m.decode(payload, k.message)
            except m.MessageError as exc:
                node.drops.reject(k.name, str(exc))
                continue
            if node.judge(k.name, msg):
                logger.log(expr, msg)
        return True

    return step


def _try_log_map(node: Node, logger: RerunLogger) -> bool:
    try:
        reply = node.request("map", m.MapRequest(stamp=0.0), timeout_s=0.5)
    except RequestError:
        return False
    if isinstance(reply, m.MapMsg) and reply.image_png:
        logger.log_map(reply)
        return True
    return False


def main(argv: list[str] | None = None) -> int:
    try:
        return run("recorder", RecorderConfig, make_loop, argv, description=__doc__ or "")
    finally:
        close_recording()


if __name__ == "__main__":
    sys.exit(main())
