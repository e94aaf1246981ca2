"""Every message that crosses a service boundary, and the one encode/decode for all of them.

Wire format: a msgpack map ``{"_type": <class name>, "_v": SCHEMA_VERSION, <field>: <value>, ...}``.
numpy arrays travel as ``{"__nd__": [dtype, shape, bytes]}``; nested messages as their own maps.
``stamp`` is always sim seconds (the simulator owns time).

``decode(payload, expected)`` validates everything it returns: type name, schema version, field
presence and types, fixed tuple lengths, array dtypes and shapes, finiteness where a field must be
finite, and that a PNG field holds PNG bytes (the signature; the image itself is decoded where it
is used, by ``common.grid.decode_png``, which raises a typed ``ValueError``). Anything wrong raises
``MessageError`` with a one-line reason; callers drop the payload and count it.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Any, ClassVar, TypeVar

import msgpack
import numpy as np

SCHEMA_VERSION = 1
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class MessageError(ValueError):
    """A payload that does not decode or validate."""


def _array(dtype: str, ndim: int | None = None, cols: int | None = None, finite: bool = True,
           rows: int | None = None):
    """Field metadata: an ndarray of ``dtype``, with optional rank / row and column count /
    finiteness."""
    return field(metadata={"dtype": dtype, "ndim": ndim, "cols": cols, "finite": finite,
                           "rows": rows})


def _nonfinite(default: float) -> Any:
    """Field metadata: a float that may be NaN or inf (NaN usually means "none")."""
    return field(default=default, metadata={"nonfinite": True})


def _at_least(default: float, low: float, *, strict: bool = False) -> Any:
    """Field metadata: a number >= ``low`` (> ``low`` when ``strict``)."""
    return field(default=default, metadata={"low": low, "strict": strict})


def _png(*, required: bool = False) -> Any:
    """Field metadata: bytes of a PNG image; empty means "none" unless ``required``."""
    return field(default=b"", metadata={"png": True, "required": required})


@dataclass(frozen=True, kw_only=True)
class Message:
    """Base: every message has a stamp in sim seconds."""

    stamp: float
    finite_fields: ClassVar[tuple[str, ...]] = ()

    def validate(self) -> None:
        """Per-type semantic checks beyond field types; raise MessageError."""
        for name in ("stamp", *self.finite_fields):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise MessageError(f"{type(self).__name__}.{name} is not finite ({value})")


# --- simulator -----------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Clock(Message):
    real_time_factor: float = 0.0  # measured sim seconds per wall second (0 = unknown)
    paused: bool = False
    epoch: str = ""  # one run of the sim's clock; a new epoch restarting at 0 is a declared reset


@dataclass(frozen=True, kw_only=True)
class LidarPoints(Message):
    """One lidar revolution, points in the sensor frame (x forward, y left, z up)."""

    points: np.ndarray = _array("float32", ndim=2, cols=3)
    ring: np.ndarray = _array("uint16", ndim=1)
    sensor_in_base: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # x, y, z [m], yaw [rad]
    frame: str = "lidar"

    def validate(self) -> None:
        super().validate()
        if self.ring.shape[0] != self.points.shape[0]:
            raise MessageError("LidarPoints.ring length differs from points")


@dataclass(frozen=True, kw_only=True)
class Odometry(Message):
    """Wheel odometry in the odom frame."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    v_mps: float = 0.0
    w_radps: float = 0.0
    finite_fields: ClassVar[tuple[str, ...]] = ("x_m", "y_m", "yaw_rad", "v_mps", "w_radps")


@dataclass(frozen=True, kw_only=True)
class GroundTruth(Message):
    """True base pose in the map frame, for evaluation only."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    collisions: int = 0  # collision onsets since the sim started, with any object (moving too)
    in_contact: bool = False
    # distance from the robot's footprint prism (its 0.80 x 0.84 m rectangle, up to the lidar's
    # height) to the nearest object, and to the nearest object the a-priori map does not show;
    # capped at the sim's clearance range (a value at the cap means "that far or farther")
    clearance_m: float = 0.0
    clearance_unmapped_m: float = 0.0
    finite_fields: ClassVar[tuple[str, ...]] = ("x_m", "y_m", "yaw_rad", "clearance_m",
                                                "clearance_unmapped_m")


class Shape(StrEnum):
    BOX = "box"  # size = x, y, z
    CYLINDER = "cylinder"  # size = radius, height


class ObstacleAction(StrEnum):
    """What an ObstacleRequest asks the sim: unmapped obstacles, sim time, teleport."""

    ADD = "add"
    REMOVE = "remove"
    CLEAR = "clear"
    LIST = "list"
    PAUSE = "pause"
    RESUME = "resume"
    STEP = "step"
    TELEPORT = "teleport"


@dataclass(frozen=True, kw_only=True)
class Prism:
    """One obstacle as the sim models it (a record inside TrueWorld, not a message): a vertical
    box (size = x, y, z) or cylinder (size = radius, height) standing from z_m up."""

    obstacle_id: str = ""  # "" for the world file's own obstacles
    shape: Shape = Shape.BOX
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    size_m: tuple[float, ...] = (0.6, 0.6, 0.6)
    z_m: float = 0.0


@dataclass(frozen=True, kw_only=True)
class TrueWorld(Message):
    """Evaluation only: every obstacle the a-priori map does not show, where it stands now (the
    world file's unmapped or below-the-scan-plane obstacles, and those added at run time by a
    scenario or a request). ``version`` goes up at every change."""

    version: int = 0
    obstacles: list[Prism] = field(default_factory=list)


@dataclass(frozen=True, kw_only=True)
class InitialPose(Message):
    """Initial-pose hint: at ``stamp`` the robot was at (x, y, yaw) in the map frame while its
    odometry read (odom_x, odom_y, odom_yaw). Only a simulator knows this (the world's start);
    a localizer without a belief may start from it: map_from_odom = pose ∘ odom⁻¹."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    odom_x_m: float = 0.0
    odom_y_m: float = 0.0
    odom_yaw_rad: float = 0.0
    source: str = ""  # who knows it, e.g. "sim world start"
    finite_fields: ClassVar[tuple[str, ...]] = ("x_m", "y_m", "yaw_rad", "odom_x_m", "odom_y_m",
                                                "odom_yaw_rad")


@dataclass(frozen=True, kw_only=True)
class ObstacleRequest(Message):
    """Add, remove or list unmapped obstacles (``list``: one line per obstacle in the Reply's
    message). ``shape`` is 'box' (size = x, y, z) or 'cylinder' (r, h)."""

    action: ObstacleAction = ObstacleAction.ADD
    obstacle_id: str = ""
    shape: Shape = Shape.BOX
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    size_m: tuple[float, ...] = (0.6, 0.6, 0.6)
    z_m: float = 0.0  # height of the obstacle's bottom (a table top floats)
    finite_fields: ClassVar[tuple[str, ...]] = ("x_m", "y_m", "yaw_rad", "z_m")


@dataclass(frozen=True, kw_only=True)
class Reply(Message):
    """Generic typed outcome of a request: ``code`` is OK or an error name."""

    code: str = "OK"
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.code == "OK"


# --- map -----------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class MapRequest(Message):
    pass


@dataclass(frozen=True, kw_only=True)
class MapMsg(Message):
    """The a-priori occupancy map (map_saver values) and the area of interest, as PNG bytes;
    or, with ``error`` set, no map: the request was refused and ``error`` says why."""

    name: str = ""
    error: str = ""
    image_png: bytes = _png()
    region_png: bytes = _png()  # 255 = inside the area of interest; same grid
    resolution_m: float = _at_least(0.05, 0.0, strict=True)
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0
    max_speed_mps: float = _at_least(1.0, 0.0, strict=True)  # the place's speed limit
    finite_fields: ClassVar[tuple[str, ...]] = ("resolution_m", "origin_x_m", "origin_y_m",
                                                "max_speed_mps")

    def validate(self) -> None:
        super().validate()
        if self.resolution_m <= 0:
            raise MessageError("MapMsg.resolution_m must be positive")


# --- perception / localization -------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class LaserScan(Message):
    """Planar scan in the base frame: ranges[i] at angle_min + i·angle_increment; inf = no return."""

    ranges: np.ndarray = _array("float32", ndim=1, finite=False)
    angle_min_rad: float = -math.pi
    angle_increment_rad: float = _at_least(2 * math.pi / 720, 0.0, strict=True)
    range_max_m: float = _at_least(5.0, 0.0, strict=True)
    valid: bool = True
    finite_fields: ClassVar[tuple[str, ...]] = ("angle_min_rad", "angle_increment_rad", "range_max_m")

    def validate(self) -> None:
        super().validate()
        if np.isnan(self.ranges).any():
            raise MessageError("LaserScan.ranges contains NaN")

    def points(self) -> np.ndarray:
        """(K, 2) float32 points of the finite returns, base frame."""
        angles = self.angle_min_rad + self.angle_increment_rad * np.arange(self.ranges.size)
        ok = np.isfinite(self.ranges)
        r = self.ranges[ok]
        return np.stack([r * np.cos(angles[ok]), r * np.sin(angles[ok])], axis=1).astype(np.float32)


@dataclass(frozen=True, kw_only=True)
class Cloud2D(Message):
    """Planar obstacle points in the base frame, voxel-downsampled."""

    points: np.ndarray = _array("float32", ndim=2, cols=2)
    valid: bool = True


@dataclass(frozen=True, kw_only=True)
class PoseEstimate(Message):
    """Robot base pose in the map frame with its covariance over (x, y, yaw)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    covariance: np.ndarray = _array("float64", ndim=2, rows=3, cols=3)
    source: str = ""  # which localizer published it
    valid: bool = True
    finite_fields: ClassVar[tuple[str, ...]] = ("x_m", "y_m", "yaw_rad")


@dataclass(frozen=True, kw_only=True)
class MapFromOdom(Message):
    """The localizer's correction: robot_in_map = map_from_odom ∘ robot_in_odom (x, y, yaw)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    source: str = ""
    finite_fields: ClassVar[tuple[str, ...]] = ("x_m", "y_m", "yaw_rad")


class LocalizerAction(StrEnum):
    SET_POSE = "set_pose"
    GLOBAL_LOCALISE = "global_localise"


@dataclass(frozen=True, kw_only=True)
class LocalizerCommand(Message):
    """``set_pose``: re-initialise at (x, y, yaw) with ``covariance`` (3×3, map frame);
    ``global_localise``: spread the belief over the whole free space (kidnap recovery)."""

    action: LocalizerAction = LocalizerAction.SET_POSE
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    covariance: np.ndarray = _array("float64", ndim=2, rows=3, cols=3)
    finite_fields: ClassVar[tuple[str, ...]] = ("x_m", "y_m", "yaw_rad")


# --- planning ------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class CoveragePlanRequest(Message):
    """Plan a coverage path. Masks are PNG bytes on the map grid (255 = true)."""

    free_png: bytes = _png()  # traversable free space of the a-priori map
    target_png: bytes = _png()  # cells still to cover (empty: all free cells)
    resolution_m: float = _at_least(0.05, 0.0, strict=True)
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0
    robot_radius_m: float = _at_least(0.58, 0.0)
    coverage_radius_m: float = _at_least(0.40, 0.0, strict=True)
    # a rectangle along x; 0 = unknown (no wall-reach excursions)
    footprint_length_m: float = _at_least(0.0, 0.0)
    footprint_width_m: float = _at_least(0.0, 0.0)
    start_x_m: float = 0.0
    start_y_m: float = 0.0
    start_yaw_rad: float = 0.0
    algorithm: str = "boustrophedon"
    params: dict[str, float] = field(default_factory=dict)
    smooth: bool = True  # drop the plan's turns that do not serve coverage (not for wall_lanes)
    finite_fields: ClassVar[tuple[str, ...]] = (
        "resolution_m", "origin_x_m", "origin_y_m", "robot_radius_m", "coverage_radius_m",
        "footprint_length_m", "footprint_width_m", "start_x_m", "start_y_m", "start_yaw_rad",
    )


class PlanCode(StrEnum):
    """The outcome of a coverage-plan request (``CoveragePlanReply.code``)."""

    OK = "OK"
    INVALID_REQUEST = "INVALID_REQUEST"  # the request does not make sense
    TOO_LARGE = "TOO_LARGE"  # more cells than the planner's budget allows, refused before work
    UNKNOWN_ALGORITHM = "UNKNOWN_ALGORITHM"
    NO_COVERABLE_AREA = "NO_COVERABLE_AREA"
    START_UNREACHABLE = "START_UNREACHABLE"
    UNREACHABLE = "UNREACHABLE"  # the requester heard no reply (set by the requester)
    TIMEOUT = "TIMEOUT"  # out of CPU time budget
    PREEMPTED = "PREEMPTED"  # a newer request came while this one was planned
    PLANNING_FAILED = "PLANNING_FAILED"  # the planner itself failed


@dataclass(frozen=True, kw_only=True)
class CoveragePlanReply(Message):
    """Ordered poses (x, y, yaw) in the map frame, or an error code with a message."""

    code: PlanCode = PlanCode.OK
    message: str = ""
    poses: np.ndarray = _array("float64", ndim=2, cols=3)
    stats: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.code == PlanCode.OK


@dataclass(frozen=True, kw_only=True)
class Path(Message):
    """A plan as published for viewers: poses (x, y, yaw), map frame."""

    poses: np.ndarray = _array("float64", ndim=2, cols=3)
    label: str = ""


# --- local planner -------------------------------------------------------------------------------


class GoalState(StrEnum):
    ACTIVE = "active"
    SUCCEEDED = "succeeded"
    ABORTED = "aborted"
    TIMED_OUT = "timed_out"
    CANCELED = "canceled"


@dataclass(frozen=True, kw_only=True)
class AheadWaypoint:
    """One waypoint of the plan after a goal (a record inside Goal, not a message): continuous
    execution streams the next few so that the local planner drives through the goal without
    stopping. Position only; the local planner reports it by ``goal_id`` when it passes it."""

    goal_id: str = ""
    x_m: float = 0.0
    y_m: float = 0.0
    tolerance_m: float = _at_least(0.15, 0.0)
    stop: bool = False  # a real stop (the path turns sharply or ends there); else driven through


@dataclass(frozen=True, kw_only=True)
class Goal(Message):
    """Drive to a pose. ``yaw_tolerance_rad`` < 0 means: position only.

    ``ahead`` (continuous execution; empty: goal by goal) lists the plan's next waypoints in
    order. The goal is then a point of a path: it counts as reached when the robot passes within
    ``tolerance_m`` or crosses its normal line close to it (unless ``pass_through`` is False: a
    real stop), and the robot drives on along ``ahead`` without waiting for the next goal,
    reporting each ahead waypoint it passes under that waypoint's id."""

    goal_id: str = ""
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    tolerance_m: float = _at_least(0.15, 0.0)
    yaw_tolerance_rad: float = -1.0
    timeout_s: float = _at_least(60.0, 0.0, strict=True)
    prev_x_m: float = _nonfinite(math.nan)  # previous waypoint, for segment alignment (NaN: none)
    prev_y_m: float = _nonfinite(math.nan)
    reverse: bool = False  # drive there backwards, heading yaw_rad (a wall-reach excursion)
    pass_through: bool = False  # the path runs straight on through it: cross it at speed
    straight: bool = False  # a wall lane: track the line from prev, no room to steer around
    ahead: list[AheadWaypoint] = field(default_factory=list)  # continuous execution (see above)
    cancel: bool = False
    finite_fields: ClassVar[tuple[str, ...]] = (
        "x_m", "y_m", "yaw_rad", "tolerance_m", "yaw_tolerance_rad", "timeout_s",
    )

    def validate(self) -> None:
        super().validate()
        for i, point in enumerate(self.ahead):
            if not all(math.isfinite(v) for v in (point.x_m, point.y_m, point.tolerance_m)):
                raise MessageError(f"Goal.ahead[{i}] is not finite")


class GoalFailure(StrEnum):
    """Why a goal ended without being reached (``GoalStatus.failure``); NONE while it has not."""

    NONE = "none"
    TIMED_OUT = "timed_out"  # not reached within the goal's timeout
    NO_PROGRESS = "no_progress"  # stuck after every recovery behaviour
    OUTSIDE_AREA = "outside_area"  # refused: outside the area of interest
    INVALID_INPUT = "invalid_input"  # the planner could not use its inputs
    PREEMPTED = "preempted"  # replaced by a newer goal
    CANCELED = "canceled"  # canceled on request
    IN_OBSTACLE = "in_obstacle"  # the goal lies where the costmap sees an unmapped obstacle
    UNREACHABLE = "unreachable"  # unmapped obstacles cut every path to the goal
    ABORTED = "aborted"  # aborted for a reason the planner did not classify


class PlanStatus(StrEnum):
    """Outcome of a global plan (``services.navigation.global_planner``)."""

    OK = "ok"  # a path from the start to the goal
    BLOCKED = "blocked"  # the goal cell is an obstacle, or so close to one the robot cannot be there
    START_BLOCKED = "start_blocked"  # the start cell itself is an obstacle (Nav2's START_OCCUPIED)
    UNREACHABLE = "unreachable"  # no path joins the start to the goal
    OFF_MAP = "off_map"  # the start or the goal lies outside the map


@dataclass(frozen=True, kw_only=True)
class NavPath(Message):
    """The navigation service's answer for one goal (``goal_id``): a path round what the map
    lacks (``status`` OK; ``path_xy_m`` from the robot to the goal, map frame), or why the goal
    cannot be driven to (BLOCKED: it lies in an unmapped obstacle; UNREACHABLE: unmapped
    obstacles cut it off). ``revision`` counts the plans of that goal (a replan is higher)."""

    goal_id: str = ""
    status: PlanStatus = PlanStatus.OK
    path_xy_m: np.ndarray = _array("float64", ndim=2, cols=2)
    revision: int = 0
    detail: str = ""  # for people


@dataclass(frozen=True, kw_only=True)
class CostGrid(Message):
    """The navigation costmap, for viewers: uint8 costs as a PNG on the map's grid (Nav2 values:
    0 free, 1..252 inflated, 253 inscribed, 254 lethal, 255 unknown)."""

    costs_png: bytes = _png(required=True)
    resolution_m: float = _at_least(0.05, 0.0, strict=True)
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0
    finite_fields: ClassVar[tuple[str, ...]] = ("resolution_m", "origin_x_m", "origin_y_m")


@dataclass(frozen=True, kw_only=True)
class GoalStatus(Message):
    goal_id: str = ""
    state: GoalState = GoalState.ACTIVE
    reason: str = ""  # free text for people; ``failure`` is the code
    failure: GoalFailure = GoalFailure.NONE
    planner: str = ""
    reverses: bool = True  # the answering planner drives backwards (False: forward only)

    @property
    def failure_reason(self) -> GoalFailure:
        """Why a goal in a failed state failed: ``failure``, or from the state where a planner
        left it NONE; NONE for a goal that is active or succeeded."""
        if self.state in (GoalState.ACTIVE.value, GoalState.SUCCEEDED.value):
            return GoalFailure.NONE
        if self.failure is not GoalFailure.NONE:
            return self.failure
        if self.state == GoalState.TIMED_OUT.value:
            return GoalFailure.TIMED_OUT
        if self.state == GoalState.CANCELED.value:
            return GoalFailure.CANCELED
        return GoalFailure.ABORTED


@dataclass(frozen=True, kw_only=True)
class CmdVel(Message):
    v_mps: float = 0.0
    w_radps: float = 0.0
    finite_fields: ClassVar[tuple[str, ...]] = ("v_mps", "w_radps")


# --- coverage ------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class CoverageProgress(Message):
    """Covered share of the area of interest, by the localizer's pose (belief) and ground truth."""

    fraction: float = 0.0
    covered_m2: float = 0.0
    region_m2: float = 0.0
    gt_fraction: float = _nonfinite(math.nan)
    mission_id: str = ""


@dataclass(frozen=True, kw_only=True)
class CoverageMap(Message):
    """Covered cells (PNG, 255 = covered) on the map grid, by the localizer's pose."""

    covered_png: bytes = _png(required=True)
    mission_id: str = ""


class CoverageAction(StrEnum):
    """What a ``CoverageCommand`` asks the tracker."""

    RESET = "reset"  # a new mission, its region in region_png (empty: the map's area of interest)
    STATUS = "status"  # the covered mask
    UNCOVERED = "uncovered"  # the still uncovered free cells of the section in region_png


class CoverageCode(StrEnum):
    """The outcome of a ``CoverageCommand`` (``CoverageStatus.code``)."""

    OK = "OK"
    INVALID_REQUEST = "INVALID_REQUEST"


@dataclass(frozen=True, kw_only=True)
class CoverageCommand(Message):
    """Reset the tracker for a new mission (region = PNG mask on the map grid) or query its state.

    ``keep_covered`` (reset only): take the new mission id and region but keep the cells covered
    so far (a mission started with ``--resume`` goes on from what the tracker restored)."""

    action: CoverageAction = CoverageAction.STATUS
    mission_id: str = ""
    region_png: bytes = _png()
    keep_covered: bool = False


@dataclass(frozen=True, kw_only=True)
class CoverageStatus(Message):
    code: CoverageCode = CoverageCode.OK
    message: str = ""
    mission_id: str = ""
    covered_png: bytes = _png()
    fraction: float = 0.0


# --- executive -----------------------------------------------------------------------------------


class MissionAction(StrEnum):
    """What a ``MissionCommand`` asks the executive."""

    START = "start"
    PAUSE = "pause"
    RESUME = "resume"
    CANCEL = "cancel"
    STATUS = "status"


@dataclass(frozen=True, kw_only=True)
class MissionCommand(Message):
    """start | pause | resume | cancel | status. Region PNG empty = the map's area of interest.

    Start only: ``execution`` waypoints | continuous ("" = the executive's configured one);
    ``keep_coverage``: the tracker keeps what it has covered (no wipe), so the mission plans
    only what is still uncovered."""

    command: MissionAction = MissionAction.STATUS
    mission_id: str = ""
    algorithm: str = "boustrophedon"
    sections: int = _at_least(1, 1)
    region_png: bytes = _png()
    params: dict[str, float] = field(default_factory=dict)
    max_speed_mps: float = _at_least(0.0, 0.0)  # the mission's speed limit; 0 = the map's
    execution: str = ""
    keep_coverage: bool = False


@dataclass(frozen=True, kw_only=True)
class AreaOfInterest(Message):
    """The running mission's area of interest (PNG mask, 255 = inside) on the grid it gives.

    ``virtual_boundary``: the robot must stay inside it (the local planner treats its edge as a
    wall); False = the area only says what to cover. ``max_speed_mps``: the mission's speed
    limit there (the mission's, else the map's); the local planner drives no faster.
    """

    mission_id: str = ""
    region_png: bytes = _png(required=True)
    resolution_m: float = _at_least(0.05, 0.0, strict=True)
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0
    virtual_boundary: bool = True
    max_speed_mps: float = _at_least(1.0, 0.0, strict=True)
    finite_fields: ClassVar[tuple[str, ...]] = ("resolution_m", "origin_x_m", "origin_y_m",
                                                "max_speed_mps")

    def validate(self) -> None:
        super().validate()
        if self.resolution_m <= 0:
            raise MessageError(f"AreaOfInterest.resolution_m must be > 0 ({self.resolution_m})")


class MissionState(StrEnum):
    """A mission's state. SUCCEEDED: every section covered as far as the planner can tell;
    INCOMPLETE: the tree finished but gave up at least one section (``sections_given_up``);
    FAILED: nothing could be planned, or the tree failed."""

    IDLE = "idle"
    RUNNING = "running"
    PAUSED = "paused"
    SUCCEEDED = "succeeded"
    INCOMPLETE = "incomplete"
    FAILED = "failed"
    CANCELED = "canceled"

    @property
    def finished(self) -> bool:
        return self in (MissionState.SUCCEEDED, MissionState.INCOMPLETE, MissionState.FAILED,
                        MissionState.CANCELED)


class SectionGiveUp(StrEnum):
    """Why the executive moved on from a section it had not finished."""

    PLAN_CAP = "plan_cap"  # still uncovered after max_plans_per_section plans
    PLANNER_FAILED = "planner_failed"  # the planner failed more often than planner_retries


@dataclass(frozen=True, kw_only=True)
class GivenUpSection:
    """One section the executive gave up (a record inside ExecutiveState, not a message)."""

    section: int = 0  # index, 0-based
    reason: SectionGiveUp = SectionGiveUp.PLAN_CAP
    plans: int = 0  # plans the section got
    detail: str = ""  # for people, e.g. the planner's last code and message


@dataclass(frozen=True, kw_only=True)
class ExecutiveState(Message):
    mission_id: str = ""
    mission_state: MissionState = MissionState.IDLE
    message: str = ""
    section: int = 0
    sections_total: int = 0
    plans: int = 0
    waypoint_index: int = 0
    waypoints_total: int = 0
    waypoints_reached: int = 0
    waypoints_failed: int = 0
    waypoints_failed_by_reason: dict[GoalFailure, int] = field(default_factory=dict)
    sections_given_up: list[GivenUpSection] = field(default_factory=list)
    tree: list[list[Any]] = field(default_factory=list)  # [name, status, depth] per behaviour
    services_down: list[str] = field(default_factory=list)  # seen alive, now without a token


# --- logging -------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class QueryRecord(Message):
    """One answered query, as its server saw it (``common.bus.Queryable.poll`` publishes one per
    reply): the request and the reply payloads verbatim, as they crossed the bus. ``stamp`` is
    the server's latest sim clock where it judges time, else the reply's stamp."""

    service: str = ""  # the answering service
    key: str = ""  # registry name of the queryable key, e.g. "map"
    request: bytes = b""  # the query's payload (msgpack of key.message; b"" = none)
    reply: bytes = b""  # the reply's payload (msgpack of key.reply)


# --- generic encode / decode ---------------------------------------------------------------------

M = TypeVar("M", bound=Message)


def encode(msg: Message) -> bytes:
    body: dict[str, Any] = {"_type": type(msg).__name__, "_v": SCHEMA_VERSION}
    for f in dataclasses.fields(msg):
        body[f.name] = _pack_value(getattr(msg, f.name))
    return msgpack.packb(body, use_bin_type=True)


def decode(payload: bytes, expected: type[M]) -> M:
    """Decode and validate one message of type ``expected``; raise MessageError otherwise."""
    try:
        body = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated exception types
        raise MessageError(f"not msgpack: {exc}") from exc
    if not isinstance(body, dict):
        raise MessageError("payload is not a map")
    if body.get("_type") != expected.__name__:
        raise MessageError(f"expected {expected.__name__}, got {body.get('_type')!r}")
    if body.get("_v") != SCHEMA_VERSION:
        raise MessageError(f"schema version {body.get('_v')!r}, this build speaks {SCHEMA_VERSION}")
    kwargs = {}
    hints = _hints(expected)
    unknown = set(body) - _field_names(expected) - {"_type", "_v"}
    if unknown:
        raise MessageError(f"{expected.__name__}: unknown fields {sorted(map(str, unknown))}")
    for f in dataclasses.fields(expected):
        if f.name not in body:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise MessageError(f"{expected.__name__}.{f.name} is missing")
            if f.metadata.get("dtype") or f.metadata.get("required"):
                raise MessageError(f"{expected.__name__}.{f.name} is missing")
            continue
        kwargs[f.name] = _coerce(body[f.name], hints[f.name], f, f"{expected.__name__}.{f.name}")
    msg = expected(**kwargs)
    msg.validate()
    return msg


_HINTS: dict[type, dict[str, Any]] = {}  # get_type_hints re-evaluates every annotation: cached
_FIELDS: dict[type, frozenset[str]] = {}


def _field_names(cls: type) -> frozenset[str]:
    names = _FIELDS.get(cls)
    if names is None:
        names = _FIELDS[cls] = frozenset(f.name for f in dataclasses.fields(cls))
    return names


def _hints(cls: type) -> dict[str, Any]:
    hints = _HINTS.get(cls)
    if hints is None:
        hints = _HINTS[cls] = typing.get_type_hints(cls)
    return hints


def _pack_value(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        arr = np.ascontiguousarray(value)
        return {"__nd__": [arr.dtype.str, list(arr.shape), arr.tobytes()]}
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, (list, tuple)):
        return [_pack_value(v) for v in value]
    if isinstance(value, dict):
        return {_pack_value(k): _pack_value(v) for k, v in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _pack_value(getattr(value, f.name)) for f in dataclasses.fields(value)}
    return value


def _coerce(value: Any, hint: Any, f: dataclasses.Field, where: str) -> Any:
    """One field's value, checked against its type and its metadata (array, PNG, range)."""
    if f.metadata.get("dtype"):
        return _unpack_array(value, f.metadata, where)
    if f.metadata.get("png"):
        return _png_bytes(value, required=f.metadata["required"], where=where)
    coerced = _coerce_value(value, hint, where, finite=not f.metadata.get("nonfinite", False))
    if "low" in f.metadata:
        low, strict = f.metadata["low"], f.metadata["strict"]
        if coerced < low or (strict and coerced == low):
            raise MessageError(f"{where} must be {'>' if strict else '>='} {low:g}, got {coerced}")
    return coerced


INT64 = 2**63
EXACT_FLOAT_INT = 2**53  # an integer beyond this is no exact float: no sender means it


def _coerce_value(value: Any, hint: Any, where: str, *, finite: bool = True) -> Any:
    """``value`` as the type ``hint`` names, element by element for lists and maps."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if isinstance(hint, type) and issubclass(hint, Enum):
        try:
            return hint(value)
        except ValueError:
            raise MessageError(f"{where} must be one of {[e.value for e in hint]}, "
                               f"got {value!r}") from None
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _coerce_record(value, hint, where)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MessageError(f"{where} must be a number")
        if isinstance(value, int) and abs(value) > EXACT_FLOAT_INT:
            raise MessageError(f"{where}: integer {value} is out of range for a float field")
        if finite and not math.isfinite(value):
            raise MessageError(f"{where} is not finite ({value})")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageError(f"{where} must be an integer")
        if not -INT64 <= value < INT64:
            raise MessageError(f"{where}: {value} is out of the int64 range")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise MessageError(f"{where} must be a boolean")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise MessageError(f"{where} must be a string")
        return value
    if hint is bytes:
        if not isinstance(value, (bytes, bytearray)):
            raise MessageError(f"{where} must be bytes")
        return bytes(value)
    if origin is tuple:
        return _tuple(value, typing.get_args(hint), where)
    if origin is dict:
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            raise MessageError(f"{where} must be a map with string keys")
        key_hint, value_hint = args or (str, Any)
        return {_coerce_value(k, key_hint, f"{where} key"): _coerce_value(v, value_hint,
                                                                          f"{where}[{k!r}]")
                for k, v in value.items()}
    if origin is list:
        if not isinstance(value, list):
            raise MessageError(f"{where} must be a list")
        item_hint = args[0] if args else Any
        return [_coerce_value(v, item_hint, f"{where}[{i}]") for i, v in enumerate(value)]
    raise MessageError(f"{where}: unsupported field type {hint}")


def _coerce_record(value: Any, cls: type, where: str) -> Any:
    """A record (a frozen dataclass inside a message) from its map; absent fields take defaults."""
    if not isinstance(value, dict):
        raise MessageError(f"{where} must be a map ({cls.__name__})")
    hints = _hints(cls)
    unknown = set(value) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise MessageError(f"{where}: unknown fields {sorted(unknown)} for {cls.__name__}")
    return cls(**{f.name: _coerce(value[f.name], hints[f.name], f, f"{where}.{f.name}")
                  for f in dataclasses.fields(cls) if f.name in value})


def _tuple(value: Any, args: tuple[Any, ...], where: str) -> tuple[Any, ...]:
    """``tuple[X, ...]``: any length; ``tuple[X, Y, Z]``: exactly that many. Elements are
    finite numbers (the only tuples messages have)."""
    if not isinstance(value, (list, tuple)):
        raise MessageError(f"{where} must be a list")
    variable = len(args) == 2 and args[1] is Ellipsis
    if not variable and len(value) != len(args):
        raise MessageError(f"{where} must have {len(args)} elements, got {len(value)}")
    hints = args[:1] * len(value) if variable else args
    items = []
    for i, (v, hint) in enumerate(zip(value, hints, strict=True)):
        if hint is not float:
            raise MessageError(f"{where}: unsupported tuple element type {hint}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise MessageError(f"{where}[{i}] must be a finite number")
        items.append(float(v))
    return tuple(items)


def _png_bytes(value: Any, *, required: bool, where: str) -> bytes:
    if not isinstance(value, (bytes, bytearray)):
        raise MessageError(f"{where} must be bytes")
    if not value:
        if required:
            raise MessageError(f"{where} is empty (a PNG image is required)")
        return b""
    if not value.startswith(PNG_SIGNATURE):
        raise MessageError(f"{where} is not a PNG image (signature {bytes(value[:8])!r})")
    return bytes(value)


def _unpack_array(value: Any, meta: typing.Mapping[str, Any], where: str) -> np.ndarray:
    if not (isinstance(value, dict) and isinstance(value.get("__nd__"), list) and len(value["__nd__"]) == 3):
        raise MessageError(f"{where} must be an array")
    dtype_str, shape, data = value["__nd__"]
    try:
        dtype = np.dtype(dtype_str)
        shape = tuple(int(s) for s in shape)
        arr = np.frombuffer(data, dtype=dtype).reshape(shape)
    except (TypeError, ValueError) as exc:
        raise MessageError(f"{where}: bad array ({exc})") from exc
    if dtype != np.dtype(meta["dtype"]):
        raise MessageError(f"{where} must be {meta['dtype']}, got {dtype}")
    if meta["ndim"] is not None and arr.ndim != meta["ndim"]:
        raise MessageError(f"{where} must have {meta['ndim']} dimensions, got shape {arr.shape}")
    if meta["cols"] is not None and arr.shape[-1] != meta["cols"]:
        raise MessageError(f"{where} must have {meta['cols']} columns, got shape {arr.shape}")
    if meta["rows"] is not None and arr.shape[0] != meta["rows"]:
        raise MessageError(f"{where} must have {meta['rows']} rows, got shape {arr.shape}")
    if meta["finite"] and arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise MessageError(f"{where} contains NaN or inf")
    return arr


def all_message_types() -> list[type[Message]]:
    """Every concrete message class, for tests and the recorder."""
    found: list[type[Message]] = []
    stack = list(Message.__subclasses__())
    while stack:
        cls = stack.pop()
        found.append(cls)
        stack.extend(cls.__subclasses__())
    return sorted(found, key=lambda c: c.__name__)
