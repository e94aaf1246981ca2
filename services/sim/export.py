"""Write a world's a-priori map (map_server PNG + YAML, 0.05 m/px, free / occupied / unknown) and
its area-of-interest mask (``<name>_region.png``, 255 = inside, same grid) to a folder.

    python -m services.sim.export indoor_square outdoor_open from_map --out out/maps

The simulator service writes the same files for its world at start (``--map-dir``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2

from common.grid import OccupancyMap, save_map_yaml
from services.sim.maps import build_map, build_region
from services.sim.world import World, WorldError, load_world


def export_world_maps(world: World, out_dir: str | Path) -> tuple[Path, Path, OccupancyMap]:
    """(map yaml path, region png path, the map) for ``world``, written under ``out_dir``."""
    occ = build_map(world)
    region = build_region(world, occ)
    yaml_path = save_map_yaml(occ, Path(out_dir) / world.name)
    region_path = yaml_path.with_name(f"{world.name}_region.png")
    cv2.imwrite(str(region_path), region.astype("uint8") * 255)
    return yaml_path, region_path, occ


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.sim.export", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("worlds", nargs="+", help="world names or paths")
    parser.add_argument("--out", default="out/maps", help="output folder")
    args = parser.parse_args(argv)
    for name in args.worlds:
        try:
            yaml_path, region_path, occ = export_world_maps(load_world(name), args.out)
        except WorldError as exc:
            parser.exit(2, f"export: {exc}\n")
        print(f"{name}: {occ.spec.width}x{occ.spec.height} px at {occ.spec.resolution_m} m/px -> "
              f"{yaml_path}, {region_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
