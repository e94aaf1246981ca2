"""``covnav sim obstacle``: put obstacles the map does not know into a running simulator, take them
away, list them — through the sim's ``covnav/<robot>/sim/obstacles`` queryable.

    covnav sim obstacle list
    covnav sim obstacle add ID --box SX,SY,SZ | --cylinder R,H --at X,Y [--yaw RAD] [--z M]
    covnav sim obstacle remove ID
    covnav sim obstacle clear

Map frame, metres, radians. ``--z`` lifts the obstacle's bottom off the ground (a table top).
The bus is the one of the stack to reach: env COVNAV_ROBOT / COVNAV_ZENOH_* or ``--robot`` /
``--group``. Prints the simulator's answer; exit 0 when it did it, 1 when it refused (its code
is printed) or no simulator answered, 2 for a bad option.
"""

from __future__ import annotations

import argparse
import math
import sys

from common import argtypes
from common import messages as m

EPILOG = ("exit status: 0 done; 1 refused by the simulator (its code is printed) or no simulator "
          "answered; 2 bad option")


def main(argv: list[str]) -> int:
    args = _parser().parse_args(argv)
    request = _request(args)
    from common.bus import Node, RequestError, bus_from_env
    bus = bus_from_env(**{k: v for k, v in (("robot", args.robot), ("group", args.group)) if v})
    with Node("sim_cli", bus, announce=False) as node:
        try:
            reply = node.request("obstacles", request, timeout_s=args.timeout)
        except RequestError as exc:
            print(f"covnav sim obstacle: no simulator answered on covnav/{bus.robot}/sim/obstacles "
                  f"({exc}); is it running, on the same --group / COVNAV_ZENOH_GROUP?",
                  file=sys.stderr)
            return 1
    assert isinstance(reply, m.Reply)
    if not reply.ok:
        print(f"covnav sim obstacle {args.action}: refused, {reply.code}: {reply.message}",
              file=sys.stderr)
        return 1
    if args.action == "list":
        print(reply.message or f"no unmapped obstacles (sim t={reply.stamp:.2f} s)")
    else:
        print(f"{reply.message} (sim t={reply.stamp:.2f} s)")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="covnav sim", description=__doc__, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    top = parser.add_subparsers(dest="what", required=True, metavar="obstacle")
    obstacle = top.add_parser("obstacle", help="add / remove / list unmapped obstacles",
                              description=__doc__, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = obstacle.add_subparsers(dest="action", required=True, metavar="ACTION")
    bus = argparse.ArgumentParser(add_help=False)
    bus.add_argument("--robot", help="robot id (default: env COVNAV_ROBOT, else r1)")
    bus.add_argument("--group", help="Zenoh multicast group of the stack (default: env "
                     "COVNAV_ZENOH_GROUP, else the default group)")
    bus.add_argument("--timeout", type=argtypes.positive_float, default=5.0,
                     help="seconds to wait for the simulator's answer (default 5)")
    actions.add_parser("list", parents=[bus], help="list the unmapped obstacles")
    add = actions.add_parser("add", parents=[bus], help="add (or move) an obstacle",
                             description="Add an obstacle, or move the one with that ID.")
    add.add_argument("id", type=_obstacle_id, help="obstacle id")
    shape = add.add_mutually_exclusive_group(required=True)
    shape.add_argument("--box", type=_sizes(3), metavar="SX,SY,SZ", help="a box of this size [m]")
    shape.add_argument("--cylinder", type=_sizes(2), metavar="R,H",
                       help="an upright cylinder: radius, height [m]")
    add.add_argument("--at", type=_xy, required=True, metavar="X,Y",
                     help="centre in the map frame [m]")
    add.add_argument("--yaw", type=argtypes.finite_float, default=0.0, help="heading [rad]")
    add.add_argument("--z", type=argtypes.nonnegative_float, default=0.0,
                     help="height of its bottom above the ground [m] (a table top)")
    remove = actions.add_parser("remove", parents=[bus], help="remove one obstacle")
    remove.add_argument("id", type=_obstacle_id, help="obstacle id")
    actions.add_parser("clear", parents=[bus], help="remove every unmapped obstacle")
    return parser


def _request(args: argparse.Namespace) -> m.ObstacleRequest:
    if args.action == "add":
        shape, size = (m.Shape.BOX, args.box) if args.box else (m.Shape.CYLINDER, args.cylinder)
        return m.ObstacleRequest(stamp=0.0, action=m.ObstacleAction.ADD, obstacle_id=args.id, shape=shape,
                                 x_m=args.at[0], y_m=args.at[1], yaw_rad=args.yaw, size_m=size,
                                 z_m=args.z)
    return m.ObstacleRequest(stamp=0.0, action=args.action,
                             obstacle_id=getattr(args, "id", ""))


def _obstacle_id(text: str) -> str:
    if not text.strip() or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f"an id is one word, got {text!r}")
    return text


def _sizes(n: int):
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"not numbers: {text!r}") from None
        if len(values) != n or not all(math.isfinite(v) and v > 0 for v in values):
            raise argparse.ArgumentTypeError(f"needs {n} positive numbers separated by commas, "
                                             f"got {text!r}")
        return values
    return parse


def _xy(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes X,Y (two numbers), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"X,Y must be finite, got {text!r}")
    return x, y
