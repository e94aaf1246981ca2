"""``covnav demo``: bring the stack up from compose.yaml, run one coverage mission over the whole
area of interest, stop everything, and report what happened, measured on ground truth.

It is ``covnav up`` (the same compose services, on a private Zenoh group and private state files)
plus ``covnav mission start --follow`` (the mission is started and followed by the functions of
``common/mission_cli.py``) plus the evaluation below.

The demo is an evaluator beside the stack: it sweeps the robot's real footprint along the
ground-truth stream itself (the tracker's figure comes from the localizer's pose and is reported
beside it), and counts collisions and path length from the simulator. In a world that differs
from the map (``--scenario``) it also judges coverage against the true world: the simulator's
``true_world`` stream says where the obstacles the map lacks stand, and ground blocked all along
does not count (common/true_world.py); the clearance to every object comes from the simulator's
ground truth.
"""

from __future__ import annotations

import json
import math
import random
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import messages as m
from common import viewer
from common.bus import Fifo, Latest, Node, bus_from_env
from common.footprint import reachable_band_mask
from common.launcher import Stack, load_compose
from common.loc_eval import LocalizationErrors
from common.mapclient import KnownMap, fetch_map
from common.mission_cli import (
    MissionOptions,
    Reporter,
    follow,
    mission_area,
    mission_command,
    new_mission_id,
    start,
)
from common.robot import PANTHER
from common.true_world import TrueFree
from services.coverage_tracker.tracker import CoverageTrack, covered_fraction
from services.executive.config import ExecutiveConfig
from services.local_planner.limits import max_speed_mps

NAVIGATIONS = ("none", "costmap")  # --navigation: costmap runs compose's 'navigation' profile
SERVICES_UP_TIMEOUT_S = 60.0
COVERAGE_SAMPLE_S = 2.0  # sim seconds between (time, coverage) samples of the coverage curve
TRAJECTORY_SAMPLE_S = 0.1  # sim seconds between kept ground-truth positions (for figures)


@dataclass(frozen=True)
class DemoOptions:
    world: str = "indoor_square"
    algorithm: str = "boustrophedon"
    sections: int = 1
    speed: str = "max"
    local_planner: str = "dwa"
    localizer: str = "amcl"
    record: str | None = None
    view: bool = False  # a live viewer, spawned before the stack, that the recorder streams to
    timeout_s: float = 900.0
    compose: str | None = None  # compose file; None: the one installed with covnav
    seed: int = 0
    quiet: bool = True
    virtual_boundary: bool = True
    execution: str = ""  # waypoints | continuous; "" = the executive's default
    region: tuple[tuple[float, float], ...] = ()  # area-of-interest polygon; () = the world's
    group: str = ""  # Zenoh multicast group of the stack; "" = a private one
    scenario: str | None = None  # obstacle events: a bundled scenario's name or a yaml path
    navigation: str = "none"  # none | costmap (NAVIGATIONS)
    max_speed_mps: float = 0.0  # the mission's speed limit; 0 = the world's
    env: dict[str, str] = field(default_factory=dict)  # more COVNAV_* overrides for the services


@dataclass
class Evaluator:
    """Ground-truth bookkeeping while the mission runs."""

    known: KnownMap
    poses: Fifo | None = None  # the localizer's pose stream, scored against ground truth
    track: CoverageTrack = field(init=False)
    loc: LocalizationErrors = field(default_factory=LocalizationErrors)
    path_length_m: float = 0.0
    turned_rad: float = 0.0  # θ_T of the driven trajectory: the heading changes summed
    collisions: int = 0
    last: m.GroundTruth | None = None
    outside_samples: int = 0
    samples: int = 0
    min_clearance_m: float = math.inf
    min_clearance_unmapped_m: float = math.inf
    true_free: TrueFree = field(init=False)
    goals: Fifo | None = None  # the executive's waypoint goals, to place failed ones
    statuses: Fifo | None = None  # the local planner's goal statuses
    coverage_vs_time: list[tuple[float, float]] = field(default_factory=list)  # (sim s, fraction)
    trajectory: list[tuple[float, float, float]] = field(default_factory=list)  # (sim s, x_m, y_m)
    failed_goals: dict[str, tuple[float, float, str]] = field(default_factory=dict)  # id: x, y, why
    goal_xy: dict[str, tuple[float, float]] = field(default_factory=dict)
    area: np.ndarray = field(init=False)  # free cells of the area of interest: coverage counts these

    def __post_init__(self) -> None:
        self.track = CoverageTrack(self.known.spec, PANTHER, max_jump_m=5.0)
        self.true_free = TrueFree(self.known.spec, below_m=PANTHER.lidar_xyz_m[2])
        self.area = self.known.region & self.known.occupancy.free

    def add(self, gt: m.GroundTruth) -> None:
        if self.last is not None:
            self.path_length_m += math.hypot(gt.x_m - self.last.x_m, gt.y_m - self.last.y_m)
            self.turned_rad += abs(math.remainder(gt.yaw_rad - self.last.yaw_rad, math.tau))
        self.track.add_pose(gt.x_m, gt.y_m, gt.yaw_rad)
        self.collisions = gt.collisions
        self.min_clearance_m = min(self.min_clearance_m, gt.clearance_m)
        self.min_clearance_unmapped_m = min(self.min_clearance_unmapped_m,
                                            gt.clearance_unmapped_m)
        self.samples += 1
        r, c = self.known.spec.world_to_index(gt.x_m, gt.y_m)
        inside = 0 <= r < self.known.region.shape[0] and 0 <= c < self.known.region.shape[1] \
            and self.known.region[r, c]
        self.outside_samples += 0 if inside else 1
        self.last = gt
        self.loc.add_truth(gt)
        for pose in self.poses.drain() if self.poses is not None else ():
            self.loc.add_pose(pose)
        if not self.trajectory or gt.stamp - self.trajectory[-1][0] >= TRAJECTORY_SAMPLE_S:
            self.trajectory.append((gt.stamp, gt.x_m, gt.y_m))
        if not self.coverage_vs_time or gt.stamp - self.coverage_vs_time[-1][0] >= COVERAGE_SAMPLE_S:
            self.sample_coverage(gt.stamp)
        self._note_goals()

    def sample_coverage(self, stamp: float) -> None:
        """One point of the coverage curve: the ground-truth covered share of the area now."""
        self.coverage_vs_time.append((round(stamp, 2),
                                      round(covered_fraction(self.track.covered, self.area), 4)))

    def _note_goals(self) -> None:
        """Where each goal was, and which ended without being reached (any failure reason)."""
        for goal in self.goals.drain() if self.goals is not None else ():
            if not goal.cancel:
                self.goal_xy[goal.goal_id] = (goal.x_m, goal.y_m)
        for status in self.statuses.drain() if self.statuses is not None else ():
            reason = status.failure_reason
            if reason is not m.GoalFailure.NONE and status.goal_id in self.goal_xy:
                self.failed_goals[status.goal_id] = (*self.goal_xy[status.goal_id], reason.value)


def stack_env(opts: DemoOptions) -> dict[str, str]:
    """Env overrides that configure the compose services for this demo. The files a service
    keeps across its restarts (the tracker's state, the executive's and the sim's checkpoints)
    go to a directory of this call's own: a service the launcher restarts during the demo goes on
    from them, a new demo (on the same group too) starts afresh, its robot at the world's
    start."""
    group = opts.group or private_group()
    state_dir = f"out/demo/{group.split(':')[1]}-{uuid.uuid4().hex[:8]}"
    env = {
        "COVNAV_SIM_WORLD": opts.world,
        "COVNAV_SIM_SPEED": opts.speed,
        "COVNAV_SIM_SEED": str(opts.seed),
        "COVNAV_SIM_SCENARIO": opts.scenario or "",
        "COVNAV_LOCAL_PLANNER_PLANNER": opts.local_planner,
        "COVNAV_LOCALIZER_METHOD": opts.localizer,
        "COVNAV_EXECUTIVE_VIRTUAL_BOUNDARY": "true" if opts.virtual_boundary else "false",
        "COVNAV_RECORDER_RRD": opts.record or "",
        "COVNAV_ZENOH_GROUP": group,
        "COVNAV_COVERAGE_TRACKER_STATE_PATH": f"{state_dir}/coverage_state.npz",
        "COVNAV_EXECUTIVE_CHECKPOINT_PATH": f"{state_dir}/executive_checkpoint.json",
        "COVNAV_SIM_CHECKPOINT_PATH": f"{state_dir}/sim_checkpoint.json",
    }
    return {**env, **opts.env}


def check_scenario(scenario: str, world: str) -> None:
    """ValueError when the scenario does not load, was written for another world or does not fit
    in this one (the CLI checks the same at parse time)."""
    from services.sim.scenario import load_scenario, misfit
    from services.sim.world import WorldError, load_world
    try:
        problem = misfit(load_scenario(scenario), load_world(world), world)
    except WorldError as exc:
        raise ValueError(str(exc)) from None
    if problem:
        raise ValueError(f"scenario {scenario}: {problem}")


def private_group() -> str:
    """A multicast scouting group of its own for one stack (see common.bus)."""
    return f"224.0.0.224:{random.Random().randrange(20_000, 60_000)}"


@dataclass(frozen=True)
class MissionResult:
    """A demo's summary and the ground-truth bookkeeping behind it (for figures)."""

    summary: dict
    evaluator: Evaluator


def run_demo(opts: DemoOptions) -> dict:
    """One mission, its summary; ValueError before anything starts when the scenario does not
    load or does not fit the world."""
    return run_mission(opts).summary


def run_mission(opts: DemoOptions) -> MissionResult:
    """``run_demo``, keeping the Evaluator: the covered mask, the area, the trajectory."""
    if opts.scenario:
        check_scenario(opts.scenario, opts.world)
    if opts.navigation not in NAVIGATIONS:
        raise ValueError(f"navigation {opts.navigation!r} is not one of {NAVIGATIONS}")
    profiles = ("navigation",) if opts.navigation == "costmap" else ()
    specs = load_compose(opts.compose, profiles=profiles)
    if not opts.record and not opts.view:
        specs = [s for s in specs if s.name != "recorder"]
    if opts.record:
        Path(opts.record).parent.mkdir(parents=True, exist_ok=True)
    mission_id = new_mission_id("demo")
    env = {**stack_env(opts), "COVNAV_RECORDER_RECORDING_ID": mission_id}
    if opts.view:
        env["COVNAV_RECORDER_CONNECT_URL"] = _live_viewer()
    stack = Stack(specs, env=env, quiet=opts.quiet, log_stream=sys.stderr)
    wall_t0 = time.monotonic()
    stack.start()
    try:
        with Node("demo", bus_from_env(group=env["COVNAV_ZENOH_GROUP"])) as node:
            summary, evaluator = _mission(node, stack, opts, wall_t0, mission_id)
    finally:
        stack.stop()
    summary["wall_time_s"] = round(time.monotonic() - wall_t0, 2)
    summary["services_died"] = stack.unexpected
    summary["service_cpu_s"] = {name: round(s, 2) for name, s in stack.cpu_s.items()}
    return MissionResult(summary, evaluator)


def _live_viewer() -> str:
    """A live viewer for the recorder to stream to (its URL); ViewerError, a RuntimeError, when
    it cannot start: before anything else has."""
    proc, url = viewer.spawn()
    print(f"demo: live viewer (pid {proc.pid}) at {url}; the recorder streams to it",
          file=sys.stderr, flush=True)
    return url


def _mission(node: Node, stack: Stack, opts: DemoOptions, wall_t0: float,
             mission_id: str) -> tuple[dict, Evaluator]:
    _wait_for_services(node, [s.name for s in stack.specs])
    known, region_png = mission_area(fetch_map(node, timeout_s=30.0), opts.region)
    evaluator = Evaluator(known, poses=node.subscribe("pose", Fifo[m.PoseEstimate](100_000)),
                          goals=node.subscribe("goal", Fifo[m.Goal](10_000)),
                          statuses=node.subscribe("goal_status", Fifo[m.GoalStatus](10_000)))
    truth = node.subscribe("ground_truth", Fifo[m.GroundTruth](100_000))
    true_world = node.subscribe("true_world", Fifo[m.TrueWorld](10_000))
    clock = node.subscribe("clock", Latest[m.Clock]())
    start(node, mission_command(MissionOptions(algorithm=opts.algorithm, sections=opts.sections,
                                               region=opts.region, execution=opts.execution,
                                               max_speed_mps=opts.max_speed_mps),
                                mission_id=mission_id, region_png=region_png))
    print(f"demo: mission {mission_id} started ({opts.algorithm}, {opts.sections} section(s), "
          f"{opts.local_planner}, {opts.localizer})", file=sys.stderr, flush=True)

    def evaluate() -> None:
        """The ground truth so far into the evaluator (the follow's poll)."""
        for gt in truth.drain():
            evaluator.add(gt)
        for world in true_world.drain():
            evaluator.true_free.add(world)
        if set(stack.unexpected) & {"sim", "executive"}:
            raise RuntimeError(f"services died: {stack.unexpected}")

    report = Reporter(sys.stderr, "demo", every_s=5.0, live=None if opts.quiet else False)
    followed = follow(node, mission_id, report, timeout_s=opts.timeout_s, since_s=wall_t0,
                      cancel_on_timeout=True, on_poll=evaluate)
    for gt in truth.drain():
        evaluator.add(gt)
    for world in true_world.drain():
        evaluator.true_free.add(world)
    if evaluator.last is not None:
        evaluator.sample_coverage(evaluator.last.stamp)
    return _summary(opts, known, evaluator, followed.final, followed.progress, clock.peek(),
                    timed_out=followed.timed_out), evaluator


def _wait_for_services(node: Node, names: list[str]) -> None:
    deadline = time.monotonic() + SERVICES_UP_TIMEOUT_S
    while True:
        alive = node.alive_services()
        missing = set(names) - alive
        if not missing:
            return
        if time.monotonic() > deadline:
            raise RuntimeError(f"services not up after {SERVICES_UP_TIMEOUT_S:.0f} s: {sorted(missing)}")
        time.sleep(0.5)


def _summary(opts: DemoOptions, known: KnownMap, ev: Evaluator, final: m.ExecutiveState | None,
             progress: m.CoverageProgress | None, clock: m.Clock | None, *,
             timed_out: bool) -> dict:
    free = known.occupancy.free
    region = known.region & free
    # With the virtual boundary on, the area's edge is a wall for the robot too.
    passable = region if opts.virtual_boundary else free
    reachable = reachable_band_mask(passable, known.spec, PANTHER) & region
    sim_time = clock.stamp if clock else 0.0
    coverable = ev.true_free.coverable(region)
    region_m2 = float(region.sum()) * known.spec.cell_area_m2
    return {
        "world": opts.world,
        "scenario": opts.scenario,
        "algorithm": opts.algorithm,
        "local_planner": opts.local_planner,
        "localizer": opts.localizer,
        "sections": opts.sections,
        "virtual_boundary": opts.virtual_boundary,
        "execution": opts.execution or ExecutiveConfig().execution,
        "navigation": opts.navigation,
        "mission_state": final.mission_state.value if final else "unknown",
        "timed_out": timed_out,
        "sections_given_up": [
            {"section": g.section, "reason": g.reason.value, "plans": g.plans, "detail": g.detail}
            for g in (final.sections_given_up if final else [])],
        "coverage": round(covered_fraction(ev.track.covered, region), 4),
        "coverage_reachable": round(covered_fraction(ev.track.covered, reachable), 4),
        "coverage_tracker": round(progress.fraction, 4) if progress else None,
        "coverage_true": round(covered_fraction(ev.track.covered, coverable), 4)
        if ev.true_free.samples else None,
        "true_free_m2": round(float(coverable.sum()) * known.spec.cell_area_m2, 2),
        "unmapped_seen_s": {k: [round(a, 1), round(b, 1)] for k, (a, b) in
                            sorted(ev.true_free.seen_s.items())},
        "sim_time_s": round(sim_time, 2),
        "path_length_m": round(ev.path_length_m, 2),
        "theta_driven_rad": round(ev.turned_rad, 1),
        "collisions": ev.collisions,
        "min_clearance_m": _rounded(ev.min_clearance_m),
        "min_clearance_unmapped_m": _rounded(ev.min_clearance_unmapped_m),
        "waypoints_total": final.waypoints_total if final else 0,
        "waypoints_reached": final.waypoints_reached if final else 0,
        "waypoints_failed": final.waypoints_failed if final else 0,
        "waypoints_failed_by_reason": {
            reason.value: n for reason, n in (final.waypoints_failed_by_reason if final else {}).items()},
        "plans": final.plans if final else 0,
        "outside_region_fraction": round(ev.outside_samples / max(1, ev.samples), 4),
        **{k: v for k, v in ev.loc.summary().items()
           if k in ("loc_err_mean_m", "loc_err_p95_m", "loc_yaw_err_mean_deg")},
        "region_m2": round(region_m2, 2),
        "max_speed_mps": speed_limit_mps(opts, known),
        "time_limit_s": round(time_limit_s(region_m2, opts.local_planner,
                                           speed_limit_mps(opts, known)), 2),
        "region": [list(p) for p in opts.region] or None,
        "rrd": opts.record,
        "coverage_vs_time": [list(sample) for sample in ev.coverage_vs_time],
        "failed_waypoints": [[round(x, 3), round(y, 3), why] for x, y, why in ev.failed_goals.values()],
    }


def speed_limit_mps(opts: DemoOptions, known: KnownMap) -> float:
    """The mission's speed limit: the one asked for, never above the world's."""
    return min(opts.max_speed_mps or math.inf, known.max_speed_mps)


def time_limit_s(free_area_m2: float, local_planner: str, speed_limit_mps: float = 1.0) -> float:
    """The physical lower bound of a mission's time: the area swept once at the coverage width
    (the footprint's inscribed diameter) and the local planner's top forward speed under the
    mission's speed limit, no turns."""
    return free_area_m2 / (2 * PANTHER.coverage_radius_m) / max_speed_mps(local_planner,
                                                                          speed_limit_mps)


def print_summary(summary: dict, *, as_json: bool) -> None:
    wall = summary.get("wall_time_s", 0.0) or 1e-9
    lines = [
        f"covnav demo: {summary['world']} / {summary['algorithm']} / {summary['local_planner']} / "
        f"{summary['localizer']}{_navigation_text(summary)}: mission {summary['mission_state']}",
        f"  coverage {summary['coverage']:.4f} of {summary['region_m2']} m² (ground truth), "
        f"{summary['coverage_reachable']:.4f} of the reachable band; tracker says "
        f"{summary['coverage_tracker']}",
        f"  {summary['sim_time_s']} s sim in {summary['wall_time_s']} s wall "
        f"(real-time factor {summary['sim_time_s'] / wall:.1f}x), path {summary['path_length_m']} m, "
        f"turned {summary.get('theta_driven_rad', '?')} rad, collisions {summary['collisions']}",
        f"  waypoints {summary['waypoints_reached']}/{summary['waypoints_total']} reached "
        f"({summary['waypoints_failed']} failed{_by_reason(summary)}) over {summary['plans']} plan(s)",
        f"  localizer {summary['localizer']}: {_loc_error_text(summary)}",
    ]
    if summary.get("scenario"):
        lines.insert(2, f"  scenario {summary['scenario']}: coverage_true "
                     f"{_figure(summary.get('coverage_true'), '.4f')} of "
                     f"{summary.get('true_free_m2')} m² free in the true world; min clearance "
                     f"{_figure(summary.get('min_clearance_m'), '.3f')} m to any object, "
                     f"{_figure(summary.get('min_clearance_unmapped_m'), '.3f')} m to those the "
                     "map lacks")
    for given_up in summary.get("sections_given_up", []):
        lines.append(f"  section {given_up['section']} given up ({given_up['reason']}) after "
                     f"{given_up['plans']} plan(s): {given_up['detail']}")
    if summary.get("timed_out"):
        lines.append("  timed out: the demo canceled the mission at its wall-clock limit")
    if summary.get("services_died"):
        lines.append(f"  services died: {summary['services_died']}")
    if summary.get("service_cpu_s"):
        cpu = summary["service_cpu_s"]
        lines.append("  CPU s per service: " + ", ".join(
            f"{name} {seconds:.1f}" for name, seconds in sorted(cpu.items(), key=lambda kv: -kv[1]))
            + f" (total {sum(cpu.values()):.1f} s over {summary['wall_time_s']} s wall)")
    if summary.get("rrd"):
        lines.append(f"  recording: {summary['rrd']}  (view: covnav view {summary['rrd']})")
    print("\n".join(lines), file=sys.stderr if as_json else sys.stdout)
    if as_json:
        print(json.dumps(summary, default=_json_default))


def exit_code(summary: dict) -> int:
    """The demo's exit status: 0 only for a mission that succeeded within the time limit with
    every service alive; 1 for one that failed, is incomplete, was canceled or timed out, or
    where a service died (2, bad options, is argparse's before anything starts)."""
    ok = summary["mission_state"] == m.MissionState.SUCCEEDED.value and not summary["timed_out"] \
        and not summary["services_died"]
    return 0 if ok else 1


def _navigation_text(summary: dict) -> str:
    navigation = summary.get("navigation", "none")
    return "" if navigation == "none" else f" / navigation {navigation}"


def _by_reason(summary: dict) -> str:
    counts = summary.get("waypoints_failed_by_reason") or {}
    return ": " + ", ".join(f"{n} {reason}" for reason, n in sorted(counts.items())) if counts else ""


def _loc_error_text(summary: dict) -> str:
    """The localisation error against ground truth, as far as it was scored."""
    mean = summary.get("loc_err_mean_m")
    if mean is None:
        return "no pose scored against ground truth"
    text = f"mean localisation error {1000 * mean:.1f} mm"
    if (p95 := summary.get("loc_err_p95_m")) is not None:
        text += f", p95 {1000 * p95:.1f} mm"
    if (yaw := summary.get("loc_yaw_err_mean_deg")) is not None:
        text += f", yaw {yaw:.2f}°"
    return text + " (against ground truth)"


def _rounded(value: float) -> float | None:
    """A minimum over the mission, or None when no sample came (inf)."""
    return round(value, 3) if math.isfinite(value) else None


def _figure(value: float | None, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(type(value))
