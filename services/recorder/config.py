"""recorder configuration."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import option


@dataclass(frozen=True)
class RecorderConfig:
    rrd: str = option("out/recording.rrd", "write the recording to this .rrd file ('' = no file)")
    spawn: bool = option(False, "spawn a live Rerun viewer")
    connect_url: str = option("", "stream to a running viewer (e.g. rerun+http://127.0.0.1:9876/proxy)")
    recording_id: str = option("covnav", "shared Rerun recording id")
    lidar_every: int = option(1, "log every n-th lidar revolution")
