"""Benchmark of the AMCL-class particle filter: update time, accuracy, kidnapped-robot recovery.

Run: ``python -m bench.localizer [--repeats N] [--seed S]``.
1. Median ms per filter update (motion + sensor model + resampling) at 500 particles × 60 beams
   and 2000 × 120 (targets ≤ 5 ms and ≤ 20 ms); KLD trimming is disabled for the timing so the
   particle count stays fixed.
2. Accuracy on a synthetic 6 m × 6 m room: boustrophedon drive at 0.5 m/s with on-the-spot
   turns, odometry that over-reports every turn by 3–6 % (3–5° per 90° turn) and 1 % in
   distance, 720-beam scans with 1 cm noise, initial guess off by (0.3 m, −0.2 m, 6°).
   Errors are of the pose published at every scan (10 Hz), after the first 5 s.
3. Kidnapped robot, recovery on: at t = 20, 30, 40, 50 s the robot is teleported ~3 m back to
   an earlier stretch of its path; the wheels do not notice. Recovery time = sim seconds until
   the error falls below 0.2 m and stays there for 2 s.
Live stack (``bench/localizer_mission.py``; ``covnav bench localizer --drive --mission
--out docs/results_localizer.md``): a lawnmower drive steered on ground truth and full coverage
missions, amcl beside the odometry-only baseline (and ground_truth for the mission's coverage).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from bench.fixtures import localizer as syn
from services.localizer.amcl import AmclConfig, ParticleFilter
from services.localizer.config import PLAIN_AMCL_PROFILE, LocalizerConfig, plain_amcl

DT_S = 0.1
LANES_Y_M = (1.0, 1.8, 2.6, 3.4, 4.2)
KIDNAP_TIMES_S = (20.0, 30.0, 40.0, 50.0)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="covnav bench localizer",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="timed filter updates (median)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the accuracy, kidnap and mission runs")
    parser.add_argument("--drive", action="store_true",
                        help="live stack: lawnmower drive on ground truth, per localizer method")
    parser.add_argument("--mission", action="store_true",
                        help="live stack: full coverage missions (covnav demo) per method")
    parser.add_argument("--methods", default="amcl,odometry", help="localizer methods for --drive")
    parser.add_argument("--mission-methods", default="amcl,ground_truth",
                        help="localizer methods for --mission (ground_truth: the coverage reference)")
    parser.add_argument("--world", default="indoor_square",
                        help="live stack: world(s), comma-separated (indoor_square, outdoor_open)")
    parser.add_argument("--timeout", type=float, default=900.0, help="wall seconds per mission")
    parser.add_argument("--sections", type=int, default=1, help="mission: coverage sections")
    parser.add_argument("--drive-timeout", type=float, default=900.0, help="sim seconds per drive")
    parser.add_argument("--kidnap", action="store_true",
                        help="live stack: teleport the driving robot, time amcl's recovery")
    parser.add_argument("--kidnap-period", type=float, default=30.0, help="sim s between kidnaps")
    parser.add_argument("--kidnap-distance", type=float, default=3.0, help="teleport distance [m]")
    parser.add_argument("--plain-amcl", action="store_true",
                        help="plain AMCL (uniform injection, no evidence gate; the defaults "
                             "before the gate): the service's defaults with PLAIN_AMCL_PROFILE, on "
                             "the live stack and offline")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                        help="live stack: extra service env override (repeatable)")
    parser.add_argument("--out", default="", help="also write the results here (markdown)")
    args = parser.parse_args(argv)
    if args.drive or args.mission or args.kidnap:
        live_report(args, argv)
        return
    occ = syn.room_map()
    for n_particles, n_beams in ((500, 60), (2000, 120)):
        ms = time_update_ms(occ, n_particles=n_particles, n_beams=n_beams, repeats=args.repeats)
        print(f"update time  {n_particles:>4} particles x {n_beams:>3} beams: median {ms:.2f} ms")
    truth = syn.lawnmower_truth(LANES_Y_M, x_range_m=(1.0, 4.6), speed_mps=0.5,
                                turn_rate_radps=0.8, dt_s=DT_S)  # fmt: skip
    # the filter as the service runs it (recovery on), or plain AMCL with --plain-amcl
    service = LocalizerConfig()
    cfg = (plain_amcl(service) if args.plain_amcl else service).amcl()
    print("filter config: the localizer service's defaults"
          + (" with PLAIN_AMCL_PROFILE (plain AMCL recovery)" if args.plain_amcl else ""))
    report_accuracy(occ, truth, cfg, seed=args.seed)
    report_kidnapping(occ, truth, cfg, seed=args.seed)
    report_global(occ, truth, seed=args.seed)


def live_report(args: argparse.Namespace, argv: list[str] | None) -> None:
    """--drive / --mission: run the stack per world and method, print markdown, optionally save
    (``--out``: the file keeps one section per world; this run replaces its worlds' sections)."""
    from bench import localizer_mission as mb

    methods = [m for m in args.methods.split(",") if m]
    mission_methods = [m for m in args.mission_methods.split(",") if m]
    extra_env = {**(PLAIN_AMCL_PROFILE if args.plain_amcl else {}),
                 **dict(kv.split("=", 1) for kv in args.env)}
    command = "covnav bench localizer " + " ".join(argv if argv is not None else sys.argv[1:])
    texts = {}
    for world in [w for w in args.world.split(",") if w]:
        if world not in mb.WORLDS:
            raise SystemExit(f"bench localizer: no drive route for world {world!r} "
                             f"(known: {', '.join(mb.WORLDS)})")
        sections = [f"{WORLD_HEADER}{world})", "", f"Command: `{command}`", ""]
        if args.drive:
            rows = [mb.run_drive(m, world=world, speed="max", timeout_s=args.drive_timeout,
                                 seed=args.seed, extra_env=extra_env) for m in methods]
            sections += ["## Lawnmower drive, steered on ground truth", "",
                         mb.table(rows, mb.DRIVE_COLUMNS), ""]
        if args.mission:
            rows = [mb.run_mission(m, world=world, timeout_s=args.timeout, seed=args.seed,
                                   sections=args.sections, extra_env=extra_env)
                    for m in mission_methods]
            sections += [f"## Coverage mission (covnav demo, {args.sections} section(s), "
                         f"timeout {args.timeout:.0f} s wall)", "",
                         mb.table(rows, mb.MISSION_COLUMNS), ""]
        if args.kidnap:
            sections += kidnap_section(world, args, extra_env)
        texts[world] = "\n".join(sections)
        print(texts[world], flush=True)
    if args.out:
        write_sections(args.out, texts)


WORLD_HEADER = "# Localizer on the live stack ("
RECOVER_WITHIN_S = 10.0


def kidnap_section(world: str, args: argparse.Namespace, extra_env: dict[str, str]) -> list[str]:
    from bench import localizer_kidnap as kb
    from bench import localizer_mission as mb

    runs, filtered = kb.run_kidnap(world=world, seed=args.seed, period_s=args.kidnap_period,
                         distance_m=args.kidnap_distance, timeout_s=args.drive_timeout,
                         extra_env=extra_env)
    rows = [k.row() for k in runs]
    held = [k.held_below_s for k in runs]
    ok = [h for h in held if h is not None and h <= RECOVER_WITHIN_S]
    med = f"{np.median(ok):.1f} s" if ok else "-"
    summary = (f"recovered (< 0.2 m, held 2 s) within {RECOVER_WITHIN_S:.0f} s sim: "
               f"**{len(ok)}/{len(runs)}**; median time to recover {med}, max "
               f"{max(ok) if ok else '-'} s; not recovered within their window: "
               f"{sum(h is None for h in held)}; scans filtered {filtered:.1%} (paced)")
    columns = ("t_s", "jump_m", "turn_deg", "err_before_m", "first_below_s", "held_below_s",
               "window_s")
    return [f"## Kidnapped robot (sim teleport every {args.kidnap_period:.0f} s sim, "
            f"{args.kidnap_distance:.1f} m back along the lane, recovery on)", "",
            mb.table(rows, columns), "", summary, ""]


def write_sections(path: str, texts: dict[str, str]) -> None:
    """Replace (or append) the per-world sections of ``path``; keep everything else."""
    try:
        with open(path) as f:
            old = f.read()
    except FileNotFoundError:
        old = ""
    parts = old.split(WORLD_HEADER)
    head, kept = parts[0], {}
    for part in parts[1:]:
        kept[part.split(")", 1)[0]] = WORLD_HEADER + part
    kept.update({w: t.rstrip("\n") + "\n\n" for w, t in texts.items()})
    with open(path, "w") as f:
        f.write(head + "".join(kept.values()))


def time_update_ms(occ, *, n_particles: int, n_beams: int, repeats: int) -> float:
    cfg = AmclConfig(min_particles=n_particles, max_particles=n_particles, max_beams=n_beams,
                     update_min_d_m=0.0, update_min_a_rad=0.0)  # fmt: skip
    rng = np.random.default_rng(0)
    pf = ParticleFilter(occ, cfg, rng)
    pose = np.array([2.0, 1.5, 0.3])
    pf.initialise(pose, np.diag([0.05, 0.05, 0.01]))
    points = syn.scan_points(occ, pose, n_beams=720, max_range_m=5.0, range_noise_m=0.01, rng=rng)
    samples = []
    for i in range(repeats + 1):
        odom = np.array([0.01 * i, 0.0, 0.0])
        start = time.perf_counter()
        pf.update(odom, points, stamp=i * DT_S)
        samples.append(time.perf_counter() - start)
    return 1e3 * float(np.median(samples[1:]))


def report_accuracy(occ, truth: np.ndarray, cfg: AmclConfig, *, seed: int) -> None:
    rng = np.random.default_rng(seed)
    odom = syn.simulate_odometry(truth, noise=syn.OdometryNoiseModel(), rng=rng)
    pf = ParticleFilter(occ, cfg, np.random.default_rng(seed + 1))
    pf.initialise(truth[0] + [0.3, -0.2, 0.1], np.diag([0.5**2, 0.5**2, (np.pi / 12) ** 2]))
    res = syn.run_filter(pf, occ, truth, odom, dt_s=DT_S, n_beams=720, rng=rng)
    s = res.stamps_s >= 5.0
    err, yaw = res.position_error_m[s], np.degrees(res.yaw_error_rad[s])
    print(f"accuracy ({truth.shape[0] * DT_S:.0f} s sim, {res.n_updates} filter updates): "
          f"position mean {err.mean():.3f} m  p95 {np.percentile(err, 95):.3f} m  "
          f"max {err.max():.3f} m  yaw mean {yaw.mean():.2f} deg")  # fmt: skip
    print(f"odometry only: position drift mean {res.odom_position_error_m[s].mean():.3f} m  "
          f"final {res.odom_position_error_m[-1]:.3f} m  yaw mean "
          f"{np.degrees(res.odom_yaw_error_rad[s]).mean():.2f} deg")  # fmt: skip


def report_kidnapping(occ, truth: np.ndarray, cfg: AmclConfig, *, seed: int) -> None:
    """Teleports at several times, each to the earlier trajectory pose closest to 3 m away."""
    for kidnap_s in KIDNAP_TIMES_S:
        kidnap_i = int(kidnap_s / DT_S)
        dist = np.hypot(*(truth[: kidnap_i - 50, :2] - truth[kidnap_i, :2]).T)
        land_j = int(np.argmin(np.abs(dist - 3.0)))
        kidnapped = np.vstack([truth[:kidnap_i], truth[land_j:]])
        rng = np.random.default_rng(seed)
        odom = syn.simulate_odometry(
            kidnapped, noise=syn.OdometryNoiseModel(), rng=rng, jumps=frozenset({kidnap_i})
        )
        pf = ParticleFilter(occ, cfg, np.random.default_rng(seed))
        pf.initialise(kidnapped[0], np.diag([0.1**2, 0.1**2, 0.05**2]))
        res = syn.run_filter(pf, occ, kidnapped, odom, dt_s=DT_S, n_beams=720, rng=rng)
        errors = res.position_error_m[kidnap_i:]
        recovered = _time_to_hold(errors, below_m=0.2, hold_steps=20)
        when = "never" if recovered is None else f"{recovered * DT_S:.1f} s"
        print(f"kidnapped {dist[land_j]:.2f} m at t = {kidnap_s:.0f} s: below 0.2 m (held 2 s) "
              f"after {when} of {errors.size * DT_S:.0f} s; final {errors[-1]:.2f} m")  # fmt: skip


GLOBAL_STARTS_S = tuple(float(t) for t in range(0, 45, 3))  # 15 trials
GLOBAL_RUN_S = 15.0


def report_global(occ, truth: np.ndarray, *, seed: int) -> None:
    """Global localisation from each of GLOBAL_STARTS_S along the drive, plain (AMCL: uniform
    particles) and with scored candidates; success = below 0.2 m for the last 2 s of the run."""
    variants = {"uniform (AMCL)": AmclConfig(),
                "scored candidates": AmclConfig(global_candidates=100_000,
                                                injection_candidates=100)}
    for name, cfg in variants.items():
        times = global_trials(occ, truth, cfg, seed=seed)
        ok = [t for t in times if t is not None]
        med = f"median {np.median(ok):.1f} s" if ok else ""
        print(f"global localisation, {name}: {len(ok)}/{len(times)} converged within "
              f"{GLOBAL_RUN_S:.0f} s {med}")


def global_trials(occ, truth: np.ndarray, cfg: AmclConfig, *, seed: int) -> list[float | None]:
    """Per start: sim seconds until the error stays below 0.2 m to the run's end (None: not)."""
    out: list[float | None] = []
    n = int(GLOBAL_RUN_S / DT_S)
    for k, start_s in enumerate(GLOBAL_STARTS_S):
        i0 = int(start_s / DT_S)
        piece = truth[i0 : i0 + n]
        rng = np.random.default_rng(seed + 100 + k)
        odom = syn.simulate_odometry(piece, noise=syn.OdometryNoiseModel(), rng=rng)
        pf = ParticleFilter(occ, cfg, np.random.default_rng(seed + 200 + k))
        pf.global_localise()
        res = syn.run_filter(pf, occ, piece, odom, dt_s=DT_S, n_beams=720, rng=rng)
        err = res.position_error_m
        bad = np.flatnonzero(~(err < 0.2))
        held_from = 0 if bad.size == 0 else int(bad[-1]) + 1
        out.append(held_from * DT_S if held_from <= err.size - 20 else None)
    return out


def _time_to_hold(errors_m: np.ndarray, *, below_m: float, hold_steps: int) -> int | None:
    """First index from which ``hold_steps`` consecutive errors stay below ``below_m``."""
    ok = errors_m < below_m
    for i in range(ok.size - hold_steps + 1):
        if ok[i : i + hold_steps].all():
            return i
    return None


if __name__ == "__main__":
    main()
