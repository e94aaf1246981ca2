"""Direct-goal benchmark against a running stack: ``python -m bench.local_planner_mission``.

Starts sim, perception, localizer (ground truth) and local_planner from compose.yaml on a private
Zenoh group, sends a fixed sequence of goals in indoor_square (6 m × 6 m room, start (1, 1, 0)) —
long straight runs, 90° and 180° turns, goals 0.57 m from two walls, a short 0.1 m goal, a reverse
excursion — one at a time like the executive (re-sent every second until a status arrives), and
prints per goal: outcome, reason, sim and wall seconds, and where the sim time went, classified
from the ``cmd_vel`` stream (forward, reverse, turning in place, stopped) with the mean forward
speed. Ends with the totals.
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import time
from dataclasses import dataclass, field, replace

from common import messages as m
from common.bus import Fifo, Latest, Node, Publisher, bus_from_env
from common.launcher import Stack, load_compose

SERVICES = ("sim", "perception", "localizer", "local_planner")
# (x_m, y_m, tolerance_m, reverse): tolerances as the executive sends them.
GOALS: tuple[tuple[float, float, float, bool], ...] = (
    (4.0, 1.0, 0.35, False),  # 3 m straight
    (5.43, 0.57, 0.15, False),  # into the corner, 0.57 m from two walls
    (5.43, 2.0, 0.15, False),  # leave the corner: 90° turn
    (5.43, 2.1, 0.15, False),  # a 0.1 m goal
    (1.0, 2.1, 0.35, False),  # 180° turn then 4.4 m
    (0.57, 5.43, 0.15, False),  # corner again
    (1.12, 5.43, 0.15, False),  # leave it sideways (90°)
    (1.12, 0.57, 0.15, False),  # 180°-ish turn, 4.9 m
    (1.12, 1.5, 0.15, False),  # leave the lower wall
)


@dataclass
class GoalTiming:
    """Sim seconds spent per motion class while one goal ran."""

    seconds: dict[str, float] = field(
        default_factory=lambda: {"forward": 0.0, "reverse": 0.0, "turn": 0.0, "stopped": 0.0}
    )
    forward_m: float = 0.0
    last_stamp: float | None = None

    def add(self, cmd: m.CmdVel) -> None:
        if self.last_stamp is not None and 0.0 < cmd.stamp - self.last_stamp < 0.5:
            dt = cmd.stamp - self.last_stamp
            self.seconds[_motion_class(cmd)] += dt
            self.forward_m += max(cmd.v_mps, 0.0) * dt
        self.last_stamp = cmd.stamp


def _motion_class(cmd: m.CmdVel) -> str:
    if cmd.v_mps > 0.05:
        return "forward"
    if cmd.v_mps < -0.05:
        return "reverse"
    return "turn" if abs(cmd.w_radps) > 0.1 else "stopped"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else "")
    parser.add_argument("--planner", default="dwa", help="dwa | pure_pursuit")
    parser.add_argument("--timeout-s", type=float, default=60.0, help="per goal [sim s]")
    parser.add_argument("--log", default="/tmp/bench_mission_stack.log", help="stack output")
    parser.add_argument("--trace", action="store_true", help="local_planner at DEBUG (per cycle)")
    args = parser.parse_args()
    group = f"224.0.0.224:{random.Random().randrange(20_000, 60_000)}"
    env = {
        "COVNAV_SIM_SPEED": "max",
        "COVNAV_LOCAL_PLANNER_PLANNER": args.planner,
        "COVNAV_LOCALIZER_METHOD": "ground_truth",
        "COVNAV_ZENOH_GROUP": group,
        "COVNAV_SIM_CHECKPOINT_PATH": "",  # each bench run starts at the world's start
    }
    specs = [s for s in load_compose() if s.name in SERVICES]
    if args.trace:
        specs = [
            replace(s, environment={**s.environment, "COVNAV_LOG_LEVEL": "DEBUG"})
            if s.name == "local_planner"
            else s
            for s in specs
        ]
    with open(args.log, "w") as log_stream:
        stack = Stack(specs, env=env, log_stream=log_stream)
        stack.start()
        try:
            with Node("bench_mission", bus_from_env(group=group)) as node:
                _run_goals(node, args.timeout_s)
        finally:
            stack.stop()
    return 0


def _run_goals(node: Node, timeout_s: float) -> None:
    pub = node.publisher("goal")
    status = node.subscribe("goal_status", Fifo[m.GoalStatus](1000))
    truth = node.subscribe("ground_truth", Latest[m.GroundTruth]())
    clock = node.subscribe("clock", Latest[m.Clock]())
    cmds = node.subscribe("cmd_vel", Fifo[m.CmdVel](10_000))
    while "local_planner" not in node.alive_services() or truth.peek() is None or clock.peek() is None:
        time.sleep(0.5)
    time.sleep(2.0)
    prev: tuple[float, float] | None = None
    totals = {"sim_s": 0.0, "wall_s": 0.0, "succeeded": 0.0}
    gt = truth.peek()
    for index, (x_m, y_m, tolerance_m, reverse) in enumerate(GOALS):
        goal = m.Goal(
            stamp=_now(clock), goal_id=f"b{index}", x_m=x_m, y_m=y_m,
            tolerance_m=tolerance_m, timeout_s=timeout_s, reverse=reverse,
            pass_through=tolerance_m >= 0.3,  # the long straight runs, as the executive flags them
            prev_x_m=prev[0] if prev else math.nan, prev_y_m=prev[1] if prev else math.nan,
        )
        sim_s, wall_s, final, timing = _run_one(node, pub, goal, status, clock, cmds)
        gt = truth.peek()
        assert gt is not None  # waited for above
        start = prev or (1.0, 1.0)
        print(
            f"{goal.goal_id} ({start[0]:.2f},{start[1]:.2f})->({x_m:.2f},{y_m:.2f}) "
            f"{final.state if final else 'none'} [{final.reason if final else ''}] "
            f"sim {sim_s:5.1f} s wall {wall_s:5.1f} s | "
            + " ".join(f"{k} {v:4.1f}" for k, v in timing.seconds.items())
            + f" | fwd {timing.forward_m / max(timing.seconds['forward'], 1e-9):.2f} m/s"
            f" | at ({gt.x_m:.2f},{gt.y_m:.2f},{gt.yaw_rad:.2f}) coll {gt.collisions}",
            flush=True,
        )
        totals["sim_s"] += sim_s
        totals["wall_s"] += wall_s
        totals["succeeded"] += int(final is not None and final.state == "succeeded")
        prev = (gt.x_m, gt.y_m)
    print(
        f"total: {totals['succeeded']:.0f}/{len(GOALS)} succeeded, sim {totals['sim_s']:.1f} s, "
        f"wall {totals['wall_s']:.1f} s, collisions {gt.collisions if gt else '?'}",
        flush=True,
    )


def _run_one(
    node: Node,
    pub: Publisher,
    goal: m.Goal,
    status: Fifo[m.GoalStatus],
    clock: Latest[m.Clock],
    cmds: Fifo[m.CmdVel],
) -> tuple[float, float, m.GoalStatus | None, GoalTiming]:
    """Send ``goal`` every second until a terminal status; returns timings and the status."""
    sim_t0, wall_t0 = _now(clock), time.monotonic()
    cmds.drain()
    timing, final, next_send = GoalTiming(), None, 0.0
    while final is None and time.monotonic() - wall_t0 < goal.timeout_s * 3:
        if time.monotonic() >= next_send:
            pub.put(goal)
            next_send = time.monotonic() + 1.0
        reply = status.get(0.05)
        if reply is not None and reply.goal_id == goal.goal_id and reply.state != "active":
            final = reply
        for cmd in cmds.drain():
            timing.add(cmd)
    return _now(clock) - sim_t0, time.monotonic() - wall_t0, final, timing


def _now(clock: Latest[m.Clock]) -> float:
    sample = clock.peek()
    return sample.stamp if sample is not None else math.nan


if __name__ == "__main__":
    sys.exit(main())
