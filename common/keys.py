"""Every Zenoh key expression of covnav, with its message type, kind, rate and delivery policy.

``{robot}`` in a template is the robot id (default ``r1``). This table is the wire contract;
``docs/interfaces.md`` is generated from it (``covnav interfaces``).
"""

from __future__ import annotations

from dataclasses import dataclass

from common import messages as m

KIB, MIB = 1024, 1024 * 1024


@dataclass(frozen=True)
class Key:
    name: str
    template: str
    message: type[m.Message]
    kind: str  # pub | queryable
    rate_hz: float  # expected rate (0 = on event)
    reliable: bool  # True: BLOCK congestion control, must not be dropped
    reply: type[m.Message] | None = None  # queryables: the reply type
    doc: str = ""
    max_bytes: int = 256 * KIB  # larger payloads are refused unread (requests and replies alike)

    def expr(self, robot: str) -> str:
        return self.template.format(robot=robot)


_KEYS = (
    Key("clock", "covnav/{robot}/sim/clock", m.Clock, "pub", 50, False, doc="sim time"),
    Key("lidar", "covnav/{robot}/sim/lidar/points", m.LidarPoints, "pub", 10, False,
        doc="3D lidar revolution, sensor frame", max_bytes=8 * MIB),
    Key("odom", "covnav/{robot}/sim/odom", m.Odometry, "pub", 50, False, doc="wheel odometry"),
    Key("ground_truth", "covnav/{robot}/sim/ground_truth", m.GroundTruth, "pub", 50, False,
        doc="true pose + collision count, evaluation only"),
    Key("initial_pose", "covnav/{robot}/sim/initial_pose", m.InitialPose, "pub", 1, False,
        doc="initial-pose hint (the world's start), re-published unchanged with its stamp"),
    Key("true_world", "covnav/{robot}/sim/true_world", m.TrueWorld, "pub", 1, True,
        doc="obstacles the map lacks, where they stand; on change (<= 10 Hz) and at 1 Hz, "
        "evaluation only", max_bytes=1 * MIB),
    Key("obstacles", "covnav/{robot}/sim/obstacles", m.ObstacleRequest, "queryable", 0, True,
        reply=m.Reply, doc="add/remove/list unmapped obstacles, time control, teleport"),
    Key("cmd_vel", "covnav/{robot}/cmd_vel", m.CmdVel, "pub", 20, False, doc="velocity command"),
    Key("scan", "covnav/{robot}/perception/scan", m.LaserScan, "pub", 10, False,
        doc="2D laser scan", max_bytes=1 * MIB),
    Key("cloud2d", "covnav/{robot}/perception/cloud2d", m.Cloud2D, "pub", 10, False,
        doc="2D obstacle cloud, base frame", max_bytes=2 * MIB),
    Key("pose", "covnav/{robot}/localizer/pose", m.PoseEstimate, "pub", 50, False,
        doc="robot pose in the map frame, at the odometry rate"),
    Key("map_from_odom", "covnav/{robot}/localizer/map_from_odom", m.MapFromOdom, "pub", 10, False,
        doc="map -> odom correction of the localizer"),
    Key("localizer_cmd", "covnav/{robot}/localizer/command", m.LocalizerCommand, "queryable", 0,
        True, reply=m.Reply, doc="set_pose / global_localise"),
    Key("map", "covnav/map", m.MapRequest, "queryable", 0, True, reply=m.MapMsg,
        doc="a-priori occupancy map + area of interest", max_bytes=32 * MIB),
    Key("coverage_plan", "covnav/{robot}/planner/coverage", m.CoveragePlanRequest, "queryable", 0,
        True, reply=m.CoveragePlanReply, doc="coverage path planning", max_bytes=32 * MIB),
    Key("goal", "covnav/{robot}/local_planner/goal", m.Goal, "pub", 0, True,
        doc="waypoint goal (re-sent until acknowledged)"),
    Key("nav_path", "covnav/{robot}/navigation/path", m.NavPath, "pub", 0, True,
        doc="a goal's path round what the map lacks, or why there is none (on a goal, a replan)"),
    Key("costmap", "covnav/{robot}/navigation/costmap", m.CostGrid, "pub", 1, False,
        doc="the navigation costmap (map + lidar obstacles, inflated), for viewers"),
    Key("virtual_scan", "covnav/{robot}/local_planner/virtual_scan", m.LaserScan, "pub", 2, False,
        doc="the area's boundary ray-cast as a scan, base frame (what the planner avoids)",
        max_bytes=1 * MIB),
    Key("goal_status", "covnav/{robot}/local_planner/status", m.GoalStatus, "pub", 2, True,
        doc="goal state, re-published while active"),
    Key("progress", "covnav/{robot}/coverage/progress", m.CoverageProgress, "pub", 2, True,
        doc="covered fraction of the region"),
    Key("coverage_map", "covnav/{robot}/coverage/map", m.CoverageMap, "pub", 1, False,
        doc="covered mask", max_bytes=8 * MIB),
    Key("coverage_cmd", "covnav/{robot}/coverage/command", m.CoverageCommand, "queryable", 0, True,
        reply=m.CoverageStatus, doc="reset / uncovered mask", max_bytes=8 * MIB),
    Key("plan", "covnav/{robot}/executive/plan", m.Path, "pub", 0, True,
        doc="the coverage plan being executed", max_bytes=8 * MIB),
    Key("executive_state", "covnav/{robot}/executive/state", m.ExecutiveState, "pub", 2, True,
        doc="mission state and BT snapshot", max_bytes=1 * MIB),
    Key("area", "covnav/{robot}/executive/area", m.AreaOfInterest, "pub", 2, True,
        doc="area of interest of the running mission (virtual boundary)", max_bytes=8 * MIB),
    Key("mission", "covnav/{robot}/executive/mission", m.MissionCommand, "queryable", 0, True,
        reply=m.ExecutiveState, doc="start / pause / resume / cancel / status", max_bytes=8 * MIB),
    Key("query_log", "covnav/{robot}/log/query", m.QueryRecord, "pub", 0, False,
        doc="one record per answered query (request and reply payloads), published by the server",
        max_bytes=64 * MIB),
)

KEYS: dict[str, Key] = {k.name: k for k in _KEYS}
ALIVE_TEMPLATE = "covnav/{robot}/alive/{service}"


def key(name: str) -> Key:
    return KEYS[name]


def by_expr(expr: str, robot: str) -> Key | None:
    """The registered key whose expression (for ``robot``) is ``expr``."""
    for k in _KEYS:
        if k.expr(robot) == expr:
            return k
    return None
