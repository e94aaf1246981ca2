"""``covnav log info|cut``, ``covnav replay LOG.mcap --live`` and ``covnav replay LOG.mcap
--service NAME``: a session log's channels, counts and time spans; a slice of it; the log
re-published onto the bus at its logged sim times, so that a live viewer (``covnav run recorder
--spawn``) or a stack sees it as it was; and one service's core fed the log in-process
(``common/process_replay.py``), its outputs written to a new log and diffed against the logged
outputs (within ``process_replay.TOLERANCES``, samples paired by stamp) or against a reference
log of outputs (``--diff REF``: exactly, paired in order). Exit 1 when the diff fails.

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
import typing
from pathlib import Path

import zenoh

from common import argtypes, cores
from common import messages as m
from common.bus import Node, bus_from_env
from common.keys import KEYS
from common.mcaplog import LogWriter, format_info, log_info, process_records, read_log
from common.process_replay import TOLERANCES, Exchange, Record, ReplayResult, diff, replay

RESTART_S = 5.0


def log_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="covnav log", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="channels, message counts and time spans of a log")
    info.add_argument("log", type=_existing_file, help="a covnav .mcap log")
    cut = sub.add_parser("cut", help="a slice of a log: some keys, a span of sim time")
    cut.add_argument("log", type=_existing_file, help="a covnav .mcap log")
    cut.add_argument("-o", "--out", required=True, help="the new log")
    cut.add_argument("--keys", default="", help="registry keys to keep, comma-separated "
                     "(default: all); query records are kept when query_log is among them")
    cut.add_argument("--start", type=float, default=0.0, help="first sim second to keep")
    cut.add_argument("--end", type=float, default=float("inf"), help="last sim second to keep")
    args = parser.parse_args(argv)
    if args.command == "cut":
        keys = [k for k in args.keys.split(",") if k] or None
        unknown = sorted(set(keys or ()) - set(KEYS))
        if unknown:
            cut.error(f"argument --keys: not registry keys: {', '.join(unknown)}")
        kept = cut_log(args.log, args.out, keys=keys, start_s=args.start, end_s=args.end)
        print(f"covnav log cut: {kept} records -> {args.out}", file=sys.stderr)
        return 0
    try:
        print(format_info(args.log, log_info(args.log)))
    except (ValueError, OSError) as exc:  # mcap raises ValueError subclasses for a bad file
        print(f"covnav log info: {args.log}: {exc}", file=sys.stderr)
        return 1
    return 0


def replay_main(argv: list[str]) -> int:
    split = argv.index("--") if "--" in argv else len(argv)
    argv, options = argv[:split], argv[split + 1:]
    parser = argparse.ArgumentParser(prog="covnav replay", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log", type=_existing_file, help="a covnav .mcap log")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--live", action="store_true", help="re-publish the log onto the bus")
    mode.add_argument("--service", metavar="NAME", choices=sorted(cores.SERVICES),
                      help="feed one service's logged inputs into its core, in-process")
    parser.add_argument("--diff", metavar="REF", type=_existing_file,
                        help="--service: diff against this log of reference outputs, exactly "
                        "(default: against the outputs logged in LOG, within tolerances)")
    parser.add_argument("--out", metavar="FILE",
                        help="--service: where the replayed outputs go (default: "
                        "out/replay/<log>.<service>.mcap)")
    parser.epilog = ("--service NAME ... -- OPTIONS: the service's own options after --, e.g. "
                     "-- --planner pure_pursuit (else its defaults and COVNAV_<SERVICE>_* env)")
    parser.add_argument("--speed", type=argtypes.positive_float, default=1.0,
                        help="sim seconds per wall second (--live)")
    parser.add_argument("--keys", default="", help="only these registry keys, comma-separated "
                        "(default: all)")
    args = parser.parse_args(argv)
    args.options = options
    if options and not args.service:
        parser.error("options after -- are the service's, for --service")
    if args.service:
        return _replay_service(parser, args)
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


def cut_log(path: str | Path, out: str | Path, *, keys: list[str] | None, start_s: float,
            end_s: float) -> int:
    """Copy the records of ``keys`` stamped in [start_s, end_s] (records without a stamp, i.e.
    stamp 0, are kept: a map reply is answered before time runs); the count kept."""
    writer = LogWriter(out)
    kept = 0
    try:
        for record in read_log(path, keys=keys):
            if record.sim_stamp_s and not start_s <= record.sim_stamp_s <= end_s:
                continue
            writer.write(KEYS[record.key], record.topic, record.payload, wall_ns=record.wall_ns,
                         stamp_s=record.sim_stamp_s)
            kept += 1
    finally:
        writer.close()
    return kept


def _replay_service(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    options = args.options
    out = Path(args.out or Path("out/replay") / f"{Path(args.log).stem}.{args.service}.mcap")
    try:
        result, logged, spec_keys = replay_service(args.log, args.service, options)
    except (ValueError, OSError) as exc:
        print(f"covnav replay: {args.log}: {exc}", file=sys.stderr)
        return 1
    out.parent.mkdir(parents=True, exist_ok=True)
    write_outputs(out, result.outputs)
    print(f"covnav replay: {args.service}: {result.inputs_fed} inputs fed, {result.steps} steps, "
          f"{len(result.outputs)} outputs -> {out}", file=sys.stderr)
    if args.diff:
        report = diff(records_of(process_records(args.diff)), result.outputs, keys=spec_keys)
        print(f"against the reference {args.diff} (exact):")
    else:
        report = diff(logged, result.outputs, tolerances=TOLERANCES, keys=spec_keys,
                      by_stamp=True)
        print(f"against the outputs logged in {args.log} (tolerances {TOLERANCES or 'none'}; "
              f"live inputs reach a service in an order the log does not fix exactly):")
    print(report.report())
    return 0 if report.ok else 1


def replay_service(log: str | Path, service: str,
                   options: list[str] | None = None) -> tuple[ReplayResult, list[Record], list[str]]:
    """Replay ``log`` into ``service``'s core: the result, the outputs the log holds for the
    same keys, and those keys (published outputs and served queries)."""
    records = list(process_records(log))
    result = replay(lambda ports: cores.build(service, ports, options or []), records,
                    service=service)
    keys = list(result.output_keys)
    return result, records_of(records, keys), keys


def records_of(records: typing.Iterable[Record],
               keys: typing.Iterable[str] | None = None) -> list[Record]:
    """The records (of ``keys``): published samples and answered queries."""
    wanted = set(keys) if keys is not None else None
    return [r for r in records if wanted is None or r.name in wanted]


def write_outputs(path: str | Path, records: typing.Iterable[Record], *, robot: str = "r1") -> None:
    """A log of replayed outputs: published samples on their keys, answered queries as query
    records (``process_records`` reads both back)."""
    writer = LogWriter(path, range_images=False)
    log_key = KEYS["query_log"]
    try:
        for record in records:
            if isinstance(record, Exchange):
                query = m.QueryRecord(stamp=record.reply.stamp, service="replay", key=record.name,
                                      request=m.encode(record.request),
                                      reply=m.encode(record.reply))
                writer.write(log_key, log_key.expr(robot), m.encode(query), wall_ns=record.log_ns)
            else:
                k = KEYS[record.name]
                writer.write(k, k.expr(robot), m.encode(record.msg), wall_ns=record.log_ns)
    finally:
        writer.close()


def _existing_file(text: str) -> str:
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    return text
