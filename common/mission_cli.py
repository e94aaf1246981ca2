"""``covnav mission``: start, pause, resume, cancel and watch the mission of a running stack
(``covnav up``, or services started by hand), through the executive's
``covnav/<robot>/executive/mission`` queryable.

    covnav mission start [--algorithm A] [--sections N] [--region "X,Y X,Y"] [--execution E]
                         [--resume] [--follow] [--json]
    covnav mission pause | resume | cancel [--json]
    covnav mission status [--follow] [--json]

``--follow`` prints the mission's progress until it ends (one line every few seconds; on a
terminal one line redrawn in place, with a progress bar); ``--json`` prints the final state as
one JSON line on stdout. ``start --resume`` keeps what the coverage tracker has covered (it
restored it from disk after a restart): the mission plans only what is still uncovered.

The local planner, the localizer, the world and the virtual boundary are the stack's, chosen
when it starts (``covnav up -e COVNAV_LOCAL_PLANNER_PLANNER=pure_pursuit``, ...): a mission
cannot choose them. ``covnav demo`` starts and follows its mission with the functions here
(``mission_area``, ``mission_command``, ``start``, ``follow``), between bringing its own stack
up and evaluating the run on ground truth.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from enum import Enum
from typing import IO, TYPE_CHECKING, Any

from common import argtypes
from common import messages as m
from common.bus import Latest, Node, RequestError, bus_from_env

if TYPE_CHECKING:
    from common.mapclient import KnownMap

EPILOG = ("exit status: 0 done (with --follow: the mission succeeded); 1 refused by the "
          "executive (its reason is printed), no executive answered, or the followed mission "
          "did not succeed; 2 bad option; 130 Ctrl-C (the mission goes on)")
PROBE_TIMEOUT_S = 2.0  # how long `covnav mission` waits for an executive to answer at all
START_TIMEOUT_S = 10.0  # a start resets the tracker before it is answered
BAR_WIDTH = 24
EXPECTED = {m.MissionAction.PAUSE: m.MissionState.PAUSED,
            m.MissionAction.RESUME: m.MissionState.RUNNING,
            m.MissionAction.CANCEL: m.MissionState.CANCELED}
LOST_AFTER_S = 10.0  # the executive shows another mission (or none) this long: ours is gone


class NoExecutive(RuntimeError):
    """No executive answered on the mission key: no stack runs on this robot id and group."""


class MissionRefused(RuntimeError):
    """The executive answered, and did not do what was asked (the message says why)."""


@dataclass(frozen=True)
class MissionOptions:
    """What a start asks for (the executive's defaults where empty)."""

    algorithm: str = "boustrophedon"
    sections: int = 1
    region: tuple[tuple[float, float], ...] = ()  # area-of-interest polygon; () = the map's
    execution: str = ""  # waypoints | continuous; "" = the executive's
    max_speed_mps: float = 0.0  # the mission's speed limit; 0 = the map's (never above it)
    keep_coverage: bool = False  # start --resume: the tracker keeps what it has covered


def new_mission_id(prefix: str = "mission") -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


def mission_area(known: KnownMap, region: tuple[tuple[float, float], ...]
                 ) -> tuple[KnownMap, bytes]:
    """The map with ``region`` as its area of interest, and the region's PNG for the start
    (b"": the map's own area); ValueError when the region holds no free cell of the map."""
    from common.grid import encode_png, polygon_mask
    if not region:
        return known, b""
    area = polygon_mask(known.spec, region)
    if not (area & known.occupancy.free).any():
        raise ValueError(f"--region {region} holds no free cell of the map {known.spec}")
    return replace(known, region=area), encode_png(area)


def mission_command(opts: MissionOptions, *, mission_id: str, region_png: bytes
                    ) -> m.MissionCommand:
    return m.MissionCommand(stamp=0.0, command=m.MissionAction.START, mission_id=mission_id,
                            algorithm=opts.algorithm, sections=opts.sections,
                            region_png=region_png, execution=opts.execution,
                            max_speed_mps=opts.max_speed_mps, keep_coverage=opts.keep_coverage)


def ask(node: Node, command: m.MissionCommand, *, timeout_s: float) -> m.ExecutiveState:
    """The executive's answer to ``command``; NoExecutive when none comes within ``timeout_s``."""
    try:
        reply = node.request("mission", command, timeout_s=timeout_s)
    except RequestError:
        raise NoExecutive(f"no executive answered on {node.expr('mission')} within "
                          f"{timeout_s:g} s: is a stack running (covnav up), with this robot id "
                          f"({node.bus.robot}) and --group / COVNAV_ZENOH_GROUP "
                          f"({node.bus.multicast_group})?") from None
    assert isinstance(reply, m.ExecutiveState)
    return reply


def start(node: Node, command: m.MissionCommand, *, timeout_s: float = START_TIMEOUT_S
          ) -> m.ExecutiveState:
    """Start the mission ``command`` describes; its state, running. MissionRefused otherwise."""
    reply = ask(node, command, timeout_s=timeout_s)
    if reply.mission_state is not m.MissionState.RUNNING or reply.mission_id != command.mission_id:
        raise MissionRefused(f"executive refused the mission: {reply.mission_state} {reply.message}")
    return reply


def control(node: Node, action: m.MissionAction, *, timeout_s: float) -> m.ExecutiveState:
    """Pause, resume or cancel the mission; its state. MissionRefused when the executive did not
    (no mission, or one in a state that forbids it)."""
    reply = ask(node, m.MissionCommand(stamp=0.0, command=action), timeout_s=timeout_s)
    if reply.mission_state is not EXPECTED[action]:
        raise MissionRefused(reply.message or f"{action.value} refused while "
                             f"{reply.mission_state.value}")
    return reply


@dataclass(frozen=True)
class Followed:
    """How following a mission ended."""

    final: m.ExecutiveState | None  # the last state heard (finished, unless timed out or lost)
    progress: m.CoverageProgress | None  # the tracker's last figure for the mission
    timed_out: bool = False  # the wall-clock limit came first
    lost: bool = False  # the executive went on showing another mission, or none


def follow(node: Node, mission_id: str, report: Reporter, *, timeout_s: float | None = None,
           since_s: float | None = None, cancel_on_timeout: bool = False,
           on_poll: Callable[[], None] | None = None) -> Followed:
    """Follow mission ``mission_id`` until it ends, reporting its progress.

    ``timeout_s``: wall seconds from ``since_s`` (monotonic; default now) after which following
    stops (and the mission is canceled with ``cancel_on_timeout``). ``on_poll`` runs about five
    times a second (the demo drains its ground-truth streams there; what it raises ends the
    follow)."""
    state = node.subscribe("executive_state", Latest[m.ExecutiveState]())
    progress = node.subscribe("progress", Latest[m.CoverageProgress]())
    started_s = time.monotonic() if since_s is None else since_s
    deadline_s = started_s + timeout_s if timeout_s else math.inf
    foreign_since_s: float | None = None
    while True:
        if on_poll is not None:
            on_poll()
        st = state.take_new(0.2) or state.peek()
        now_s = time.monotonic()
        ours = _ours(progress.peek(), mission_id)
        if st is not None and st.mission_id == mission_id and st.mission_state.finished:
            report.close(st, ours)
            return Followed(st, ours)
        if st is not None and st.mission_id != mission_id:
            foreign_since_s = foreign_since_s or now_s
            if now_s - foreign_since_s > LOST_AFTER_S:
                report.say(f"the executive shows {st.mission_id or 'no mission'} "
                           f"({st.mission_state}), not {mission_id}: stopped following")
                return Followed(st, ours, lost=True)
        else:
            foreign_since_s = None
        if now_s > deadline_s:
            return _timed_out(node, report, st, ours, timeout_s or 0.0,
                              cancel=cancel_on_timeout)
        if st is not None and st.mission_id == mission_id:
            report.update(st, ours)


def _timed_out(node: Node, report: Reporter, st: m.ExecutiveState | None,
               progress: m.CoverageProgress | None, timeout_s: float, *, cancel: bool) -> Followed:
    if not cancel:
        report.say(f"stopped following after {timeout_s:.0f} s wall; the mission goes on")
        return Followed(st, progress, timed_out=True)
    report.say(f"timeout after {timeout_s:.0f} s wall; canceling")
    try:
        st = ask(node, m.MissionCommand(stamp=0.0, command=m.MissionAction.CANCEL),
                 timeout_s=START_TIMEOUT_S)
    except NoExecutive:
        pass
    return Followed(st, progress, timed_out=True)


def _ours(progress: m.CoverageProgress | None, mission_id: str) -> m.CoverageProgress | None:
    return progress if progress is not None and progress.mission_id == mission_id else None


class Reporter:
    """Progress lines of a followed mission, each ``<prefix>: <progress_line>``: one every
    ``every_s`` wall seconds (a log), or with ``live`` (default: on a terminal) one line redrawn
    in place twice a second."""

    def __init__(self, stream: IO[str], prefix: str, *, every_s: float = 5.0,
                 live: bool | None = None) -> None:
        self.stream, self.prefix, self.every_s = stream, prefix, every_s
        self.live = stream.isatty() if live is None else live
        self.last_s = -math.inf
        self.drawn = False  # a live line is on screen

    def update(self, st: m.ExecutiveState, progress: m.CoverageProgress | None) -> None:
        now_s = time.monotonic()
        if now_s - self.last_s < (0.5 if self.live else self.every_s):
            return
        self.last_s = now_s
        line = f"{self.prefix}: {progress_line(st, progress)}"
        if self.live:
            self.stream.write(f"\r{line}\x1b[K")
            self.drawn = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def say(self, text: str) -> None:
        """One line of its own (a live progress line is ended first)."""
        self._end_line()
        self.stream.write(f"{self.prefix}: {text}\n")
        self.stream.flush()

    def close(self, st: m.ExecutiveState, progress: m.CoverageProgress | None) -> None:
        """The mission ended: its last line stays on a terminal."""
        if self.live:
            self.last_s = -math.inf
            self.update(st, progress)
        self._end_line()

    def _end_line(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.drawn = False


def progress_line(st: m.ExecutiveState, progress: m.CoverageProgress | None) -> str:
    """One line of a mission's state and the tracker's coverage, with a progress bar."""
    fraction = progress.fraction if progress is not None else 0.0
    return (f"t={st.stamp:7.1f}s sim  {st.mission_state}  section "
            f"{min(st.section + 1, st.sections_total)}/{st.sections_total}  plan {st.plans}  waypoints "
            f"{st.waypoints_reached}/{st.waypoints_total} reached  coverage {fraction:.3f} "
            f"{progress_bar(fraction)}")


def progress_bar(fraction: float, width: int = BAR_WIDTH) -> str:
    """``[#####-----]`` filled to ``fraction`` (clipped to 0..1)."""
    filled = round(min(max(fraction, 0.0), 1.0) * width)
    return "[" + "#" * filled + "-" * (width - filled) + "]"


def state_json(st: m.ExecutiveState, progress: m.CoverageProgress | None) -> dict[str, Any]:
    """The state as JSON values, with the tracker's coverage of the mission (None: not heard)."""
    doc = {f.name: _jsonable(getattr(st, f.name)) for f in fields(st)}
    doc["coverage_tracker"] = round(progress.fraction, 4) if progress is not None else None
    return doc


def _jsonable(value: Any) -> Any:
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, dict):
        return {str(_jsonable(k)): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "__dataclass_fields__"):
        return {f.name: _jsonable(getattr(value, f.name)) for f in fields(value)}
    return value


# --- the command ---------------------------------------------------------------------------------


def main(argv: list[str]) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    bus = bus_from_env(**{k: v for k, v in (("robot", args.robot), ("group", args.group)) if v})
    out = MissionOutput(args.json)
    try:
        with Node("mission_cli", bus, announce=False) as node:
            return _run(parser, args, node, out)
    except NoExecutive as exc:
        print(f"covnav mission {args.action}: {exc}", file=sys.stderr)
        return 1
    except MissionRefused as exc:
        print(f"covnav mission {args.action}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\ncovnav mission {args.action}: interrupted; the mission goes on "
              "(covnav mission cancel stops it)", file=sys.stderr)
        return 130


def _run(parser: argparse.ArgumentParser, args: argparse.Namespace, node: Node,
         out: MissionOutput) -> int:
    status = ask(node, m.MissionCommand(stamp=0.0), timeout_s=args.timeout)  # is anyone there?
    if args.action == "status":
        if not args.follow or status.mission_state.finished or not status.mission_id:
            out.state(status, _progress_now(node, status.mission_id))
            return 0 if not args.follow else _exit_code(status)
        return _follow(node, status.mission_id, args, out)
    if args.action == "start":
        mission_id = args.mission_id or new_mission_id()
        region_png = b""
        if args.region:
            try:
                _known, region_png = mission_area(_fetch_map(node, args.timeout), args.region)
            except ValueError as exc:
                parser.error(str(exc))
        opts = MissionOptions(algorithm=args.algorithm, sections=args.sections,
                              region=args.region, execution=args.execution or "",
                              max_speed_mps=args.max_speed, keep_coverage=args.resume)
        reply = start(node, mission_command(opts, mission_id=mission_id, region_png=region_png))
        print(f"covnav mission: {mission_id} started ({args.algorithm}, {args.sections} "
              f"section(s){', coverage kept' if args.resume else ''})", file=sys.stderr,
              flush=True)
        if args.follow:
            return _follow(node, mission_id, args, out)
        out.state(reply, None)
        return 0
    action = m.MissionAction(args.action)
    reply = control(node, action, timeout_s=START_TIMEOUT_S)
    print(f"covnav mission: {reply.mission_id} {reply.mission_state.value} at t={reply.stamp:.2f} "
          f"s sim{': ' + reply.message if reply.message else ''}", file=sys.stderr)
    out.state(reply, None)
    return 0


def _follow(node: Node, mission_id: str, args: argparse.Namespace, out: MissionOutput) -> int:
    report = Reporter(sys.stderr, f"mission {mission_id}", every_s=args.every)
    followed = follow(node, mission_id, report, timeout_s=args.follow_timeout)
    if followed.final is None:
        print(f"covnav mission: no state of {mission_id} heard", file=sys.stderr)
        return 1
    out.state(followed.final, followed.progress)
    return 1 if followed.timed_out or followed.lost else _exit_code(followed.final)


def _exit_code(st: m.ExecutiveState) -> int:
    return 0 if st.mission_state is m.MissionState.SUCCEEDED else 1


class MissionOutput:
    """What a command prints of a state: the JSON line on stdout, or a summary for people."""

    def __init__(self, as_json: bool) -> None:
        self.as_json = as_json

    def state(self, st: m.ExecutiveState, progress: m.CoverageProgress | None) -> None:
        if self.as_json:
            print(json.dumps(state_json(st, progress)), flush=True)
            return
        if not st.mission_id:
            print(f"no mission (executive {st.mission_state}, t={st.stamp:.1f} s sim)")
            return
        lines = [f"mission {st.mission_id}: {progress_line(st, progress)}",
                 f"  waypoint {st.waypoint_index} of the current plan; "
                 f"{st.waypoints_failed} failed{_by_reason(st)}"]
        if st.message:
            lines.append(f"  {st.message}")
        for given_up in st.sections_given_up:
            lines.append(f"  section {given_up.section} given up ({given_up.reason}) after "
                         f"{given_up.plans} plan(s): {given_up.detail}")
        if st.services_down:
            lines.append(f"  services down: {', '.join(st.services_down)}")
        print("\n".join(lines))


def _by_reason(st: m.ExecutiveState) -> str:
    counts = st.waypoints_failed_by_reason
    return " (" + ", ".join(f"{n} {r}" for r, n in sorted(counts.items())) + ")" if counts else ""


def _progress_now(node: Node, mission_id: str, wait_s: float = 1.0) -> m.CoverageProgress | None:
    """The tracker's next progress figure for ``mission_id`` (it publishes at 2 Hz of sim)."""
    if not mission_id:
        return None
    progress = node.subscribe("progress", Latest[m.CoverageProgress]())
    deadline_s = time.monotonic() + wait_s
    while time.monotonic() < deadline_s:
        if (p := _ours(progress.take_new(0.1), mission_id)) is not None:
            return p
    return None


def _fetch_map(node: Node, timeout_s: float) -> KnownMap:
    from common.mapclient import decode_map
    try:
        reply = node.request("map", m.MapRequest(stamp=0.0), timeout_s=max(timeout_s, 5.0))
    except RequestError as exc:
        raise NoExecutive(f"no map server answered on {node.expr('map')} ({exc})") from None
    assert isinstance(reply, m.MapMsg)
    return decode_map(reply)


def _parser() -> argparse.ArgumentParser:
    from services.cpp_planner import algorithms
    from services.executive.config import EXECUTIONS
    parser = argparse.ArgumentParser(prog="covnav mission", description=__doc__, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--robot", help="robot id (default: env COVNAV_ROBOT, else r1)")
    common.add_argument("--group", help="Zenoh multicast group of the stack (default: env "
                        "COVNAV_ZENOH_GROUP, else the default group)")
    common.add_argument("--timeout", type=argtypes.positive_float, default=PROBE_TIMEOUT_S,
                        help=f"seconds to wait for an executive to answer at all (default "
                        f"{PROBE_TIMEOUT_S:g}): no answer means no stack runs")
    common.add_argument("--json", action="store_true",
                        help="print the (final) mission state as one JSON line on stdout")
    following = argparse.ArgumentParser(add_help=False)
    following.add_argument("--follow", action="store_true",
                           help="print the progress until the mission ends (exit 0 only if it "
                           "succeeded)")
    following.add_argument("--follow-timeout", type=argtypes.positive_float, metavar="S",
                           help="stop following after S wall seconds (the mission goes on; "
                           "exit 1); default: until it ends")
    following.add_argument("--every", type=argtypes.positive_float, default=5.0, metavar="S",
                           help="seconds between progress lines when not on a terminal "
                           "(default 5)")
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION",
                                    help="what to do (covnav mission ACTION --help)")
    begin = actions.add_parser("start", parents=[common, following],
                               help="start a mission on the running stack",
                               description="Start a mission (refused while one runs or is "
                               "paused: cancel it first).", epilog=EPILOG)
    begin.add_argument("--algorithm", default="boustrophedon", choices=algorithms.names(),
                       help="coverage planner (default boustrophedon)")
    begin.add_argument("--sections", type=argtypes.positive_int, default=1,
                       help="sections the area is split into (>= 1, default 1)")
    begin.add_argument("--region", type=argtypes.region, default=(), metavar="X,Y X,Y ...",
                       help="area of interest in map metres, one quoted argument: polygon "
                       "vertices, or two opposite corners of a box (default: the map's area)")
    begin.add_argument("--execution", choices=EXECUTIONS, default=None,
                       help="waypoints: one goal at a time, each waited for; continuous: the "
                       "plan streamed ahead and driven through (default: the executive's)")
    begin.add_argument("--max-speed", type=argtypes.positive_float, default=0.0, metavar="M/S",
                       help="the mission's speed limit [m/s] (default: the map's; never above "
                       "it)")
    begin.add_argument("--resume", action="store_true",
                       help="keep what the coverage tracker has covered (e.g. restored after a "
                       "restart): plan only what is still uncovered (default: start from zero)")
    begin.add_argument("--mission-id", help="the mission's id (default: mission-<random>)")
    for name, text in (("pause", "pause the mission: the robot stops; resume goes on with the "
                        "same plan"),
                       ("resume", "resume a paused mission where it stopped"),
                       ("cancel", "cancel the mission for good")):
        actions.add_parser(name, parents=[common], help=text, description=text.capitalize() + ".",
                           epilog=EPILOG)
    actions.add_parser("status", parents=[common, following],
                       help="the mission's state (and coverage), once or --follow",
                       description="The executive's mission and the tracker's coverage of it.",
                       epilog=EPILOG)
    return parser
