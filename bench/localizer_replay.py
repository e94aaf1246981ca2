"""Record a live drive once, replay it through the amcl localizer offline, many times.

``record``: sim + perception run (private Zenoh group), the robot is steered on ground truth
along the world's lawnmower route (``localizer_mission.WORLDS``), and every scan, odometry and
ground-truth message is saved to an ``.npz``. Perception's radial crop can be raised for the
recording (``--scan-range-m``); the replay crops again to the localizer's range, so one recording
serves every range up to it. ``replay``: the bus-free ``AmclLocalizer`` is fed the messages in
stamp order (odometry before the scan of the same stamp, as the service does) and scored against
ground truth with ``common.loc_eval`` — the same numbers the live drive gives, without the
processes, in seconds, and identical for the same seed.

Run: ``python -m bench.localizer_replay record outdoor_open out/loc/outdoor.npz``;
``python -m bench.localizer_replay replay out/loc/outdoor.npz --set amcl_max_beams=120``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from common import messages as m
from common.loc_eval import LocalizationErrors
from services.localizer.amcl import AmclConfig
from services.localizer.amcl.pose2d import compose, invert
from services.localizer.config import LocalizerConfig


def record(world: str, path: str, *, scan_range_m: float, seed: int, timeout_s: float) -> None:
    from bench import localizer_mission as mb
    from bench.localizer_drive import drive, lawnmower
    from common.bus import Fifo, Node, bus_from_env
    from common.demo import private_group
    from common.launcher import Stack, load_compose

    route = mb.WORLDS[world]
    group = private_group()
    env = {"COVNAV_ZENOH_GROUP": group, "COVNAV_SIM_WORLD": world, "COVNAV_SIM_SPEED": "max",
           "COVNAV_SIM_SEED": str(seed), "COVNAV_PERCEPTION_MAX_RANGE_M": str(scan_range_m),
           "COVNAV_SIM_CHECKPOINT_PATH": ""}  # each recording starts at the world's start
    specs = [s for s in load_compose() if s.name in ("sim", "perception")]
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
    _save(path, world, scan_list, odom_list, gt_list)


def record_mission(world: str, path: str, *, localizer: str, seed: int, timeout_s: float,
                   env: dict[str, str] | None = None) -> dict:
    """Record a full coverage mission (``covnav demo --localizer <localizer>``): a listener in
    the demo's Zenoh group saves every scan, odometry and ground-truth message, so the filter
    can be replayed offline over a real mission's trajectory (on-the-spot turns near the
    walls), not only over the lawnmower drive. Returns the demo's summary."""
    import threading

    from common.bus import Fifo, Node, bus_from_env
    from common.demo import DemoOptions, private_group, run_demo

    group = private_group()
    got: dict[str, list] = {"scan": [], "odom": [], "ground_truth": []}
    stop = threading.Event()

    def listen() -> None:
        with Node("localizer_record_mission", bus_from_env(group=group)) as node:
            subs: dict[str, Fifo] = {
                "scan": node.subscribe("scan", Fifo[m.LaserScan](100_000)),
                "odom": node.subscribe("odom", Fifo[m.Odometry](200_000)),
                "ground_truth": node.subscribe("ground_truth", Fifo[m.GroundTruth](200_000))}
            while True:
                stopping = stop.wait(0.5)
                for key, sub in subs.items():
                    got[key] += sub.drain()
                if stopping:
                    return

    thread = threading.Thread(target=listen, daemon=True)
    thread.start()
    try:
        summary = run_demo(DemoOptions(world=world, localizer=localizer, timeout_s=timeout_s,
                                       seed=seed, group=group, env=dict(env or {})))
    finally:
        stop.set()
        thread.join(timeout=10.0)
    _save(path, world, got["scan"], got["odom"], got["ground_truth"])
    return summary


def _save(path: str, world: str, scan_list: list, odom_list: list, gt_list: list) -> None:
    scan_list = sorted((s for s in scan_list if s.valid), key=lambda s: s.stamp)
    odom_list = sorted(odom_list, key=lambda o: o.stamp)
    gt_list = sorted(gt_list, key=lambda g: g.stamp)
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
           scan_range_m: float | None = None, window_s: tuple[float, float] | None = None,
           kidnaps: tuple[tuple[float, float, float], ...] = (),
           trace: list[tuple] | None = None) -> LocalizationErrors:
    """Feed the recording through the amcl localizer (initial pose from ``cfg``, global
    localisation without one);
    ``scan_range_m`` crops the scans again. Every pose at every odometry sample is scored.
    ``kidnaps``: (stamp, distance_m, turn_rad) — from that stamp on, odometry is moved rigidly so
    that it jumps ``distance_m`` back along its heading and turns by ``turn_rad``: the filter's
    belief is carried that far off the truth with its likelihood averages intact, which is what
    a teleport does to it (the robot moves, the wheels do not notice). ``trace``: gets one
    (RecoveryStats, estimate x, y, yaw) per resampling (w_slow / w_fast, injection, gate)."""
    from services.localizer.amcl import AmclInputError  # noqa: I001
    from services.localizer.amcl_node import AmclLocalizer

    loc = AmclLocalizer(_world_map(rec.world), cfg, pf_cfg)
    if cfg.start_global or not cfg.initial_pose:
        loc.global_localise()
    else:
        loc.set_pose(np.array(cfg.initial_pose, dtype=float), loc.initial_covariance)
    errors = LocalizationErrors()
    for t, x, y, yaw in rec.truth:
        errors.add_truth(m.GroundTruth(stamp=float(t), x_m=float(x), y_m=float(y),
                                       yaw_rad=float(yaw)))
    odom_i, shift, pending = 0, np.zeros(3), sorted(kidnaps)
    t0, t1 = window_s if window_s is not None else (-np.inf, np.inf)
    while odom_i < len(rec.odom) and rec.odom[odom_i, 0] < t0 - 1.0:
        odom_i += 1
    for scan in rec.scans:
        if not t0 <= scan.stamp <= t1:
            continue
        if scan_range_m is not None:
            scan = dataclasses.replace(
                scan, ranges=np.where(scan.ranges < scan_range_m, scan.ranges, np.inf
                                      ).astype(np.float32), range_max_m=scan_range_m)
        while odom_i < len(rec.odom) and rec.odom[odom_i, 0] <= scan.stamp:
            t, x, y, yaw = rec.odom[odom_i]
            if pending and t >= pending[0][0]:
                _, back_m, turn = pending.pop(0)
                now = compose(shift, np.array([x, y, yaw]))
                jumped = compose(now, np.array([-back_m, 0.0, turn]))
                shift = compose(jumped, compose(invert(now), shift))
            x, y, yaw = compose(shift, np.array([x, y, yaw]))
            loc.add_odometry(m.Odometry(stamp=float(t), x_m=float(x), y_m=float(y),
                                        yaw_rad=float(yaw)))
            odom_i += 1
            pose = loc.pose_at_latest_odom()
            if pose is not None:
                errors.add_pose(pose)
        before = loc.last_recovery
        try:
            out = loc.on_scan(scan)
        except AmclInputError:  # e.g. a scan before the first odometry: the service drops it
            continue
        if trace is not None and (rec_stats := loc.last_recovery) is not before:
            trace.append((rec_stats, out.pose.x_m, out.pose.y_m, out.pose.yaw_rad))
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
    recm = sub.add_parser("record-mission", help="record a covnav demo coverage mission")
    recm.add_argument("world")
    recm.add_argument("path")
    recm.add_argument("--localizer", default="amcl")
    recm.add_argument("--seed", type=int, default=0)
    recm.add_argument("--timeout-s", type=float, default=1800.0, help="wall seconds")
    recm.add_argument("--env", action="append", default=[], metavar="KEY=VALUE")
    rep = sub.add_parser("replay")
    rep.add_argument("path")
    rep.add_argument("--scan-range-m", type=float, default=5.0)
    rep.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                     help="LocalizerConfig option, e.g. amcl_max_beams=120, or pf.<AmclConfig "
                          "field> (repeatable)")
    rep.add_argument("--global-every", type=float, default=0.0,
                     help="global localisation trials starting every S sim s, 20 s each")
    rep.add_argument("--kidnap-every", type=float, default=0.0,
                     help="sim s between kidnaps (odometry jumps 3 m back, turns 0/90/180/-90)")
    rep.add_argument("--trace", default="", metavar="CSV",
                     help="write the recovery at every resampling (w_slow, w_fast, p_random, "
                          "drawn / injected particles, gate log-likelihoods, error) here")
    args = parser.parse_args(argv)
    if args.cmd == "record":
        record(args.world, args.path, scan_range_m=args.scan_range_m, seed=args.seed,
               timeout_s=args.timeout_s)
        return 0
    if args.cmd == "record-mission":
        print(json.dumps(record_mission(args.world, args.path, localizer=args.localizer,
                                        seed=args.seed, timeout_s=args.timeout_s,
                                        env=dict(kv.split("=", 1) for kv in args.env))))
        return 0
    recording = Recording.load(args.path)
    cfg, pf_cfg = config_for(recording.world, args.set)
    if args.global_every > 0:
        print(json.dumps(global_trials(recording, cfg, pf_cfg, every_s=args.global_every,
                                       scan_range_m=args.scan_range_m)))
        return 0
    kidnaps = kidnap_schedule(recording, args.kidnap_every) if args.kidnap_every > 0 else ()
    trace: list[tuple] | None = [] if args.trace else None
    errors = replay(recording, cfg, pf_cfg, scan_range_m=args.scan_range_m, kidnaps=kidnaps,
                    trace=trace)
    if trace is not None:
        write_trace(args.trace, trace, recording)
    if not kidnaps:
        print(json.dumps(errors.summary()))
        return 0
    times = recovery_times(errors, [k[0] for k in kidnaps], below_m=0.2, hold_s=2.0)
    within = [t for t in times if t is not None and t <= 10.0]
    print(json.dumps({"kidnaps": len(times), "recovered_within_10s": len(within),
                      "median_s": float(np.median(within)) if within else None,
                      "times_s": [None if t is None else round(t, 2) for t in times]}))
    return 0


def write_trace(path: str, trace: list[tuple], rec: Recording) -> None:
    """The recovery trace as CSV, with the estimate's error against the nearest ground truth."""
    t = rec.truth[:, 0]
    lines = ["stamp,w_slow,w_fast,p_random,drawn,injected,trickled,best_ll,candidate_ll,err_m"]
    for st, x, y, _yaw in trace:
        i = min(int(np.searchsorted(t, st.stamp)), len(t) - 1)
        err = math.hypot(x - rec.truth[i, 1], y - rec.truth[i, 2])
        lines.append(f"{st.stamp:.2f},{st.w_slow:.4f},{st.w_fast:.4f},{st.p_random:.3f},"
                     f"{st.drawn},{st.injected},{st.trickled},{st.best_ll:.3f},"
                     f"{st.candidate_ll:.3f},{err:.3f}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + "\n")
    n_inj = sum(1 for st, *_ in trace if st.injected)
    print(f"trace: {len(trace)} resamplings, {n_inj} with injection, to {path}", file=sys.stderr)


GLOBAL_RUN_S = 20.0


def global_trials(rec: Recording, cfg: LocalizerConfig, pf_cfg: AmclConfig, *, every_s: float,
                  scan_range_m: float) -> dict:
    """Global localisation started every ``every_s`` along the recording, GLOBAL_RUN_S each:
    converged = below 0.2 m from some time on to the trial's end (held >= 2 s)."""
    cfg = dataclasses.replace(cfg, start_global=True)
    t_first, t_last = rec.scans[0].stamp, rec.scans[-1].stamp
    times: list[float | None] = []
    for t0 in np.arange(t_first + 1.0, t_last - GLOBAL_RUN_S, every_s):
        errors = replay(rec, cfg, pf_cfg, scan_range_m=scan_range_m,
                        window_s=(float(t0), float(t0) + GLOBAL_RUN_S))
        poses = np.array(errors._poses).reshape(-1, 4)
        pos, _ = errors.pose_errors()
        stamps = poses[: pos.size, 0]
        bad = np.flatnonzero(~(pos < 0.2))
        first_good = int(bad[-1]) + 1 if bad.size else 0  # below 0.2 m from here to the end
        held_from = float(stamps[first_good]) if first_good < pos.size else math.inf
        ok = float(stamps[-1]) - held_from >= 2.0 if pos.size else False
        times.append(round(held_from - float(t0), 2) if ok else None)
    return {"trials": len(times), "converged": sum(t is not None for t in times),
            "times_s": times}


KIDNAP_TURNS_RAD = (0.0, np.pi / 2, np.pi, -np.pi / 2)


def kidnap_schedule(rec: Recording, every_s: float) -> tuple[tuple[float, float, float], ...]:
    """Kidnaps every ``every_s`` from the first scan on: 3 m back, turns cycling 0/90/180/-90°."""
    t0, t1 = rec.scans[0].stamp, rec.scans[-1].stamp
    stamps = np.arange(t0 + every_s, t1 - 5.0, every_s)
    return tuple((float(t), 3.0, KIDNAP_TURNS_RAD[i % 4]) for i, t in enumerate(stamps))


def recovery_times(errors: LocalizationErrors, kidnap_stamps: list[float], *, below_m: float,
                   hold_s: float) -> list[float | None]:
    """Sim seconds from each kidnap until the error is below ``below_m`` and stays there for
    ``hold_s`` (before the next kidnap); None when it does not."""
    poses = np.array(errors._poses).reshape(-1, 4)
    pos, _ = errors.pose_errors()
    stamps = poses[: pos.size, 0]
    ends = kidnap_stamps[1:] + [float(stamps[-1])]
    out: list[float | None] = []
    for t_k, t_end in zip(kidnap_stamps, ends, strict=True):
        sel = (stamps > t_k) & (stamps < t_end)
        s, ok = stamps[sel], pos[sel] < below_m
        found = None
        for i in np.flatnonzero(ok):
            window = (s >= s[i]) & (s <= s[i] + hold_s)
            if s[-1] >= s[i] + hold_s and ok[window].all():
                found = float(s[i] - t_k)
                break
        out.append(found)
    return out


def config_for(world: str, settings: list[str]) -> tuple[LocalizerConfig, AmclConfig]:
    """Configs of the amcl method at the world's start, with OPTION=VALUE overrides: a
    LocalizerConfig field, or ``pf.<AmclConfig field>`` for the particle filter itself."""
    from services.sim.world import load_world

    x, y, yaw = load_world(world).start
    values: dict[str, object] = {"method": "amcl", "initial_pose": (x, y, yaw)}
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
