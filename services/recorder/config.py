"""recorder configuration."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class RecorderConfig:
    rrd: str = field(default="out/recording.rrd", metadata={
        "help": "write the recording to this .rrd file ('' = no file)"})
    spawn: bool = field(default=False, metadata={"help": "spawn a live Rerun viewer"})
    connect_url: str = field(default="", metadata={
        "help": "stream to a running viewer (e.g. rerun+http://127.0.0.1:9876/proxy)"})
    recording_id: str = field(default="covnav", metadata={"help": "shared Rerun recording id"})
    lidar_every: int = field(default=1, metadata={"help": "log every n-th lidar revolution"})
