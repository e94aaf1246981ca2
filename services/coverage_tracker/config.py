"""coverage_tracker configuration."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import option


@dataclass(frozen=True)
class TrackerConfig:
    progress_hz: float = option(2.0, "progress rate [Hz, sim]")
    map_hz: float = option(1.0, "covered-mask rate [Hz, sim]")
    max_jump_m: float = option(1.0, "a pose farther than this from the previous one is not swept across")
    map_timeout_s: float = option(30.0, "give up waiting for covnav/map after this many wall seconds")
    state_path: str = option("out/coverage_state_{robot}.npz",
                             "where the covered cells are saved (restored on start); '' = not persisted")
    save_interval_s: float = option(5.0, "save the state at least this often [sim s]; also on exit")
