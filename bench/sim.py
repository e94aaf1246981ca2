"""Simulator benchmark: cost of physics and of the lidar per sim second and per ray, and the
real-time factor the simulator alone reaches, for several lidar layouts and ray casters.

    python -m bench.sim [--seconds 4] [--repeats 3] [--out docs/results_sim.md]
    covnav bench sim ...

Casters compared (same rays, same world):
- ``pybullet-all``: every ray through ``rayTestBatch`` (numpy arrays, batches of 8,192), robot
  included — the walking skeleton's way;
- ``pybullet``: the robot's self-view cast once at start, only the other rays cast each frame;
- ``analytic``: services/sim/raycast.py (vertical prisms on flat ground), self-view as above.
Figures are medians over ``--repeats`` runs (and the best run); each run drives ``--seconds`` of
sim time with a turning command, the casters' runs interleaved. One thread; the machine is shared,
so absolute numbers move with its load — compare casters within a table, not across tables.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from common import messages as m
from services.sim.config import SimConfig
from services.sim.odometry import integrate_wheels
from services.sim.simulator import Simulator
from services.sim.world import load_world

LAYOUTS = ((16, 512), (32, 512), (32, 1024), (64, 1024), (128, 2048))
CASTERS = ("analytic", "pybullet", "pybullet-all")
WORLDS = ("indoor_square", "outdoor_open", "from_map")
CASTER_MAX_RAYS = {"pybullet": 70_000, "pybullet-all": 35_000}  # above: minutes per run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="covnav bench sim", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=4.0, help="sim seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--out", default="docs/results_sim.md", help="markdown report ('' = none)")
    args = parser.parse_args(argv)
    rows = []
    for world_name in WORLDS:
        layouts = LAYOUTS if world_name == "indoor_square" else ((32, 512),)
        for channels, columns in layouts:
            casters = [c for c in CASTERS
                       if channels * columns <= CASTER_MAX_RAYS.get(c, channels * columns)]
            for row in _measure(world_name, channels, columns, casters, seconds_s=args.seconds,
                                repeats=args.repeats):
                print(_format_row(row), flush=True)
                rows.append(row)
    if args.out:
        _write_report(Path(args.out), rows, args)
        print(f"wrote {args.out}")
    return 0


def _measure(world_name: str, channels: int, columns: int, casters: list[str], *,
             seconds_s: float, repeats: int) -> list[dict]:
    """One row per caster; the casters' runs are interleaved so the machine's load hits them alike."""
    sims, scans = {}, {}
    for caster in casters:
        cfg = SimConfig(world=world_name, lidar_channels=channels, lidar_columns=columns,
                        lidar_backend="analytic" if caster == "analytic" else "pybullet")
        sims[caster] = Simulator(load_world(world_name), cfg)
        scans[caster] = _scan_fn(sims[caster], caster)
    runs: dict[str, list[tuple[float, float, float]]] = {c: [] for c in casters}
    for _ in range(repeats):
        for caster in casters:
            runs[caster].append(_one_run(sims[caster], scans[caster], seconds_s))
    rows = [_row(world_name, channels, columns, c, runs[c], seconds_s, sims[c].cfg.lidar_hz)
            for c in casters]
    for sim in sims.values():
        sim.close()
    return rows


def _row(world_name: str, channels: int, columns: int, caster: str,
         runs: list[tuple[float, float, float]], seconds_s: float, lidar_hz: float) -> dict:
    physics_s = statistics.median(r[0] for r in runs) / seconds_s
    lidar_s = statistics.median(r[1] for r in runs) / seconds_s
    encode_s = statistics.median(r[2] for r in runs) / seconds_s
    rays_per_s = channels * columns * lidar_hz
    best_lidar_s = min(r[1] for r in runs) / seconds_s
    best_total_s = min(sum(r) for r in runs) / seconds_s
    return {"world": world_name, "layout": f"{channels}x{columns}", "caster": caster,
            "physics_ms": 1e3 * physics_s, "lidar_ms": 1e3 * lidar_s, "encode_ms": 1e3 * encode_s,
            "us_per_ray": 1e6 * lidar_s / rays_per_s,
            "best_us_per_ray": 1e6 * best_lidar_s / rays_per_s,
            "rtf": 1.0 / (physics_s + lidar_s + encode_s), "best_rtf": 1.0 / best_total_s}


def _scan_fn(sim: Simulator, caster: str) -> Callable[[], m.LidarPoints]:
    if caster != "pybullet-all":
        return sim.scan
    lidar = sim.lidar

    def scan_all() -> m.LidarPoints:
        sensor, yaw = sim.physics.sensor_pose()
        mask = lidar.masks.world | lidar.masks.ground | lidar.masks.robot
        ranges = lidar.cast_rays(lidar.dirs.reshape(-1, 3), sensor, yaw, mask,
                                 reach_m=lidar.model.max_range_m)
        hit = np.isfinite(ranges)
        noisy = ranges[hit] + lidar.rng.normal(0.0, lidar.model.noise_m, int(hit.sum()))
        points = (lidar.dirs.reshape(-1, 3)[hit] * noisy[:, None]).astype(np.float32)
        return m.LidarPoints(stamp=sim.sim_t, points=points, ring=lidar.ring[hit])

    return scan_all


def _one_run(sim: Simulator, scan: Callable[[], m.LidarPoints],
             seconds_s: float) -> tuple[float, float, float]:
    """Wall seconds spent in (physics + odometry, lidar, message encoding) over ``seconds_s``."""
    physics_s = lidar_s = encode_s = 0.0
    steps_per_scan = round(sim.cfg.physics_hz / sim.cfg.lidar_hz)
    for k in range(int(seconds_s * sim.cfg.lidar_hz)):
        sim.set_command(0.6, 0.8 * math.sin(k / 7))
        t0 = time.perf_counter()
        for _ in range(steps_per_scan):
            ds, dyaw = sim.physics.step()
            sim.odom = integrate_wheels(sim.odom, ds_m=ds, dyaw_rad=dyaw, dt_s=sim.physics.dt_s,
                                        params=sim.odom_params, rng=sim.rng)
        t1 = time.perf_counter()
        frame = scan()
        t2 = time.perf_counter()
        m.encode(frame)
        t3 = time.perf_counter()
        physics_s, lidar_s, encode_s = physics_s + t1 - t0, lidar_s + t2 - t1, encode_s + t3 - t2
    return physics_s, lidar_s, encode_s


def _format_row(r: dict) -> str:
    return (f"{r['world']:14s} {r['layout']:9s} {r['caster']:13s} physics {r['physics_ms']:7.1f} "
            f"ms/s  lidar {r['lidar_ms']:8.1f} ms/s  encode {r['encode_ms']:6.1f} ms/s  "
            f"{r['us_per_ray']:6.3f} us/ray (best {r['best_us_per_ray']:.3f})  "
            f"{r['rtf']:7.1f}x real time (best {r['best_rtf']:.1f}x)")


def _write_report(path: Path, rows: list[dict], args: argparse.Namespace) -> None:
    load = os.getloadavg()
    lines = [
        "# Simulator benchmark (`python -m bench.sim`)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores shared "
        f"with other engineers' jobs (load average at the end {load[0]:.1f} / {load[1]:.1f} / "
        f"{load[2]:.1f}); one thread. Medians of {args.repeats} runs of {args.seconds:g} sim s "
        "each, lidar at 10 Hz, physics at 100 Hz. Costs are wall milliseconds per sim second; "
        "real-time factor = 1 / (physics + lidar + encode) for the simulator alone (no bus). "
        "'best' = the least contended run (closest to an idle core).",
        "",
        "| world | lidar | caster | physics ms/s | lidar ms/s | encode ms/s | µs/ray | "
        "µs/ray best | × real time | × real time best |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    lines += [f"| {r['world']} | {r['layout']} | {r['caster']} | {r['physics_ms']:.1f} | "
              f"{r['lidar_ms']:.1f} | {r['encode_ms']:.1f} | {r['us_per_ray']:.3f} | "
              f"{r['best_us_per_ray']:.3f} | {r['rtf']:.1f} | {r['best_rtf']:.1f} |"
              for r in rows]
    lines += [
        "",
        "Casters: `pybullet-all` = every ray through `rayTestBatch` (numpy arrays, batches of "
        "8,192), robot included, as the walking skeleton did; `pybullet` = the robot's self-view "
        "(about a quarter of a 32 × 512 revolution hits the chassis, wheels and mast) cast once "
        "at start and reused, the rest through `rayTestBatch`; `analytic` = "
        "`services/sim/raycast.py`, exact ray–prism intersection split into a per-column "
        "horizontal part and a per-channel vertical part, prisms grouped by height band, only "
        "the columns that cross a footprint evaluated (the sim's default caster). The analytic "
        "and pybullet casters agree to < 0.1 mm on boxes (tests/sim/test_lidar.py).",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
