"""Synthetic localisation runs for tests and benchmarks: a room map, grid ray casting, a
boustrophedon drive with on-the-spot turns, and skid-steer odometry that slips in yaw.

Everything is seeded; time is simulated (``dt_s`` per step), nothing reads a clock.
Ray casting marches each beam in steps of half a cell and stops at the first occupied cell
(Amanatides & Woo would be exact; half-cell marching is within the 1 cm range noise here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.grid import FREE_PX, OCCUPIED_PX, GridSpec, OccupancyMap
from services.localizer.amcl import ParticleFilter
from services.localizer.amcl.pose2d import compose, relative, wrap_rad


def room_map(*, size_m: float = 6.0, resolution_m: float = 0.05,
             furniture: bool = True) -> OccupancyMap:
    """A size × size room (walls 0.1 m thick, inner corner at (0, 0)) with three asymmetric
    pieces of furniture, so that no rotation or mirror of the room looks the same; without
    ``furniture`` an empty square, 4-fold symmetric like the sim's indoor_square."""
    margin_m = 0.2
    n = int(round((size_m + 2 * margin_m) / resolution_m))
    spec = GridSpec(resolution_m, -margin_m, -margin_m, n, n)
    image = np.full((n, n), FREE_PX, np.uint8)
    boxes = [
        (-0.1, -0.1, size_m + 0.1, 0.0), (-0.1, size_m, size_m + 0.1, size_m + 0.1),
        (-0.1, -0.1, 0.0, size_m + 0.1), (size_m, -0.1, size_m + 0.1, size_m + 0.1),
    ]  # fmt: skip
    if furniture:
        boxes += [
            (5.4, 2.5, 6.0, 3.1),  # cabinet on the east wall
            (0.9, 4.9, 1.2, 5.2),  # pillar
            (2.0, 5.6, 3.2, 6.0),  # shelf on the north wall
        ]  # fmt: skip
    for x0, y0, x1, y1 in boxes:
        r0, c0 = spec.world_to_index(x0, y1)
        r1, c1 = spec.world_to_index(x1, y0)
        image[max(r0, 0) : r1 + 1, max(c0, 0) : c1 + 1] = OCCUPIED_PX
    image[:, :2] = image[:, -2:] = image[:2, :] = image[-2:, :] = 205  # unknown outside
    return OccupancyMap(image, spec, "synthetic_room")


def raycast_ranges(
    occ_map: OccupancyMap, pose: np.ndarray, angles_rad: np.ndarray, *, max_range_m: float
) -> np.ndarray:
    """Range to the first occupied cell along each beam from ``pose`` (map frame); inf if none."""
    spec = occ_map.spec
    step_m = spec.resolution_m / 2.0
    t = np.arange(1, int(max_range_m / step_m) + 1) * step_m  # (S,)
    heading = pose[2] + angles_rad[:, None]
    rows, cols = spec.world_to_cell(pose[0] + t * np.cos(heading), pose[1] + t * np.sin(heading))
    r, c = np.floor(rows + 0.5).astype(np.intp), np.floor(cols + 0.5).astype(np.intp)
    inside = (r >= 0) & (r < spec.height) & (c >= 0) & (c < spec.width)
    hit = np.zeros(r.shape, bool)
    hit[inside] = occ_map.occupied[r[inside], c[inside]]
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), t[first], np.inf)


def lawnmower_truth(
    lanes_y_m: tuple[float, ...],
    *,
    x_range_m: tuple[float, float],
    speed_mps: float,
    turn_rate_radps: float,
    dt_s: float,
) -> np.ndarray:
    """(T, 3) true poses at ``dt_s``: east-west lanes joined by on-the-spot 90° turns."""
    waypoints = []
    for i, y in enumerate(lanes_y_m):
        xs = x_range_m if i % 2 == 0 else x_range_m[::-1]
        waypoints += [(xs[0], y), (xs[1], y)]
    poses = [np.array([*waypoints[0], 0.0])]
    for goal in waypoints[1:]:
        poses += _turn_then_drive(poses[-1], np.array(goal), speed_mps, turn_rate_radps, dt_s)
    return np.array(poses)


def _turn_then_drive(start, goal, speed_mps, turn_rate_radps, dt_s) -> list[np.ndarray]:
    heading = float(np.arctan2(goal[1] - start[1], goal[0] - start[0]))
    turn = float(wrap_rad(heading - start[2]))
    n_turn = int(np.ceil(abs(turn) / (turn_rate_radps * dt_s)))
    out = [np.array([start[0], start[1], wrap_rad(start[2] + turn * k / n_turn)])
           for k in range(1, n_turn + 1)]  # fmt: skip
    dist = float(np.hypot(*(goal - start[:2])))
    n_drive = int(np.ceil(dist / (speed_mps * dt_s)))
    for k in range(1, n_drive + 1):
        xy = start[:2] + (goal - start[:2]) * k / n_drive
        out.append(np.array([xy[0], xy[1], heading]))
    return out


@dataclass(frozen=True)
class OdometryNoiseModel:
    """Skid-steer odometry errors: turns are over-reported by a slip fraction drawn per turn
    segment (90° × 3–6 % ≈ 3–5° per turn), distances have a scale error and jitter."""

    slip_min: float = 0.03
    slip_max: float = 0.06
    distance_scale: float = 1.01
    distance_jitter_m: float = 0.002


def simulate_odometry(
    truth: np.ndarray,
    *,
    noise: OdometryNoiseModel,
    rng: np.random.Generator,
    jumps: frozenset[int] = frozenset(),
) -> np.ndarray:
    """(T, 3) odometry poses integrating noisy true increments; step i ∈ ``jumps`` (a teleport)
    is not seen by the wheels at all."""
    odom = [np.zeros(3)]
    slip = rng.uniform(noise.slip_min, noise.slip_max)
    for i in range(1, truth.shape[0]):
        step = relative(truth[i - 1], truth[i])
        if i in jumps:
            step = np.zeros(3)
        if abs(step[2]) < 1e-9:
            slip = rng.uniform(noise.slip_min, noise.slip_max)  # new draw for the next turn
        measured = np.array([
            step[0] * noise.distance_scale + rng.normal(0.0, noise.distance_jitter_m),
            step[1] * noise.distance_scale, step[2] * (1.0 + slip),
        ])  # fmt: skip
        odom.append(compose(odom[-1], measured))
    return np.array(odom)


def scan_points(
    occ_map: OccupancyMap,
    pose: np.ndarray,
    *,
    n_beams: int,
    max_range_m: float,
    range_noise_m: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """(K, 2) base-frame points of a simulated planar scan (returns within range only)."""
    angles = -np.pi + (np.arange(n_beams) + 0.5) * 2.0 * np.pi / n_beams
    ranges = raycast_ranges(occ_map, pose, angles, max_range_m=max_range_m)
    hit = np.isfinite(ranges)
    r = ranges[hit] + rng.normal(0.0, range_noise_m, int(hit.sum()))
    return np.stack([r * np.cos(angles[hit]), r * np.sin(angles[hit])], axis=1)


@dataclass(frozen=True)
class RunResult:
    """Per scan: sim time, localisation error and odometry-only error against the truth."""

    stamps_s: np.ndarray
    position_error_m: np.ndarray
    yaw_error_rad: np.ndarray
    odom_position_error_m: np.ndarray
    odom_yaw_error_rad: np.ndarray
    n_updates: int
    estimates: np.ndarray  # (T, 3) pose published at each scan


def run_filter(
    pf: ParticleFilter,
    occ_map: OccupancyMap,
    truth: np.ndarray,
    odom: np.ndarray,
    *,
    dt_s: float,
    n_beams: int,
    rng: np.random.Generator,
    max_range_m: float = 5.0,
    range_noise_m: float = 0.01,
) -> RunResult:
    """Feed one scan per truth pose; the published pose is map_from_odom ⊕ odom at every scan."""
    map_from_odom_true = compose(truth[0], -odom[0])  # odom starts at the origin
    estimates, n_updates = [], 0
    for i in range(truth.shape[0]):
        points = scan_points(occ_map, truth[i], n_beams=n_beams, max_range_m=max_range_m,
                             range_noise_m=range_noise_m, rng=rng)  # fmt: skip
        if pf.update(odom[i], points, stamp=i * dt_s) is not None:
            n_updates += 1
        estimates.append(pf.pose_in_map(odom[i]))
    est = np.array(estimates)
    odom_in_map = compose(map_from_odom_true, odom)
    return RunResult(
        np.arange(truth.shape[0]) * dt_s,
        np.hypot(*(est[:, :2] - truth[:, :2]).T),
        np.abs(wrap_rad(est[:, 2] - truth[:, 2])),
        np.hypot(*(odom_in_map[:, :2] - truth[:, :2]).T),
        np.abs(wrap_rad(odom_in_map[:, 2] - truth[:, 2])),
        n_updates, est,
    )  # fmt: skip
