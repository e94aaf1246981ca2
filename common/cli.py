"""The ``covnav`` command: run one service, bring the stack up, run the demo, benchmarks.

    covnav run <service> [options]     one service in the foreground (covnav run sim --help)
    covnav up [-f compose.yaml]        every compose.yaml service as a local process (default:
                                       the compose.yaml installed with covnav)
    covnav mission start|pause|resume|cancel|status   the mission of a running stack
    covnav demo [options]              a full coverage mission end to end, with a summary
    covnav eval [options]              the thesis' mission tables 5.3-5.5: a matrix of demos
    covnav plan / covnav bench cpp     coverage planning from the command line / benchmark
    covnav sim obstacle add|remove|list   unmapped obstacles in a running simulator
    covnav log info LOG.mcap           a session log's channels, counts and time spans
    covnav view [FILE.rrd] [--web]     the Rerun viewer: a recording, or a live recorder's stream
    covnav replay LOG.mcap --live      re-publish a session log onto the bus at its sim times
    covnav interfaces                  the key-expression table (docs/interfaces.md)
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from common import argtypes

SERVICES = ("sim", "perception", "localizer", "cpp_planner", "navigation", "local_planner",
            "coverage_tracker", "executive", "recorder")
BENCHES = {
    "cpp": "bench.cpp_planner",
    "perception": "bench.perception",
    "localizer": "bench.localizer",
    "local_planner": "bench.local_planner",
    "sim": "bench.sim",
    "tracker": "bench.tracker",
    "costmap": "bench.costmap",
    "recording": "bench.recording",
    "barrage": "bench.barrage",
}
DEFAULT_WORLD = "indoor_square"
COMPOSE_HELP = "compose file (default: the compose.yaml installed with covnav, common/compose.yaml)"


DEMO_EXIT_STATUS = ("exit status: 0 when the mission succeeded; 1 when it failed, is incomplete "
                    "(a section given up), was canceled or timed out, or a service died; 2 for "
                    "a bad option, before anything is started")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["run"]:
        return _run(argv[1:])
    if argv[:1] == ["bench"]:
        return _bench(argv[1:])
    if argv[:1] == ["sim"]:
        return importlib.import_module("services.sim.obstacle_cli").main(argv[1:])
    if argv[:1] == ["plan"]:
        return importlib.import_module("services.cpp_planner.plan_cli").main(argv[1:])
    if argv[:1] == ["mission"]:
        return importlib.import_module("common.mission_cli").main(argv[1:])
    if argv[:1] == ["eval"]:
        return importlib.import_module("common.evaluation").main(argv[1:])
    if argv[:1] == ["log"]:
        return importlib.import_module("common.logtools").log_main(argv[1:])
    if argv[:1] == ["replay"]:
        return importlib.import_module("common.logtools").replay_main(argv[1:])
    parser, subcommands = _parser()
    args = parser.parse_args(argv)
    if args.command == "up":
        _check_up(subcommands["up"], args)
        return _up(args)
    if args.command == "demo":
        _check_demo(subcommands["demo"], args)
        return _demo(args)
    if args.command == "view":
        return _view(args)
    if args.command == "interfaces":
        from common.interfaces import markdown
        print(markdown(), end="")
        return 0
    parser.print_help()
    return 2


def _parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The covnav parser and its ``up`` and ``demo`` subcommands' parsers (for checks that
    need more than one option, after parsing)."""
    from common.demo import NAVIGATIONS
    from services.cpp_planner import algorithms
    from services.executive.config import EXECUTIONS, ExecutiveConfig
    from services.localizer.config import METHODS
    parser = argparse.ArgumentParser(prog="covnav", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", help="the command (covnav <command> --help)")
    sub.add_parser("run", help="run one service: covnav run <service> --help")
    up = sub.add_parser("up", help="start every compose.yaml service as a local process")
    up.add_argument("-f", "--file", type=argtypes.compose_file, help=COMPOSE_HELP)
    up.add_argument("services", nargs="*", help="only these services (default: all)")
    up.add_argument("-e", "--env", action="append", default=[], metavar="KEY=VALUE",
                    type=argtypes.env_pair,
                    help="extra environment for every service, e.g. COVNAV_SIM_SPEED=max")
    demo = sub.add_parser("demo", help="run a full coverage mission and print a summary",
                          formatter_class=_DefaultsHelp, epilog=DEMO_EXIT_STATUS)
    demo.add_argument("--world", type=argtypes.world,
                      help="world name (services/sim/worlds) or world / map yaml path "
                      "(default: the scenario's world, else indoor_square)")
    demo.add_argument("--scenario", type=argtypes.scenario, metavar="NAME|PATH",
                      help="obstacle events the map does not know: a bundled scenario "
                      f"({', '.join(_scenario_names())}) or a scenario yaml path "
                      "(services/sim/scenario.py)")
    demo.add_argument("--algorithm", default="boustrophedon", choices=algorithms.names(),
                      help="coverage planner")
    demo.add_argument("--sections", type=argtypes.positive_int, default=1,
                      help="sections the area is split into (>= 1)")
    demo.add_argument("--speed", default="max", type=argtypes.speed,
                      help="real-time factor (a number > 0) or 'max'")
    demo.add_argument("--max-speed", type=argtypes.positive_float, default=0.0, metavar="M/S",
                      help="the mission's speed limit [m/s] (default: the world's max_speed: "
                      "1.0 indoors, 2.0 outdoor_open; never above it)")
    demo.add_argument("--local-planner", default="dwa", choices=["dwa", "pure_pursuit"],
                      help="dwa reverses and drives the wall lanes; pure_pursuit drives forward only")
    demo.add_argument("--localizer", default="amcl", choices=METHODS,
                      help="amcl: particle filter, started from the sim's initial-pose hint; "
                      "odometry: dead reckoning (the drift baseline); ground_truth: republish the "
                      "sim's true pose, a debugging aid that no real robot has")
    demo.add_argument("--region", type=argtypes.region, default=(), metavar="X,Y X,Y ...",
                      help="area of interest in map metres, one quoted argument: polygon "
                      "vertices, or two opposite corners of a box, e.g. --region \"6.5,20.5 13,26\" "
                      "(default: the world's area)")
    demo.add_argument("--no-virtual-boundary", dest="virtual_boundary", action="store_false",
                      help="let the robot leave the area of interest (default: its edge is a wall)")
    demo.add_argument("--execution", choices=EXECUTIONS, default=None,
                      help="waypoints: one goal at a time, each waited for (the thesis); "
                      "continuous: the plan streamed ahead and driven through "
                      f"(default: the executive's, {ExecutiveConfig().execution})")
    demo.add_argument("--navigation", choices=NAVIGATIONS, default="none",
                      help="costmap: run the navigation service (compose profile 'navigation'): "
                      "a live costmap, paths round what the map lacks, goals in an obstacle "
                      "failed at once; none: the local planner alone (default)")
    demo.add_argument("--record", metavar="FILE.rrd", type=argtypes.writable_file,
                      help="record every stream to this file (missing directories are created)")
    demo.add_argument("--view", action="store_true",
                      help="spawn a live Rerun viewer that the recorder streams to while the "
                      "mission runs (beside --record's file; needs a screen; it stays open)")
    demo.add_argument("--json", action="store_true", help="last stdout line: one JSON summary")
    demo.add_argument("--timeout", type=argtypes.positive_float, default=900.0,
                      help="wall-clock limit [s]; when it runs out the mission is canceled "
                      "and the demo exits 1")
    demo.add_argument("--seed", type=argtypes.nonnegative_int, default=0,
                      help="simulator seed (>= 0)")
    demo.add_argument("-f", "--file", type=argtypes.compose_file, help=COMPOSE_HELP)
    demo.add_argument("--verbose", action="store_true", help="show every service's log")
    sub.add_parser("mission", help="the mission of a running stack: covnav mission "
                   "start|pause|resume|cancel|status --help")
    sub.add_parser("bench", help=f"benchmarks: covnav bench {{{','.join(BENCHES)}}} --help")
    sub.add_parser("plan", help="plan one map: covnav plan --help")
    sub.add_parser("sim", help="a running simulator's obstacles: covnav sim obstacle --help")
    sub.add_parser("eval", help="the thesis' system evaluation, a matrix of missions: "
                   "covnav eval --help")
    sub.add_parser("log", help="a session log: covnav log info LOG.mcap")
    sub.add_parser("replay", help="replay a session log: covnav replay LOG.mcap --live")
    view = sub.add_parser("view", help="open the Rerun viewer on a recording, or waiting for a "
                          "recorder to stream to it (covnav run recorder --connect-url ...)")
    view.add_argument("file", nargs="?", type=argtypes.existing_file, metavar="FILE.rrd",
                      help="the recording to open (default: none, listen on "
                      "rerun+http://127.0.0.1:9876/relay for a live recorder)")
    view.add_argument("--web", action="store_true",
                      help="serve the web viewer on http://127.0.0.1:9090 (loopback only) "
                      "instead of opening a window")
    sub.add_parser("interfaces", help="print the key-expression table as markdown")
    return parser, {"up": up, "demo": demo}


def _check_up(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Service names must be in the compose file (parser.error exits 2)."""
    from common.launcher import COMPOSE_FILE, load_compose
    known = [spec.name for spec in load_compose(args.file, every_profile=True)]
    unknown = [name for name in args.services if name not in known]
    if unknown:
        parser.error(f"argument services: not in {args.file or COMPOSE_FILE}: {', '.join(unknown)} "
                     f"(known: {', '.join(known)})")


def _check_demo(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """The world defaults to the scenario's; a scenario written for another world, or whose
    obstacles lie outside this one, and a region outside the world are refused (parser.error
    exits 2)."""
    from services.sim.scenario import load_scenario
    from services.sim.world import load_world
    scenario = load_scenario(args.scenario) if args.scenario else None
    if args.world is None:
        args.world = (scenario.world if scenario and scenario.world else None) or DEFAULT_WORLD
    if scenario is not None:
        _check_scenario_world(parser, args.scenario, scenario, args.world)
    if args.region:
        xmin, ymin, xmax, ymax = load_world(args.world).bounds_m
        xs, ys = [p[0] for p in args.region], [p[1] for p in args.region]
        if max(xs) <= xmin or min(xs) >= xmax or max(ys) <= ymin or min(ys) >= ymax:
            parser.error(f"argument --region: lies outside the world {args.world} "
                         f"(x {xmin:g}..{xmax:g}, y {ymin:g}..{ymax:g} m)")


def _check_scenario_world(parser: argparse.ArgumentParser, name: str, scenario,
                          world_name: str) -> None:
    from services.sim.scenario import misfit
    from services.sim.world import load_world
    problem = misfit(scenario, load_world(world_name), world_name)
    if problem.startswith("written for"):
        parser.error(f"argument --scenario: {name} is {problem} (leave out --world, or give "
                     f"--world {scenario.world})")
    if problem:
        parser.error(f"argument --scenario: {name}: {problem}")


def _scenario_names() -> list[str]:
    from services.sim.scenario import known_scenarios
    return known_scenarios()


def _run(argv: list[str]) -> int:
    if not argv or argv[0] not in SERVICES:
        print(f"usage: covnav run {{{','.join(SERVICES)}}} [options]   (--help after the name)",
              file=sys.stderr)
        return 2
    module = importlib.import_module(f"services.{argv[0]}.main")
    return module.main(argv[1:])


def _bench(argv: list[str]) -> int:
    if not argv or argv[0] not in BENCHES:
        print(f"usage: covnav bench {{{','.join(BENCHES)}}} [options]", file=sys.stderr)
        return 2
    try:
        module = importlib.import_module(BENCHES[argv[0]])
    except ModuleNotFoundError:
        print(f"covnav bench {argv[0]}: not available in this build", file=sys.stderr)
        return 2
    result = module.main(argv[1:])
    return int(result or 0)


def _up(args: argparse.Namespace) -> int:
    from common.launcher import ComposeError, up
    try:
        return up(args.file, only=args.services or None, env=dict(args.env))
    except ComposeError as exc:
        print(f"covnav up: {exc}", file=sys.stderr)
        return 2


class _DefaultsHelp(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults, except where the help already says what the default means (flags that
    turn something off, empty defaults)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        default = action.default
        if isinstance(action, argparse._StoreFalseAction) or default is None or default is False \
                or default == ():
            return action.help
        return super()._get_help_string(action)


def _view(args: argparse.Namespace) -> int:
    """The viewer in place of this process (signals reach it, nothing is left behind), until it
    is closed or stopped; 2 when it cannot start."""
    from common import viewer
    try:
        argv = viewer.command([args.file] if args.file else [], web=args.web)
    except viewer.ViewerError as exc:
        print(f"covnav view: {exc}", file=sys.stderr)
        return 2
    if args.web:
        print(f"covnav view: web viewer on http://{viewer.LOOPBACK}:{viewer.WEB_PORT} (loopback "
              "only); Ctrl-C stops it", file=sys.stderr, flush=True)
    os.execv(argv[0], argv)


def _demo(args: argparse.Namespace) -> int:
    from common.demo import DemoOptions, exit_code, print_summary, run_demo
    opts = DemoOptions(world=args.world, algorithm=args.algorithm, sections=args.sections,
                       speed=args.speed, local_planner=args.local_planner, localizer=args.localizer,
                       record=args.record, timeout_s=args.timeout, compose=args.file,
                       seed=args.seed, quiet=not args.verbose,
                       virtual_boundary=args.virtual_boundary, region=args.region,
                       scenario=args.scenario, execution=args.execution or "",
                       navigation=args.navigation, max_speed_mps=args.max_speed,
                       view=args.view)
    try:
        summary = run_demo(opts)
    except (RuntimeError, ValueError) as exc:
        print(f"covnav demo: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # run_demo has stopped the stack on the way out
        print("covnav demo: interrupted; no summary", file=sys.stderr)
        return 130
    print_summary(summary, as_json=args.json)
    return exit_code(summary)


if __name__ == "__main__":
    sys.exit(main())
