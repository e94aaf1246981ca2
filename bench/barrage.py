"""``covnav bench barrage``: a mission run while a hostile session floods every key with payloads
that must be refused, then the outcomes counted (issue #21's garbage barrage).

The attacker joins the mission's multicast group and, every ``--period`` wall seconds, sends on
every published key of the registry: an empty payload, random bytes, msgpack of the wrong shape,
an array nested 100,000 deep, a payload one byte over the key's limit, the key's own message
with a NaN, with an unknown field and stamped 1e12 s; and to every queryable the same garbage as
requests, plus a 10,000 x 10,000 px coverage request. Hostile *well-formed* commands (a fake
cmd_vel, a fake goal status) are left out: only an authenticated bus keeps those off (README,
"Networked deployment").

Counted: services that died, whether the mission ended (no freeze), coverage and collisions on
ground truth, payloads sent, and the drop lines each service logged per key per second (at most
one is the target). Exit 0 when every target holds.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import math
import os
import re
import sys
import threading
from collections import Counter
from contextlib import redirect_stderr
from pathlib import Path

import msgpack
import numpy as np

from common import argtypes
from common import messages as m
from common.bus import Node, bus_from_env
from common.demo import DemoOptions, private_group, run_demo
from common.grid import encode_png
from common.keys import KEYS, Key

DROP_LINE = re.compile(r"^(\S+)\s+\| (\d\d:\d\d:\d\d) WARNING \S+: \S+: dropped .*?payloads? on "
                       r"(\S+?)(?::| \()")
TARGET_COVERAGE = 0.99


def attacks(k: Key, rng: np.random.Generator) -> list[bytes]:
    """The payloads one round sends on key ``k``: each must be refused by its reader."""
    nested = b"\x91" * 100_000 + b"\xc0"  # [[[...[nil]...]]], 100,000 deep
    payloads = [b"", rng.bytes(64), msgpack.packb({"_type": "Nope", "_v": 1}), nested,
                bytes(k.max_bytes + 1)]
    base = msgpack.unpackb(m.encode(_sample(k.message)), raw=False)
    floats = [f.name for f in dataclasses.fields(k.message) if f.type in (float, "float")]
    for name in floats[1:2] or ["stamp"]:  # a NaN in the first float field after the stamp
        payloads.append(msgpack.packb({**base, name: math.nan}))
    payloads.append(msgpack.packb({**base, "injected": 1}))
    payloads.append(msgpack.packb({**base, "stamp": 1e12}))
    return payloads


def _sample(cls: type[m.Message]) -> m.Message:
    """A valid instance of ``cls`` (arrays and PNGs filled in)."""
    kwargs: dict = {"stamp": 1.0}
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if meta.get("png"):
            kwargs[f.name] = encode_png(np.eye(4, dtype=bool))
        elif meta.get("dtype"):
            rows = meta.get("rows") or 2
            shape = (rows, meta["cols"]) if meta["cols"] else (rows,)
            kwargs[f.name] = np.zeros(shape, dtype=meta["dtype"])
    msg = cls(**kwargs)
    if isinstance(msg, m.LidarPoints):
        msg = dataclasses.replace(msg, ring=np.zeros(len(msg.points), np.uint16))
    return msg


@dataclasses.dataclass
class Barrage:
    sent: int = 0
    queries: int = 0
    rounds: int = 0


def run_barrage(group: str, stop: threading.Event, *, period_s: float, seed: int,
                result: Barrage) -> None:
    rng = np.random.default_rng(seed)
    huge = m.CoveragePlanRequest(stamp=1.0, free_png=encode_png(np.zeros((10_000, 10_000), bool)))
    with Node("barrage", bus_from_env(group=group), announce=False) as node:
        pubs = {k.name: node.session.declare_publisher(k.expr(node.bus.robot))
                for k in KEYS.values() if k.kind == "pub"}
        while not stop.wait(period_s):
            result.rounds += 1
            for k in KEYS.values():
                payloads = attacks(k, rng)
                if k.kind == "pub":
                    for payload in payloads:
                        pubs[k.name].put(payload)
                        result.sent += 1
                else:
                    for payload in payloads[:4]:  # garbage requests: refused without effect
                        node.session.get(k.expr(node.bus.robot), payload=payload, timeout=0.5)
                        result.queries += 1
            if result.rounds % 10 == 1:  # now and then the request that once starved the planner
                node.session.get(KEYS["coverage_plan"].expr(node.bus.robot),
                                 payload=m.encode(huge), timeout=2.0)
                result.queries += 1
        for pub in pubs.values():
            pub.undeclare()


def drop_lines_per_second(log_text: str) -> Counter:
    """(service, key, hh:mm:ss) -> drop lines logged, from the stack's prefixed log."""
    counts: Counter = Counter()
    for line in log_text.splitlines():
        match = DROP_LINE.match(line)
        if match:
            counts[match.groups()] += 1
    return counts


def mission_under_barrage(opts: DemoOptions, *, period_s: float,
                          seed: int) -> tuple[dict, str, dict]:
    """Run the mission of ``opts`` (its services' logs captured) under the barrage: the outcome
    figures, the stack's log and the demo's summary."""
    group = opts.group or private_group()
    opts = dataclasses.replace(opts, group=group, quiet=False)
    stop, barrage = threading.Event(), Barrage()
    attacker = threading.Thread(target=run_barrage, args=(group, stop),
                                kwargs={"period_s": period_s, "seed": seed, "result": barrage},
                                daemon=True)
    log = io.StringIO()
    attacker.start()
    try:
        with redirect_stderr(log):
            summary = run_demo(opts)
    finally:
        stop.set()
        attacker.join(10.0)
    lines = drop_lines_per_second(log.getvalue())
    return {
        "mission_state": summary.get("mission_state"),
        "coverage_true": summary.get("coverage_true") or summary.get("coverage"),
        "collisions": summary.get("collisions"),
        "services_died": summary.get("services_died"),
        "payloads_sent": barrage.sent, "queries_sent": barrage.queries, "rounds": barrage.rounds,
        "drop_lines": sum(lines.values()),
        "max_drop_lines_per_key_per_second": max(lines.values(), default=0),
        "sim_time_s": summary.get("sim_time_s"),
    }, log.getvalue(), summary


def write_results(path: Path, outcome: dict, argv: list[str], world: str,
                  load: tuple[tuple[float, ...], tuple[float, ...]]) -> None:
    targets = {"mission_state": "succeeded", "coverage_true": f">= {TARGET_COVERAGE}",
               "collisions": "0", "services_died": "none",
               "max_drop_lines_per_key_per_second": "<= 1"}
    rows = "\n".join(f"| {name} | {value} | {targets.get(name, '')} |"
                     for name, value in outcome.items())
    fmt = ", ".join
    command = " ".join(["covnav bench barrage", *argv])
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        f"# Missions under a garbage barrage\n\n"
        f"Written by `{command}` ({world}; one mission while a hostile "
        f"session floods every key; see `bench/barrage.py`). Load average before "
        f"{fmt(f'{v:.1f}' for v in load[0])}, after {fmt(f'{v:.1f}' for v in load[1])} "
        f"(2 cores).\n\n| figure | value | target |\n| --- | --- | --- |\n{rows}\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="covnav bench barrage", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="indoor_square", type=argtypes.world,
                        help="world of the mission")
    parser.add_argument("--period", type=argtypes.positive_float, default=0.5,
                        help="wall seconds between two rounds of the barrage")
    parser.add_argument("--timeout", type=argtypes.positive_float, default=900.0,
                        help="wall-clock limit of the mission [s]")
    parser.add_argument("--seed", type=argtypes.nonnegative_int, default=0,
                        help="seed of the sim and of the random payloads")
    parser.add_argument("--json", action="store_true", help="print the outcome as JSON")
    parser.add_argument("--results", default="docs/results_barrage.md",
                        help="results markdown ('' = none)")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    opts = DemoOptions(world=args.world, timeout_s=args.timeout, seed=args.seed, quiet=False)
    outcome, log_text, _summary = mission_under_barrage(opts, period_s=args.period,
                                                        seed=args.seed)
    worst = outcome["max_drop_lines_per_key_per_second"]
    ok = (outcome["mission_state"] == "succeeded" and not outcome["services_died"]
          and (outcome["coverage_true"] or 0.0) >= TARGET_COVERAGE and outcome["collisions"] == 0
          and worst <= 1)
    outcome["targets_met"] = ok
    if args.results:
        write_results(Path(args.results), outcome, argv if argv is not None else sys.argv[1:],
                      args.world, (load_before, os.getloadavg()))
    if args.json:
        print(json.dumps(outcome))
    else:
        for name, value in outcome.items():
            print(f"{name:36} {value}")
    if not ok:
        Path("out/barrage").mkdir(parents=True, exist_ok=True)
        Path("out/barrage/stack.log").write_text(log_text)
        print("targets not met: the stack's log is out/barrage/stack.log", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
