"""executive configuration."""

from __future__ import annotations

from dataclasses import dataclass

from common.config import option

EXECUTIONS = ("auto", "waypoints", "continuous")


@dataclass(frozen=True)
class ExecutiveConfig:
    tick_hz: float = option(10.0, "behaviour-tree tick rate [Hz, sim]")
    state_hz: float = option(2.0, "executive state publication rate [Hz, sim]")
    goal_tolerance_m: float = option(0.08, "waypoint position tolerance [m] (0.15: -1.7 coverage "
                                     "points in indoor_square, the robot runs wide of the lanes)")
    pass_through_tolerance_m: float = option(0.12, "tolerance of a waypoint the path runs straight "
                                           "through (no stop needed there) [m]")
    replan_robot_radius_m: float = option(0.52, "robot radius of the replans of a section (what is "
                                          "left is the band along the walls: lanes closer than the "
                                          "in-place turning radius, 0.58 m; the local planner's "
                                          "escapes do the turns); 0 = the robot's circumscribed radius")
    pass_through_turn_rad: float = option(0.35, "heading change below which a waypoint is passed through")
    excursion_tolerance_m: float = option(0.08, "tolerance of wall-reach excursion waypoints [m]")
    wall_lanes: bool = option(True, "after a section's first plan, drive lanes with the robot's "
                              "side 4.5 cm from each straight wall (the band no turning circle "
                              "reaches); only with a local planner that reverses")
    wall_lane_tolerance_m: float = option(0.05, "tolerance of the waypoints on wall lanes [m]")
    wall_lane_join_tolerance_m: float = option(0.25, "tolerance of a wall lane's first waypoint, "
                                               "where the robot joins the lane [m]")
    execution: str = option("auto", "waypoints: send one waypoint and wait for its result "
                            "before the next (the thesis' Pseudocode 1); continuous: send each "
                            "goal with the plan's next waypoints, which the local planner drives "
                            "through without stopping; auto: continuous with a local planner "
                            "that reverses, waypoints with a forward-only one (whose missions "
                            "take as long either way: its replans, not its stops, dominate)")
    window_waypoints: int = option(10, "continuous: waypoints per goal, the goal included (the "
                                   "local planner slows to a stop at the window's end)")
    stop_turn_rad: float = option(0.785, "continuous: a waypoint where the path turns by more than "
                                  "this is a real stop, where the robot turns on the spot; smaller "
                                  "turns are driven through, slowed by the curvature (Nav2 RPP's "
                                  "rotate-to-heading angle)")
    arc_turn_rad: float = option(1.75, "continuous: a corner turning by more than stop_turn_rad "
                                 "and up to this is driven as an arc (common/fillet.py) where the "
                                 "map has room for the footprint along it and the local planner "
                                 "reverses, else it is a stop; 0 = every such corner is a stop "
                                 "(turns on the spot)")
    goal_timeout_s: float = option(60.0, "per-waypoint timeout [sim s]")
    goal_resend_s: float = option(1.0, "re-send the current goal when unanswered this long [sim s]")
    plan_timeout_s: float = option(120.0, "coverage planner query timeout [wall s]")
    max_plans_per_section: int = option(4, "replans of one section before it is given up")
    planner_retries: int = option(2, "planner failures tolerated per section")
    wall_reach: bool = option(False, "ask the planner for wall-reach excursions (needs reversing; "
                            "+0.2-0.4 coverage points in indoor_square, many short reverse moves)")
    smooth_plans: bool = option(True, "ask the planner to smooth its plans: drop the turns that "
                                "do not serve coverage (the wall lanes are never smoothed)")
    virtual_boundary: bool = option(True, "keep the robot inside the area of interest: plan within it "
                                  "and have the local planner treat its edge as a wall (thesis "
                                  "future work); off = the area only says what to cover")
    map_timeout_s: float = option(30.0, "give up waiting for covnav/map after this many wall s")
    checkpoint_path: str = option("out/executive_checkpoint_{robot}.json",
                                  "where the mission checkpoint is written (atomically, at every "
                                  "change of section, plan or state and every "
                                  "checkpoint_interval_s) and resumed from on start; "
                                  "'' = not persisted")
    checkpoint_interval_s: float = option(5.0, "write the checkpoint at least this often while "
                                          "a mission runs [sim s]")
    fresh: bool = option(False, "start idle: do not resume the mission in the checkpoint (the "
                         "next start overwrites it)")

    def __post_init__(self) -> None:
        if min(self.tick_hz, self.state_hz, self.goal_timeout_s, self.goal_resend_s,
               self.plan_timeout_s, self.map_timeout_s, self.checkpoint_interval_s) <= 0:
            raise ValueError("rates and timeouts must be > 0")
        if self.max_plans_per_section < 1:
            raise ValueError(f"max_plans_per_section must be >= 1, got {self.max_plans_per_section}")
        if self.execution not in EXECUTIONS:
            raise ValueError(f"execution must be one of {EXECUTIONS}, got {self.execution!r}")
        if self.window_waypoints < 1:
            raise ValueError(f"window_waypoints must be >= 1, got {self.window_waypoints}")
        if self.planner_retries < 0:
            raise ValueError(f"planner_retries must be >= 0, got {self.planner_retries}")
