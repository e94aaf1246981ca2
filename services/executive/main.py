"""executive: the mission behaviour tree — split the area into sections, plan, execute, replan
what is still uncovered, until nothing coverable is left.

Reads:  covnav/map (query, once), covnav/<robot>/sim/clock, covnav/<robot>/localizer/pose,
        covnav/<robot>/local_planner/status; queries covnav/<robot>/coverage/command and
        covnav/<robot>/planner/coverage
Writes: covnav/<robot>/local_planner/goal, covnav/<robot>/executive/plan,
        covnav/<robot>/executive/state (mission state + tree snapshot),
        covnav/<robot>/executive/area (the mission's area of interest, at the state rate)
Serves: covnav/<robot>/executive/mission (start | pause | resume | cancel | status)
The tree ticks at ``tick_hz`` of sim time, paced by the clock (the Node refuses clock samples
that jump without a declared reset; ``Every`` re-anchors the pacing when the sim restarts).
"""

from __future__ import annotations

import logging
import sys

import py_trees
from py_trees.common import Status

from common import messages as m
from common.bus import Node, RequestError
from common.grid import decode_png
from common.mapclient import fetch_map
from common.service import run
from common.timesanity import Every
from services.executive.config import ExecutiveConfig
from services.executive.ports import BusPorts
from services.executive.tree import Mission, create_root, outcome, snapshot

log = logging.getLogger("covnav.executive")


def make_loop(node: Node, cfg: ExecutiveConfig):
    known = fetch_map(node, timeout_s=cfg.map_timeout_s)
    return ExecutiveLoop(node, cfg, BusPorts(node, cfg, known)).step


class ExecutiveLoop:
    def __init__(self, node: Node, cfg: ExecutiveConfig, ports: BusPorts) -> None:
        self.node, self.cfg, self.ports = node, cfg, ports
        self.commands = node.queryable("mission")
        self.state_pub = node.publisher("executive_state")
        self.mission: Mission | None = None
        self.root: py_trees.behaviour.Behaviour | None = None
        self.state = m.MissionState.IDLE
        self.tick_due = Every(1.0 / cfg.tick_hz)
        self.state_due = Every(1.0 / cfg.state_hz)

    def step(self, timeout_s: float) -> bool:
        self.commands.poll(self._on_command, self._invalid)
        clock = self.ports.clock.take_new(timeout_s)
        if clock is None or not self.tick_due.due(clock.stamp):
            return False
        if self.state is m.MissionState.RUNNING:
            self._tick()
        if self.state_due.due(clock.stamp):
            self.state_pub.put(self._state_msg())
            if self.state in (m.MissionState.RUNNING, m.MissionState.PAUSED):
                self.ports.publish_area()  # late joiners (a swapped-in local planner) get it too
        return True

    def _tick(self) -> None:
        assert self.root is not None and self.mission is not None
        self.ports.refresh()
        self.root.tick_once()
        if self.root.status == Status.SUCCESS:
            self._end(outcome(self.mission))
        elif self.root.status == Status.FAILURE:
            self._end(m.MissionState.FAILED)

    def _end(self, state: m.MissionState) -> None:
        self.state = state
        mission = self.mission
        assert mission is not None
        log.info("mission %s %s: %d plans, %d/%d waypoints reached (failed by reason: %s), "
                 "sections given up: %s", mission.mission_id, state.value, mission.plans,
                 mission.waypoints_reached, mission.waypoints_total,
                 {k.value: v for k, v in mission.waypoints_failed_by_reason.items()} or "none",
                 [f"{g.section} {g.reason.value}" for g in mission.sections_given_up] or "none")
        self.state_pub.put(self._state_msg())

    def _on_command(self, req: m.Message) -> m.ExecutiveState:
        assert isinstance(req, m.MissionCommand)
        if req.command == "start":
            return self._start(req)
        if req.command in ("pause", "resume", "cancel") and self.root is None:
            return self._state_msg(f"no mission to {req.command}")
        assert self.root is not None or req.command == "status"
        if req.command == "pause" and self.state is m.MissionState.RUNNING \
                and self.root is not None:
            self.root.stop(Status.INVALID)  # cancels the current goal; resume replans
            self.state = m.MissionState.PAUSED
        elif req.command == "resume" and self.state is m.MissionState.PAUSED:
            self.state = m.MissionState.RUNNING
        elif req.command == "cancel" and self.root is not None:
            self.root.stop(Status.INVALID)
            self.state = m.MissionState.CANCELED
        elif req.command != "status":
            return self._state_msg(f"cannot {req.command!r} while {self.state.value}")
        return self._state_msg()

    def _start(self, req: m.MissionCommand) -> m.ExecutiveState:
        if self.state in (m.MissionState.RUNNING, m.MissionState.PAUSED) \
                and self.mission is not None:
            return self._state_msg(f"mission {self.mission.mission_id} is {self.state.value}; "
                                   f"cancel first")
        try:
            region = decode_png(req.region_png) > 127 if req.region_png else None
        except ValueError as exc:
            return self._state_msg(f"region: {exc}")
        if req.sections < 1:
            return self._state_msg(f"sections must be >= 1, got {req.sections}")
        if region is not None and region.shape != self.ports.known.region.shape:
            return self._state_msg(f"region is {region.shape}, map is {self.ports.known.region.shape}")
        try:
            reset = self.node.request("coverage_cmd", m.CoverageCommand(
                stamp=self.ports.now(), action=m.CoverageAction.RESET, mission_id=req.mission_id,
                region_png=req.region_png), timeout_s=5.0)
        except RequestError as exc:
            return self._state_msg(f"coverage tracker: {exc}")
        if not isinstance(reset, m.CoverageStatus) or reset.code != m.CoverageCode.OK:
            return self._state_msg(f"coverage tracker refused the reset: {reset}")
        self.ports.mission = req
        self.ports.set_area(req.mission_id, region)
        self.mission = Mission(req.mission_id, req.algorithm, req.sections, region)
        self.root = create_root(self.cfg, self.mission, self.ports)
        self.state = m.MissionState.RUNNING
        log.info("mission %s started: %s, %d sections", req.mission_id, req.algorithm, req.sections)
        return self._state_msg()

    def _invalid(self, reason: str) -> m.ExecutiveState:
        return self._state_msg(f"invalid mission command: {reason}")

    def _state_msg(self, message: str = "") -> m.ExecutiveState:
        mission = self.mission
        if mission is None:
            return m.ExecutiveState(stamp=self.ports.now(), mission_state=self.state, message=message)
        return m.ExecutiveState(
            stamp=self.ports.now(), mission_id=mission.mission_id, mission_state=self.state,
            message=message or mission.message, section=mission.section,
            sections_total=len(mission.sections), plans=mission.plans,
            waypoint_index=mission.waypoint, waypoints_total=mission.waypoints_total,
            waypoints_reached=mission.waypoints_reached, waypoints_failed=mission.waypoints_failed,
            waypoints_failed_by_reason=dict(sorted(mission.waypoints_failed_by_reason.items())),
            sections_given_up=list(mission.sections_given_up),
            tree=snapshot(self.root) if self.root is not None else [])


def main(argv: list[str] | None = None) -> int:
    return run("executive", ExecutiveConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
