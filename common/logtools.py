"""``covnav log info LOG.mcap`` and ``covnav replay LOG.mcap --live``: a session log's channels,
counts and time spans, and the log re-published onto the bus at its logged sim times, so that a
live viewer (``covnav run recorder --spawn``) or a stack sees it as it was.

Live replay paces by sim stamps: a record goes out when ``(stamp - first stamp) / speed`` wall
seconds have passed (absolute deadlines, so the pace does not drift). Stamps are taken as a
running maximum (records are in arrival order, and keys arrive slightly out of sim order); a
stamp more than ``RESTART_S`` behind the latest starts the pacing again (the sim restarted).
Each record is published on its logged key expression with the key's delivery policy;
``query_log`` records are re-published as records, the queries themselves are not re-sent.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import zenoh

from common import argtypes
from common.bus import Node, bus_from_env
from common.keys import KEYS
from common.mcaplog import format_info, log_info, read_log

RESTART_S = 5.0


def log_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="covnav log", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="channels, message counts and time spans of a log")
    info.add_argument("log", type=_existing_file, help="a covnav .mcap log")
    args = parser.parse_args(argv)
    try:
        print(format_info(args.log, log_info(args.log)))
    except (ValueError, OSError) as exc:  # mcap raises ValueError subclasses for a bad file
        print(f"covnav log info: {args.log}: {exc}", file=sys.stderr)
        return 1
    return 0


def replay_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="covnav replay", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log", type=_existing_file, help="a covnav .mcap log")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--live", action="store_true", help="re-publish the log onto the bus")
    mode.add_argument("--service", metavar="NAME",
                      help="feed one service's logged inputs into its core (not available yet)")
    parser.add_argument("--speed", type=argtypes.positive_float, default=1.0,
                        help="sim seconds per wall second (--live)")
    parser.add_argument("--keys", default="", help="only these registry keys, comma-separated "
                        "(default: all)")
    args = parser.parse_args(argv)
    if args.service:
        print("covnav replay --service: not available yet from the command line (in-process "
              "replay is common/process_replay.py, fed by common.mcaplog.process_records; the "
              "command that picks a service's core is still to come)", file=sys.stderr)
        return 2
    keys = [k for k in args.keys.split(",") if k] or None
    unknown = sorted(set(keys or ()) - set(KEYS))
    if unknown:
        parser.error(f"argument --keys: not registry keys: {', '.join(unknown)}")
    with Node("replay", bus_from_env(), announce=False) as node:
        sent = replay_live(node, args.log, speed=args.speed, keys=keys)
    print(f"covnav replay: {sent} messages re-published from {args.log}", file=sys.stderr)
    return 0


def replay_live(node: Node, path: str | Path, *, speed: float, keys: list[str] | None = None) -> int:
    """Publish every record of the log (of ``keys``) at its sim time / ``speed``; the count sent."""
    publishers: dict[str, zenoh.Publisher] = {}
    anchor: tuple[float, float] | None = None  # (sim stamp, monotonic wall time) of the start
    latest_s = 0.0
    sent = 0
    for record in read_log(path, keys=keys):
        stamp_s = record.sim_stamp_s
        if anchor is None or stamp_s < latest_s - RESTART_S:
            anchor, latest_s = (stamp_s, time.monotonic()), stamp_s
        latest_s = max(latest_s, stamp_s)
        delay_s = anchor[1] + (latest_s - anchor[0]) / speed - time.monotonic()
        if delay_s > 0:
            time.sleep(delay_s)
        pub = publishers.get(record.topic)
        if pub is None:
            congestion = (zenoh.CongestionControl.BLOCK if KEYS[record.key].reliable
                          else zenoh.CongestionControl.DROP)
            pub = publishers[record.topic] = node.session.declare_publisher(
                record.topic, congestion_control=congestion)
        pub.put(record.payload)
        sent += 1
    for pub in publishers.values():
        pub.undeclare()
    return sent


def _existing_file(text: str) -> str:
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    return text
