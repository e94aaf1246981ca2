"""Synthetic building maps: rooms off corridors, doors, furniture, all drawn from one seed.

The stand-in for ipa_coverage_planning's building maps, which are LGPL for non-commercial use and
so stay outside the repository (``covnav bench cpp --scale --maps PATH`` still reads them). The
planner tests take their building-scale map from here, and the sim's ``from_map`` world ships
one of these maps (``services/sim/worlds/maps/``).

Layout on an (H, W) grid at ``resolution_m`` (row 0 is the top edge; values are map_saver's:
254 free, 0 occupied, 205 unknown): an outer wall round a ``width_m`` × ``height_m`` floor and
unknown space outside it; one horizontal corridor per ~14 m of height and one vertical corridor
per ~25 m of width; the blocks between them are split into rooms ``room_width_m`` wide (a block
with a corridor on both sides is also split in depth, each half facing its own corridor). Every
room has a door to a corridor, some a second one to the next room or corridor; one room's only
door is narrower than the benchmark robot (``narrow_door_m``), so its floor is free but not
reachable. Some rooms have a corner cut at 45°. Furniture: tables shown by their legs and a ring of
chair legs (1–2 px obstacles, as in ipa's furniture maps), shelves against walls, pillars. A few
1-px free "scan rays" leave the building through its walls, like the artefacts of a map built
from laser scans. Same spec, same map: every random draw comes from one seeded Generator.

    python -m services.cpp_planner.building_map --out out/buildings   # PNG + map_server YAML each
    covnav bench cpp --scale --maps out/buildings
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from common.grid import FREE_PX, OCCUPIED_PX, UNKNOWN_PX, GridSpec, OccupancyMap, save_map_yaml

ROWS_PER_CORRIDOR_M = 14.0  # one horizontal corridor per this much height
COLS_PER_CORRIDOR_M = 25.0  # one vertical corridor per this much width
DOOR_KEEP_CLEAR_M = 1.0  # no furniture this close to a door
SCALE_SIZES_M = ((20.0, 14.0), (30.0, 21.0), (40.0, 28.0), (56.0, 40.0))  # the CLI's default set


@dataclass(frozen=True)
class BuildingSpec:
    """Sizes in metres (ranges are (low, high)); ``seed`` feeds every random choice."""

    width_m: float = 40.0
    height_m: float = 28.0
    resolution_m: float = 0.05
    seed: int = 0
    corridor_width_m: float = 2.0
    room_width_m: tuple[float, float] = (3.0, 7.0)
    room_depth_min_m: float = 3.0
    wall_m: float = 0.15
    outer_wall_m: float = 0.3
    margin_m: float = 1.0  # unknown space round the outer wall
    door_width_m: tuple[float, float] = (0.9, 1.4)
    narrow_door_m: float = 0.5  # the benchmark robot is 0.6 m wide
    second_door_p: float = 0.3
    chamfer_p: float = 0.2
    max_furniture: int = 4  # per room
    n_scan_rays: int = 6


Rect = tuple[int, int, int, int]  # r0, r1, c0, c1 in pixels, half-open


def building_map(spec: BuildingSpec = BuildingSpec()) -> np.ndarray:
    """The map image (H, W) uint8: 254 free, 0 occupied, 205 unknown outside the building."""
    rng = np.random.default_rng(spec.seed)
    px = _Px(spec.resolution_m)
    floor = np.ones((px(spec.height_m), px(spec.width_m)), bool)  # True = free
    keep_clear = np.zeros(floor.shape, bool)
    rooms = _rooms(spec, floor.shape, rng, px)
    narrow = int(rng.integers(len(rooms)))
    for room, _ in rooms:
        _draw_walls(floor, room, px(spec.wall_m))
    for index, (room, facing) in enumerate(rooms):
        width_m = spec.narrow_door_m if index == narrow else rng.uniform(*spec.door_width_m)
        _cut_door(floor, keep_clear, room, facing, px(width_m), rng, spec, px)
        if index != narrow and rng.random() < spec.second_door_p:
            _second_door(floor, keep_clear, rooms, index, narrow, rng, spec, px)
    for room, facing in rooms:
        if rng.random() < spec.chamfer_p:
            _chamfer(floor, room, facing, rng, px)
        for _ in range(int(rng.integers(spec.max_furniture + 1))):
            _furniture(floor, keep_clear, room, rng, spec, px)
    image = _frame(floor, px(spec.outer_wall_m), px(spec.margin_m))
    _scan_rays(image, spec.n_scan_rays, rng, px)
    return image


def building_free(spec: BuildingSpec = BuildingSpec()) -> np.ndarray:
    """The free-space mask (H, W) bool of ``building_map(spec)``."""
    return building_map(spec) == FREE_PX


def save_building(spec: BuildingSpec, path: str | Path) -> Path:
    """Write ``<path>.png`` + ``<path>.yaml`` (map_saver format, origin 0, 0); returns the YAML."""
    image = building_map(spec)
    grid = GridSpec(spec.resolution_m, 0.0, 0.0, image.shape[1], image.shape[0])
    return save_map_yaml(OccupancyMap(image, grid, Path(path).stem), path)


class _Px:
    """Metres to whole pixels at one resolution."""

    def __init__(self, resolution_m: float) -> None:
        self.resolution_m = resolution_m

    def __call__(self, metres: float) -> int:
        return int(round(metres / self.resolution_m))


def _rooms(spec: BuildingSpec, shape: tuple[int, int], rng: np.random.Generator,
           px: _Px) -> list[tuple[Rect, str]]:
    """Room rectangles tiling the floor between the corridors, each with the side ('top' or
    'bottom') that faces its corridor."""
    h, w = shape
    corridor = px(spec.corridor_width_m)
    n_rows = max(1, round(spec.height_m / ROWS_PER_CORRIDOR_M))
    n_cols = round(spec.width_m / COLS_PER_CORRIDOR_M)
    jitter = px(1.0)
    row_cuts = [int(h * (i + 1) / (n_rows + 1)) + int(rng.integers(-jitter, jitter + 1))
                - corridor // 2 for i in range(n_rows)]
    col_cuts = [int(w * (i + 1) / (n_cols + 1)) + int(rng.integers(-jitter, jitter + 1))
                - corridor // 2 for i in range(n_cols)]
    row_spans = _spans(h, row_cuts, corridor)
    col_spans = _spans(w, col_cuts, corridor)
    rooms: list[tuple[Rect, str]] = []
    for r0, r1 in row_spans:
        has_top, has_bottom = r0 > 0, r1 < h
        for c0, c1 in col_spans:
            if has_top and has_bottom and r1 - r0 >= 2 * px(spec.room_depth_min_m):
                mid = (r0 + r1) // 2 + int(rng.integers(-jitter, jitter + 1))
                halves = [((r0, mid), "top"), ((mid, r1), "bottom")]
            else:
                halves = [((r0, r1), "top" if has_top else "bottom")]
            for (a, b), facing in halves:
                rooms += [((a, b, c, d), facing) for c, d in _split(c0, c1, rng, spec, px)]
    return rooms


def _spans(length: int, cuts: list[int], corridor: int) -> list[tuple[int, int]]:
    """The stretches of [0, length) between corridors starting at ``cuts``."""
    edges = [0] + [e for cut in cuts for e in (cut, cut + corridor)] + [length]
    return [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b > a]


def _split(c0: int, c1: int, rng: np.random.Generator, spec: BuildingSpec,
           px: _Px) -> list[tuple[int, int]]:
    """[c0, c1) cut into room widths drawn from ``room_width_m``; a short rest joins the last."""
    low, high = (px(v) for v in spec.room_width_m)
    edges = [c0]
    while c1 - edges[-1] > high:
        edges.append(edges[-1] + int(rng.integers(low, high + 1)))
    if c1 - edges[-1] < low and len(edges) > 1:
        edges.pop()
    return list(zip(edges, edges[1:] + [c1], strict=True))


def _draw_walls(floor: np.ndarray, room: Rect, thickness: int) -> None:
    """A wall ``thickness`` px wide centred on each side of the room that is not the floor's edge
    (the outer wall is drawn round the floor by ``_frame``)."""
    r0, r1, c0, c1 = room
    h, w = floor.shape
    lo, hi = thickness // 2, thickness - thickness // 2
    for line, limit, is_row in ((r0, h, True), (r1, h, True), (c0, w, False), (c1, w, False)):
        if 0 < line < limit:
            if is_row:
                floor[line - lo:line + hi, c0:c1] = False
            else:
                floor[r0:r1, line - lo:line + hi] = False


def _cut_door(floor: np.ndarray, keep_clear: np.ndarray, room: Rect, side: str, width: int,
              rng: np.random.Generator, spec: BuildingSpec, px: _Px) -> None:
    """A door ``width`` px wide at a random place on one side of the room, through its wall."""
    r0, r1, c0, c1 = room
    reach = px(spec.wall_m) + 1
    along = (c0, c1) if side in ("top", "bottom") else (r0, r1)
    corner = px(0.3) + reach
    start = int(rng.integers(along[0] + corner, max(along[0] + corner + 1, along[1] - corner - width)))
    line = {"top": r0, "bottom": r1, "left": c0, "right": c1}[side]
    if side in ("top", "bottom"):
        door = (slice(line - reach, line + reach), slice(start, start + width))
    else:
        door = (slice(start, start + width), slice(line - reach, line + reach))
    floor[door] = True
    clear = px(DOOR_KEEP_CLEAR_M)
    keep_clear[max(door[0].start - clear, 0):door[0].stop + clear,
               max(door[1].start - clear, 0):door[1].stop + clear] = True


def _second_door(floor: np.ndarray, keep_clear: np.ndarray, rooms: list[tuple[Rect, str]],
                 index: int, narrow: int, rng: np.random.Generator, spec: BuildingSpec,
                 px: _Px) -> None:
    """A door in the room's left or right wall, unless the floor's edge or the narrow-door room
    is behind it."""
    room = rooms[index][0]
    side = "left" if rng.random() < 0.5 else "right"
    line = room[2] if side == "left" else room[3]
    behind = [k for k, (other, _) in enumerate(rooms)
              if (other[3] if side == "left" else other[2]) == line
              and other[0] < room[1] and room[0] < other[1]]
    if line in (0, floor.shape[1]) or narrow in behind:
        return
    _cut_door(floor, keep_clear, room, side, px(rng.uniform(*spec.door_width_m)), rng, spec, px)


def _chamfer(floor: np.ndarray, room: Rect, facing: str, rng: np.random.Generator,
             px: _Px) -> None:
    """Cut one of the room's two corners away from its corridor at 45°."""
    r0, r1, c0, c1 = room
    leg = int(min(px(rng.uniform(1.0, 2.0)), (r1 - r0) // 3, (c1 - c0) // 3))
    row = r1 if facing == "top" else r0  # the wall opposite the door
    col = c0 if rng.random() < 0.5 else c1
    dr = -leg if facing == "top" else leg
    dc = leg if col == c0 else -leg
    triangle = np.array([[col, row], [col + dc, row], [col, row + dr]], np.int32)  # (x, y)
    occupied = np.zeros(floor.shape, np.uint8)
    cv2.fillPoly(occupied, [triangle], 1)
    floor[occupied > 0] = False


def _furniture(floor: np.ndarray, keep_clear: np.ndarray, room: Rect, rng: np.random.Generator,
               spec: BuildingSpec, px: _Px) -> None:
    """One table (legs and a ring of chair legs), shelf or pillar, clear of every door; up to 10
    random places are tried."""
    r0, r1, c0, c1 = room
    inner = px(spec.wall_m)
    kind = int(rng.integers(3))
    for _ in range(10):
        obstacle = np.zeros(floor.shape, np.uint8)
        if kind == 0:
            _table(obstacle, (r0 + inner, r1 - inner, c0 + inner, c1 - inner), rng, px)
        elif kind == 1:
            _shelf(obstacle, (r0 + inner, r1 - inner, c0 + inner, c1 - inner), rng, px)
        else:
            centre = (int(rng.integers(c0 + inner, c1 - inner)),
                      int(rng.integers(r0 + inner, r1 - inner)))
            cv2.circle(obstacle, centre, px(rng.uniform(0.15, 0.3)), 1, -1)
        placed = obstacle > 0
        if placed.any() and not (placed & keep_clear).any():
            floor[placed] = False
            return


def _table(obstacle: np.ndarray, inside: Rect, rng: np.random.Generator, px: _Px) -> None:
    """Four 2 × 2 px legs and 1-px chair legs every ~0.6 m on a ring 0.4 m outside them."""
    r0, r1, c0, c1 = inside
    half_h, half_w = px(rng.uniform(0.3, 0.6)), px(rng.uniform(0.4, 0.9))
    ring = px(0.4)
    margin = ring + 2
    if r1 - r0 <= 2 * (half_h + margin) or c1 - c0 <= 2 * (half_w + margin):
        return
    row = int(rng.integers(r0 + half_h + margin, r1 - half_h - margin))
    col = int(rng.integers(c0 + half_w + margin, c1 - half_w - margin))
    for dr in (-half_h, half_h - 1):
        for dc in (-half_w, half_w - 1):
            obstacle[row + dr:row + dr + 2, col + dc:col + dc + 2] = 1
    step = px(0.6)
    for c in range(col - half_w - ring, col + half_w + ring + 1, step):
        obstacle[row - half_h - ring, c] = obstacle[row + half_h + ring, c] = 1
    for r in range(row - half_h - ring + step, row + half_h + ring, step):
        obstacle[r, col - half_w - ring] = obstacle[r, col + half_w + ring] = 1


def _shelf(obstacle: np.ndarray, inside: Rect, rng: np.random.Generator, px: _Px) -> None:
    """A 0.4 m deep shelf, 1–2.5 m long, against one of the room's walls."""
    r0, r1, c0, c1 = inside
    depth, length = px(0.4), px(rng.uniform(1.0, 2.5))
    wall = int(rng.integers(4))
    if wall < 2:  # top or bottom wall
        length = min(length, c1 - c0 - 1)
        c = int(rng.integers(c0, c1 - length))
        r = r0 if wall == 0 else r1 - depth
        obstacle[r:r + depth, c:c + length] = 1
    else:
        length = min(length, r1 - r0 - 1)
        r = int(rng.integers(r0, r1 - length))
        c = c0 if wall == 2 else c1 - depth
        obstacle[r:r + length, c:c + depth] = 1


def _frame(floor: np.ndarray, wall: int, margin: int) -> np.ndarray:
    """The floor inside an outer wall ``wall`` px thick inside ``margin`` px of unknown."""
    h, w = floor.shape
    image = np.full((h + 2 * (wall + margin), w + 2 * (wall + margin)), UNKNOWN_PX, np.uint8)
    image[margin:margin + h + 2 * wall, margin:margin + w + 2 * wall] = OCCUPIED_PX
    inner = image[margin + wall:margin + wall + h, margin + wall:margin + wall + w]
    inner[floor] = FREE_PX
    return image


def _scan_rays(image: np.ndarray, n_rays: int, rng: np.random.Generator, px: _Px) -> None:
    """``n_rays`` 1-px free lines, 3–10 m long, from free cells through whatever lies ahead."""
    free = np.flatnonzero(image == FREE_PX)
    for _ in range(n_rays):
        row, col = np.unravel_index(int(free[rng.integers(len(free))]), image.shape)
        angle, length = rng.uniform(-np.pi, np.pi), px(rng.uniform(3.0, 10.0))
        end = (int(col + length * np.cos(angle)), int(row + length * np.sin(angle)))
        cv2.line(image, (int(col), int(row)), end, FREE_PX, 1, cv2.LINE_8)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.cpp_planner.building_map",
                                description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="folder for <name>.png + <name>.yaml")
    p.add_argument("--seed", type=int, default=BuildingSpec.seed)
    p.add_argument("--sizes", default=",".join(f"{w:g}x{h:g}" for w, h in SCALE_SIZES_M),
                   help="WxH[,WxH...] in metres")
    p.add_argument("--scan-rays", type=int, default=BuildingSpec.n_scan_rays, dest="n_scan_rays",
                   help="1-px free lines through the walls (0 for a world to simulate)")
    args = p.parse_args(argv)
    for size in args.sizes.split(","):
        width_m, height_m = (float(v) for v in size.split("x"))
        spec = BuildingSpec(width_m=width_m, height_m=height_m, seed=args.seed,
                            n_scan_rays=args.n_scan_rays)
        path = save_building(spec, Path(args.out) / f"building_{size}_seed{args.seed}")
        free_m2 = float(building_free(spec).sum()) * spec.resolution_m ** 2
        print(f"{path}: {free_m2:.0f} m² free")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
