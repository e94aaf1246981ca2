"""Record a live drive once, replay it through the amcl localizer offline, many times.

``record``: sim + perception run (private Zenoh group), the robot is steered on ground truth
along the world's lawnmower route (``mission_bench.WORLDS``), and every scan, odometry and
ground-truth message is saved to an ``.npz``. Perception's radial crop can be raised for the
recording (``--scan-range-m``); the replay crops again to the localizer's range, so one recording
serves every range up to it. ``replay``: the bus-free ``AmclLocalizer`` is fed the messages in
stamp order (odometry before the scan of the same stamp, as the service does) and scored against
ground truth with ``common.loc_eval`` — the same numbers the live drive gives, without the
processes, in seconds, and identical for the same seed.

Run: ``python -m services.localizer.replay record outdoor_open out/loc/outdoor.npz``;
``python -m services.localizer.replay replay out/loc/outdoor.npz --set amcl_max_beams=120``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from common import messages as m
from common.loc_eval import LocalizationErrors
from services.localizer.amcl import AmclConfig
from services.localizer.config import LocalizerConfig


def record(world: str, path: str, *, scan_range_m: float, seed: int, timeout_s: float) -> None:
    from common.bus import Fifo, Node, bus_from_env
    from common.demo import private_group
    from common.launcher import Stack, load_compose
    from services.localizer import mission_bench as mb
    from services.localizer.drive_eval import drive, lawnmower

    route = mb.WORLDS[world]
    group = private_group()
    env = {"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_WORLD": world, "COVNAV_SIM_SPEED": "max",
           "COVNAV_SIM_SEED": str(seed), "COVNAV_PERCEPTION_MAX_RANGE_M": str(scan_range_m)}
    specs = [s for s in load_compose("compose.yaml") if s.name in ("sim", "perception")]
    stack = Stack(specs, env=env, quiet=True, log_stream=sys.stderr)
    stack.start()
    try:
        with Node("localizer_record", bus_from_env(group=group)) as node:
            mb.wait_for(node, ("sim", "perception"))
            scans = node.subscribe("scan", Fifo[m.LaserScan](100_000))
            truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](200_000))
            odom = node.subscribe("odom", Fifo[m.Odometry](200_000))
            waypoints = lawnmower(list(route.lanes_y_m), x0_m=route.x_range_m[0],
                                  x1_m=route.x_range_m[1])
            drive(node, waypoints, speed_mps=0.6, turn_radps=1.0, timeout_s=timeout_s)
            scan_list, gt_list, odom_list = scans.drain(), truth.drain(), odom.drain()
    finally:
        stack.stop()
    scan_list = [s for s in scan_list if s.valid]
    width = max(s.ranges.size for s in scan_list)
    ranges = np.full((len(scan_list), width), np.inf, np.float32)
    for i, s in enumerate(scan_list):
        ranges[i, : s.ranges.size] = s.ranges
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path, world=world, scan_stamp=[s.stamp for s in scan_list], scan_ranges=ranges,
        scan_angle_min=[s.angle_min_rad for s in scan_list],
        scan_angle_increment=[s.angle_increment_rad for s in scan_list],
        scan_range_max=[s.range_max_m for s in scan_list],
        odom=[(o.stamp, o.x_m, o.y_m, o.yaw_rad) for o in odom_list],
        truth=[(g.stamp, g.x_m, g.y_m, g.yaw_rad) for g in gt_list])
    print(f"recorded {len(scan_list)} scans, {len(odom_list)} odometry, {len(gt_list)} ground "
          f"truth samples to {path}")


@dataclasses.dataclass(frozen=True)
class Recording:
    world: str
    scans: list[m.LaserScan]
    odom: np.ndarray  # (N, 4) stamp, x, y, yaw
    truth: np.ndarray  # (N, 4)

    @classmethod
    def load(cls, path: str) -> Recording:
        d = np.load(path)
        scans = [m.LaserScan(stamp=float(t), ranges=r, angle_min_rad=float(a0),
                             angle_increment_rad=float(da), range_max_m=float(rm))
                 for t, r, a0, da, rm in zip(d["scan_stamp"], d["scan_ranges"],
                                             d["scan_angle_min"], d["scan_angle_increment"],
                                             d["scan_range_max"], strict=True)]
        return cls(str(d["world"]), scans, d["odom"], d["truth"])


def replay(rec: Recording, cfg: LocalizerConfig, pf_cfg: AmclConfig | None = None, *,
           scan_range_m: float | None = None) -> LocalizationErrors:
    """Feed the recording through the amcl localizer (initial pose from ``cfg``);
    ``scan_range_m`` crops the scans again. Every pose at every odometry sample is scored."""
    from services.localizer.amcl import AmclInputError  # noqa: I001
    from services.localizer.amcl_node import AmclLocalizer

    loc = AmclLocalizer(_world_map(rec.world), cfg, pf_cfg)
    loc.set_pose(np.array([cfg.initial_x_m, cfg.initial_y_m, cfg.initial_yaw_rad]),
                 loc.initial_covariance)
    errors = LocalizationErrors()
    for t, x, y, yaw in rec.truth:
        errors.add_truth(m.GroundTruth(stamp=float(t), x_m=float(x), y_m=float(y),
                                       yaw_rad=float(yaw)))
    odom_i = 0
    for scan in rec.scans:
        if scan_range_m is not None:
            scan = dataclasses.replace(
                scan, ranges=np.where(scan.ranges < scan_range_m, scan.ranges, np.inf
                                      ).astype(np.float32), range_max_m=scan_range_m)
        while odom_i < len(rec.odom) and rec.odom[odom_i, 0] <= scan.stamp:
            t, x, y, yaw = rec.odom[odom_i]
            loc.add_odometry(m.Odometry(stamp=float(t), x_m=float(x), y_m=float(y),
                                        yaw_rad=float(yaw)))
            odom_i += 1
            pose = loc.pose_at_latest_odom()
            if pose is not None:
                errors.add_pose(pose)
        try:
            loc.on_scan(scan)
        except AmclInputError:  # e.g. a scan before the first odometry: the service drops it
            continue
    return errors


def _world_map(world: str):
    from services.sim.maps import build_map
    from services.sim.world import load_world

    return build_map(load_world(world))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("world")
    rec.add_argument("path")
    rec.add_argument("--scan-range-m", type=float, default=30.0)
    rec.add_argument("--seed", type=int, default=0)
    rec.add_argument("--timeout-s", type=float, default=900.0, help="sim seconds")
    rep = sub.add_parser("replay")
    rep.add_argument("path")
    rep.add_argument("--scan-range-m", type=float, default=5.0)
    rep.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                     help="LocalizerConfig option, e.g. amcl_max_beams=120 (repeatable)")
    args = parser.parse_args(argv)
    if args.cmd == "record":
        record(args.world, args.path, scan_range_m=args.scan_range_m, seed=args.seed,
               timeout_s=args.timeout_s)
        return 0
    recording = Recording.load(args.path)
    cfg, pf_cfg = config_for(recording.world, args.set)
    summary = replay(recording, cfg, pf_cfg, scan_range_m=args.scan_range_m).summary()
    print(json.dumps(summary))
    return 0


def config_for(world: str, settings: list[str]) -> tuple[LocalizerConfig, AmclConfig]:
    """Configs of the amcl method at the world's start, with OPTION=VALUE overrides: a
    LocalizerConfig field, or ``pf.<AmclConfig field>`` for the particle filter itself."""
    from services.sim.world import load_world

    x, y, yaw = load_world(world).start
    values: dict[str, object] = {"method": "amcl", "initial_x_m": x, "initial_y_m": y,
                                 "initial_yaw_rad": yaw}
    pf_values: dict[str, object] = {}
    for kv in settings:
        name, value = kv.split("=", 1)
        if name.startswith("pf."):
            pf_values[name[3:]] = _parse(AmclConfig, name[3:], value)
        else:
            values[name] = _parse(LocalizerConfig, name, value)
    cfg = LocalizerConfig(**values)  # type: ignore[arg-type]
    return cfg, dataclasses.replace(cfg.amcl(), **pf_values)  # type: ignore[arg-type]


def _parse(cls: type, name: str, value: str) -> object:
    kinds = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    if name not in kinds:
        raise SystemExit(f"replay: {cls.__name__} has no option {name!r}")
    kind = kinds[name]
    if kind == "bool":
        return value.lower() in ("1", "true", "yes")
    if kind == "int":
        return int(value)
    return float(value) if kind == "float" else value


if __name__ == "__main__":
    sys.exit(main())
