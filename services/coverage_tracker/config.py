"""coverage_tracker configuration."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class TrackerConfig:
    progress_hz: float = field(default=2.0, metadata={"help": "progress rate [Hz, sim]"})
    map_hz: float = field(default=1.0, metadata={"help": "covered-mask rate [Hz, sim]"})
    max_jump_m: float = field(default=1.0, metadata={
        "help": "a pose farther than this from the previous one is not swept across"})
    map_timeout_s: float = field(default=30.0, metadata={
        "help": "give up waiting for covnav/map after this many wall seconds"})
    state_path: str = field(default="out/coverage_state_{robot}.npz", metadata={
        "help": "where the covered cells are saved (restored on start); '' = not persisted"})
    save_interval_s: float = field(default=5.0, metadata={
        "help": "save the state at least this often [sim s]; also on exit"})
