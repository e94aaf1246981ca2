"""recorder: subscribes to every covnav stream; writes every sample verbatim to a lossless MCAP
log (common/mcaplog.py) and a decimated view of it to Rerun: the .rrd file and a live viewer at
once (``--spawn``, ``--connect-url``), one recording id per mission, a blueprint sent first.

Reads: covnav/** (every key of the registry, answered queries included as ``query_log``
records; unknown keys are ignored), covnav/map (query, once, for the Rerun view)
Writes: the raw log and the Rerun recording; nothing on the bus. Entity paths mirror the keys;
time = sim stamps. The view shows each key at most every ``view_period_s``, planar scans and
clouds every ``view_scan_period_s`` and the lidar every ``view_lidar_period_s`` sim seconds
(only those samples are decoded, and only of the types the view shows); the raw log keeps every
sample, stamped by wall receive time and sim time. Each viewed pose and scan is paired with the
ground truth nearest in stamp: the localisation error, and the scan placed in the map frame.
Time sanity as in every service (``Node.judge``), on the samples the view takes: clock samples
that jump without a declared reset, and messages stamped ahead of the sim clock, are dropped from
the view and counted (the raw log still holds them: it records what was on the bus).
Not on ``common.runner``: a generic logger of every key, not a core with a fixed spec.
"""

from __future__ import annotations

import sys

from common.bus import Node
from common.service import run
from services.recorder.config import RecorderConfig
from services.recorder.recorder import Recorder


def make_loop(node: Node, cfg: RecorderConfig):
    """The recorder; ``run`` steps it and calls its ``close`` on the way out."""
    return Recorder(node, cfg)


def main(argv: list[str] | None = None) -> int:
    return run("recorder", RecorderConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
