"""The one place covnav messages become Rerun data: entity paths mirror the keys, time comes from
message stamps (timeline ``sim_time``), static data (the map, the frames) is logged once, and a
blueprint lays the views out.

Frames: world-frame data (poses, plans, clouds moved by the robot's pose) is logged in metres
under ``world/...``; images (map, area, covered mask, costmap) under ``map/...``, each with a
transform from its pixels to the map frame in metres (from the grid that comes with it), so the
map view shows the robot on its map. Rerun's 2D views draw y downward: ``world`` and ``map`` each
carry one static transform that flips y, so the map frame is drawn y-up, as the map is. Robot-frame
data (lidar, scans) stays under the key's own path.

Constant styles (colours, radii) go once per entity, static; each sample then carries only what
changes (positions, vectors), and Rerun draws it in the entity's latest style.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from common import messages as m

APPLICATION_ID = "covnav"
TIMELINE = "sim_time"
WORLD, MAP = "world", "map"  # the entity roots in the map frame: metres, and images placed in it
Y_UP = rr.Transform3D(scale=[1.0, -1.0, 1.0])  # map frame -> the 2D view's y-down drawing
TRUTH_PAIRED = (m.PoseEstimate, m.LaserScan)  # logged with the ground truth of their stamp
ODOM_STYLE = rr.Points2D.from_fields(radii=0.03)
TRUTH_STYLE = rr.Arrows2D.from_fields(colors=(40, 200, 40))
POSE_STYLE = rr.Arrows2D.from_fields(colors=(40, 120, 255))
SCAN_STYLE = rr.Points2D.from_fields(radii=0.02, colors=(255, 80, 80))
CLOUD_STYLE = rr.Points2D.from_fields(radii=0.02, colors=(255, 160, 0))
GOAL_STYLE = rr.Points2D.from_fields(radii=0.08, colors=(255, 0, 255))
HANDLERS: dict[type[m.Message], str] = {  # message type -> the RerunLogger method that logs it
    m.LidarPoints: "_lidar", m.Odometry: "_odom", m.GroundTruth: "_truth", m.PoseEstimate: "_pose",
    m.CmdVel: "_cmd", m.LaserScan: "_scan", m.Cloud2D: "_cloud", m.CoverageProgress: "_progress",
    m.CoverageMap: "_covered", m.Path: "_path", m.Goal: "_goal", m.GoalStatus: "_status",
    m.ExecutiveState: "_executive", m.Clock: "_clock", m.TrueWorld: "_true_world",
    m.NavPath: "_nav_path", m.CostGrid: "_costs", m.AreaOfInterest: "_area",
}
VIEWED = frozenset(HANDLERS)  # the message types the view shows (the others need no decoding)


def open_recording(*, recording_id: str, rrd_path: str | None, live_urls: Sequence[str],
                   robot: str) -> None:
    """One recording streamed to every sink at once, the .rrd file and each live viewer
    (gRPC URL); the blueprint and the static frames go first."""
    rr.init(APPLICATION_ID, recording_id=recording_id)
    sinks: list[rr.FileSink | rr.GrpcSink] = [rr.FileSink(rrd_path)] if rrd_path else []
    rr.set_sinks(*sinks, *(rr.GrpcSink(url) for url in live_urls))
    rr.send_blueprint(blueprint(robot))
    for root in (WORLD, MAP):
        rr.log(root, Y_UP, static=True)
    rr.log(f"covnav/{robot}/sim/lidar", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)


def close_recording() -> None:
    rr.disconnect()


def blueprint(robot: str) -> rrb.Blueprint:
    """The layout: the map view (map frame, metres, y up) beside the lidar in 3D, time series of
    progress, speed and localisation error, and the behaviour tree."""
    base = f"covnav/{robot}"
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial2DView(name="map", origin="/", contents=[f"+ {WORLD}/**", f"+ {MAP}/**",
                                                             f"- {MAP}/info"]),
        rrb.Vertical(
            rrb.Spatial3DView(name="lidar", origin=f"{base}/sim/lidar"),
            rrb.TimeSeriesView(name="coverage progress", origin=f"{base}/coverage/progress"),
            rrb.TimeSeriesView(name="speed [m/s]", origin="/", contents=[
                f"+ {base}/sim/odom/v_mps", f"+ {base}/cmd_vel/v_mps"]),
            rrb.TimeSeriesView(name="localisation error [m]", origin="/", contents=[
                f"+ {base}/localizer/pose/error_m"]),
            rrb.Tabs(rrb.TextDocumentView(name="behaviour tree",
                                          origin=f"{base}/executive/state/tree"),
                     rrb.TextLogView(name="log", origin="/", contents=f"+ {base}/**")),
            row_shares=[3, 2, 2, 2, 3]),
        column_shares=[3, 2]))


class RerunLogger:
    """Logs decoded messages: ``log(entity_path, msg, truth=...)``."""

    def __init__(self) -> None:
        self.placed: dict[str, tuple[float, float, float, int]] = {}  # image entity: its grid
        self.last_area_png = b""
        self.last_obstacles: list[m.Prism] | None = None
        self.styled: set[str] = set()  # entities whose constant style is logged
        self._handlers: dict[type, Callable] = {cls: getattr(self, name)
                                                for cls, name in HANDLERS.items()}

    def log(self, path: str, msg: m.Message, *, truth: m.GroundTruth | None) -> None:
        """``truth``: for a ``TRUTH_PAIRED`` message, the ground truth of (nearly) its stamp, which
        the caller pairs: a pose's localisation error, a scan placed in the map frame by the
        robot's true pose; None leaves both out."""
        handler = self._handlers.get(type(msg))
        if handler is None:
            return
        rr.set_time(TIMELINE, duration=msg.stamp)
        handler(path, msg)
        if isinstance(msg, m.PoseEstimate) and msg.valid and truth is not None:
            rr.log(f"{path}/error_m", rr.Scalars(math.hypot(msg.x_m - truth.x_m,
                                                             msg.y_m - truth.y_m)))
        if isinstance(msg, m.LaserScan) and truth is not None:
            self._in_world(path, msg.points(), truth)

    def log_map(self, msg: m.MapMsg) -> None:
        """The map and its area of interest; the covered mask, on the same grid, is placed too."""
        grid = (msg.resolution_m, msg.origin_x_m, msg.origin_y_m)
        rr.log(f"{MAP}/occupancy", rr.EncodedImage(contents=msg.image_png, media_type="image/png",
                                                   draw_order=-10.0), static=True)
        self._place(f"{MAP}/occupancy", msg.image_png, *grid)
        self._place(f"{MAP}/covered", msg.image_png, *grid)
        if msg.region_png:
            rr.log(f"{MAP}/region", rr.EncodedImage(contents=msg.region_png,
                                                    media_type="image/png", opacity=0.3,
                                                    draw_order=-9.0), static=True)
            self._place(f"{MAP}/region", msg.region_png, *grid)
        rr.log(f"{MAP}/info", rr.TextDocument(
            f"map {msg.name}: {msg.resolution_m} m/px, origin ({msg.origin_x_m}, {msg.origin_y_m})"),
            static=True)

    # --- per type ------------------------------------------------------------------------------

    def _lidar(self, path: str, msg: m.LidarPoints) -> None:
        rr.log(path, rr.Points3D(msg.points, colors=_ring_colors(msg.ring), radii=0.01))

    def _odom(self, path: str, msg: m.Odometry) -> None:
        self._styled(f"world/{path}", ODOM_STYLE)
        rr.log(f"world/{path}", rr.Points2D([[msg.x_m, msg.y_m]]))
        rr.log(f"{path}/v_mps", rr.Scalars(msg.v_mps))

    def _truth(self, path: str, msg: m.GroundTruth) -> None:
        self._styled(f"world/{path}", TRUTH_STYLE)
        rr.log(f"world/{path}", _arrow(msg.x_m, msg.y_m, msg.yaw_rad))
        rr.log(f"{path}/collisions", rr.Scalars(msg.collisions))

    def _pose(self, path: str, msg: m.PoseEstimate) -> None:
        self._styled(f"world/{path}", POSE_STYLE)
        rr.log(f"world/{path}", _arrow(msg.x_m, msg.y_m, msg.yaw_rad))

    def _cmd(self, path: str, msg: m.CmdVel) -> None:
        rr.log(f"{path}/v_mps", rr.Scalars(msg.v_mps))
        rr.log(f"{path}/w_radps", rr.Scalars(msg.w_radps))

    def _scan(self, path: str, msg: m.LaserScan) -> None:
        self._styled(path, SCAN_STYLE)
        rr.log(path, rr.Points2D(msg.points()))

    def _cloud(self, path: str, msg: m.Cloud2D) -> None:
        self._styled(path, CLOUD_STYLE)
        rr.log(path, rr.Points2D(msg.points))

    def _progress(self, path: str, msg: m.CoverageProgress) -> None:
        rr.log(f"{path}/fraction", rr.Scalars(msg.fraction))
        if math.isfinite(msg.gt_fraction):
            rr.log(f"{path}/gt_fraction", rr.Scalars(msg.gt_fraction))

    def _covered(self, path: str, msg: m.CoverageMap) -> None:
        """On the map's grid (placed with the map)."""
        rr.log(f"{MAP}/covered", rr.EncodedImage(contents=msg.covered_png, media_type="image/png",
                                                 opacity=0.5, draw_order=-7.0))

    def _area(self, path: str, msg: m.AreaOfInterest) -> None:
        """The running mission's area, on its own grid; logged again only when it changes."""
        if msg.region_png == self.last_area_png:
            return
        self.last_area_png = msg.region_png
        self._place(f"{MAP}/area", msg.region_png, msg.resolution_m, msg.origin_x_m,
                    msg.origin_y_m)
        rr.log(f"{MAP}/area", rr.EncodedImage(contents=msg.region_png, media_type="image/png",
                                              opacity=0.25, draw_order=-8.0))

    def _path(self, path: str, msg: m.Path) -> None:
        xy = msg.poses[:, :2]
        rr.log(f"world/{path}", rr.LineStrips2D([xy], colors=(200, 200, 200)),
               rr.Points2D(xy, radii=0.04, colors=_order_colors(len(xy))))

    def _nav_path(self, path: str, msg: m.NavPath) -> None:
        rr.log(f"world/{path}", rr.LineStrips2D([msg.path_xy_m], colors=(0, 200, 255)))
        rr.log(path, rr.TextLog(f"{msg.goal_id} {msg.status.value} r{msg.revision} {msg.detail}"))

    def _costs(self, path: str, msg: m.CostGrid) -> None:
        """The costs on their grid's pixels (0 free, black, to 254 lethal, white)."""
        self._place(f"{MAP}/costmap", msg.costs_png, msg.resolution_m, msg.origin_x_m,
                    msg.origin_y_m)
        rr.log(f"{MAP}/costmap", rr.EncodedImage(contents=msg.costs_png, media_type="image/png",
                                                 opacity=0.4, draw_order=-6.0))

    def _goal(self, path: str, msg: m.Goal) -> None:
        self._styled(f"world/{path}", GOAL_STYLE)
        rr.log(f"world/{path}", rr.Points2D([[msg.x_m, msg.y_m]]))

    def _status(self, path: str, msg: m.GoalStatus) -> None:
        if msg.state != m.GoalState.ACTIVE.value or msg.reason:
            rr.log(path, rr.TextLog(f"{msg.goal_id} {msg.state} {msg.reason} ({msg.planner})"))

    def _executive(self, path: str, msg: m.ExecutiveState) -> None:
        tree = "\n".join(f"{'  ' * depth}{name}: {status}" for name, status, depth in msg.tree)
        rr.log(path, rr.TextLog(f"{msg.mission_state} section {msg.section}/{msg.sections_total} "
                                f"waypoint {msg.waypoint_index}/{msg.waypoints_total}: {msg.message}"))
        rr.log(f"{path}/tree", rr.TextDocument(tree))
        rr.log(f"{path}/waypoints_reached", rr.Scalars(msg.waypoints_reached))

    def _true_world(self, path: str, msg: m.TrueWorld) -> None:
        """Outlines of the obstacles the map lacks; those above the robot (table tops) dimmer.
        Logged again only when they change."""
        if msg.obstacles == self.last_obstacles:
            return
        self.last_obstacles = list(msg.obstacles)
        outlines = [_outline(p) for p in msg.obstacles]
        colors = [(255, 60, 60) if p.z_m < 0.55 else (255, 170, 170) for p in msg.obstacles]
        rr.log(f"world/{path}", rr.LineStrips2D(outlines, colors=colors,
                                                labels=[p.obstacle_id for p in msg.obstacles]))

    def _place(self, entity: str, png: bytes, resolution_m: float, origin_x_m: float,
               origin_y_m: float) -> None:
        """The image's pixels to the map frame [m], logged when its grid changes: row 0 is the
        top (y = origin + height), so y runs against the rows."""
        height_px = _png_height(png)
        grid = (resolution_m, origin_x_m, origin_y_m, height_px)
        if height_px == 0 or self.placed.get(entity) == grid:
            return
        self.placed[entity] = grid
        rr.log(entity, rr.Transform3D(translation=[origin_x_m, origin_y_m + height_px * resolution_m,
                                                   0.0],
                                      scale=[resolution_m, -resolution_m, 1.0]), static=True)

    def _clock(self, path: str, msg: m.Clock) -> None:
        rr.log(f"{path}/real_time_factor", rr.Scalars(msg.real_time_factor))

    def _in_world(self, path: str, points_base: np.ndarray, truth: m.GroundTruth) -> None:
        if points_base.size == 0:
            return
        c, s = math.cos(truth.yaw_rad), math.sin(truth.yaw_rad)
        world = points_base @ np.array([[c, s], [-s, c]]) + (truth.x_m, truth.y_m)
        self._styled(f"world/{path}", SCAN_STYLE)
        rr.log(f"world/{path}", rr.Points2D(world))

    def _styled(self, entity: str, style: rr.AsComponents) -> None:
        """The entity's constant style, logged once (static)."""
        if entity not in self.styled:
            self.styled.add(entity)
            rr.log(entity, style, static=True)


def _png_height(png: bytes) -> int:
    """Rows of a PNG image, from its header (0 when there is none)."""
    return int.from_bytes(png[20:24], "big") if png[12:16] == b"IHDR" else 0


def _outline(p: m.Prism) -> np.ndarray:
    """Closed outline (N, 2) of a prism's footprint in the map frame."""
    if p.shape == "cylinder":
        t = np.linspace(0.0, 2 * math.pi, 25)
        return np.stack([p.x_m + p.size_m[0] * np.cos(t), p.y_m + p.size_m[0] * np.sin(t)], 1)
    hx, hy = p.size_m[0] / 2, p.size_m[1] / 2
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
    c, s = math.cos(p.yaw_rad), math.sin(p.yaw_rad)
    return corners @ np.array([[c, s], [-s, c]]) + (p.x_m, p.y_m)


def _arrow(x: float, y: float, yaw: float) -> rr.Arrows2D:
    return rr.Arrows2D(origins=[[x, y]], vectors=[[0.4 * math.cos(yaw), 0.4 * math.sin(yaw)]])


def _ring_colors(ring: np.ndarray) -> np.ndarray:
    t = ring.astype(np.float32) / max(1, int(ring.max(initial=1)))
    return np.stack([255 * t, 80 + 100 * (1 - t), 255 * (1 - t)], axis=1).astype(np.uint8)


def _order_colors(n: int) -> np.ndarray:
    t = np.linspace(0, 1, max(n, 1))
    return np.stack([255 * t, 60 + 0 * t, 255 * (1 - t)], axis=1).astype(np.uint8)
