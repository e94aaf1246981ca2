"""perception service configuration: the pipeline's parameters plus input staleness."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import option
from services.perception.pipeline import PerceptionConfig


@dataclass(frozen=True)
class PerceptionServiceConfig(PerceptionConfig):
    max_input_age_s: float = option(0.35, "a lidar revolution older than this (vs the sim clock) "
                                    "is stale: the output is marked invalid [s, sim]")
