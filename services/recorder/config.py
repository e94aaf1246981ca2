"""recorder configuration."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from common.config import option


@dataclass(frozen=True)
class RecorderConfig:
    rrd: str = option("out/recording.rrd", "write the recording to this .rrd file ('' = no file)")
    mcap: str = option("", "write the lossless raw log to this .mcap file ('' = the .rrd's path "
                       "with .mcap; no raw log without an .rrd)")
    raw_log: bool = option(True, "write the lossless raw log (MCAP) at all")
    spawn: bool = option(False, "spawn a live Rerun viewer (needs a screen), beside the .rrd")
    connect_url: str = option("", "stream to a running viewer too, beside the .rrd (e.g. "
                              "rerun+http://127.0.0.1:9876/relay, what 'covnav view' listens on)")
    recording_id: str = option("", "Rerun recording id, one per mission ('' = a new random one)")
    truth_max_dt_s: float = option(0.05, "Rerun view: poses (their localisation error) and scans "
                                   "(placed in the map frame) are paired with the ground truth "
                                   "nearest in stamp, at most this far [s]")
    view_period_s: float = option(0.5, "Rerun view: at most one sample per key this often [sim s] "
                                 "(the raw log keeps every one)")
    view_scan_period_s: float = option(1.0, "Rerun view: one planar scan or cloud per key this "
                                       "often [sim s]")
    view_lidar_period_s: float = option(2.0, "Rerun view: one lidar revolution this often [sim s]")
    batch_period_s: float = option(0.05, "handle the samples received in batches this often "
                                   "[wall s] (one wake-up per batch, not per sample)")

    def mcap_path(self) -> str:
        """Where the raw log goes ('' = none)."""
        if not self.raw_log:
            return ""
        if self.mcap:
            return self.mcap
        return str(Path(self.rrd).with_suffix(".mcap")) if self.rrd else ""
