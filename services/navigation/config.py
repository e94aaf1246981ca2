"""navigation service configuration."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import option


@dataclass(frozen=True)
class NavigationConfig:
    update_hz: float = option(10.0, "costmap updates, at most this often (one per cloud) [Hz, sim]")
    costmap_hz: float = option(1.0, "costmap publication rate, for viewers [Hz, sim]")
    max_input_age_s: float = option(0.5, "a cloud or pose older than this does not mark [sim s]")
    replan_min_s: float = option(1.0, "a blocked path is replanned at most this often [sim s]")
    wall_margin_m: float = option(0.10, "hits this close to a mapped wall do not mark: they are "
                                  "the wall, seen through the localisation error [m]")
    goal_clearance_m: float = option(0.40, "a goal with an unmapped obstacle cell this close "
                                     "(the footprint's inscribed radius) is IN_OBSTACLE [m]")
    map_retry_s: float = option(1.0, "ask covnav/map again this often until it answers [sim s]")

    def __post_init__(self) -> None:
        if min(self.update_hz, self.costmap_hz) <= 0 or self.max_input_age_s <= 0:
            raise ValueError("NavigationConfig: update_hz, costmap_hz, max_input_age_s must be > 0")
        if min(self.replan_min_s, self.wall_margin_m, self.goal_clearance_m) < 0:
            raise ValueError("NavigationConfig: replan_min_s, wall_margin_m, goal_clearance_m "
                             "must be >= 0")
