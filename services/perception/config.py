"""perception service configuration: the pipeline's parameters plus input staleness."""

from __future__ import annotations

from dataclasses import dataclass

from services.perception.pipeline import PerceptionConfig


@dataclass(frozen=True)
class PerceptionServiceConfig(PerceptionConfig):
    max_input_age_s: float = 0.35  # lidar older than this (sim s, vs the clock) is stale
