"""The executive's core: the mission behaviour tree and its lifecycle, on the runner
(``common.runner``).

Inputs: the sim clock (the trigger: the tree ticks at ``tick_hz`` of its stamps), the newest pose
(where a plan starts) and every goal status of the local planner (queued). Outputs: goals, the
plan being executed, the mission state (at ``state_hz``, and when a mission ends) and the area of
interest (at the state rate while a mission runs or is paused, so that a late joiner gets it).
Serves the mission command:

- start: refused while a mission runs or is paused, for a region that does not decode or fit the
  map, for fewer than one section, an unknown execution, or when the tracker does not take the
  reset; else the tracker is reset (wiped, or keeping its coverage with ``keep_coverage``), the
  area goes out and the tree (``tree.create_root``) starts;
- pause: stops the tree (its current goal is canceled); resume ticks it again, which goes on
  with the same plan from the waypoint it was driving to (under new goal ids);
- cancel: stops the tree for good; status: the state.

What a query sends (the area of a start, the cancel goal of a pause) goes out with the next step.

The mission is checkpointed (``checkpoint.py``, at ``checkpoint_path``) at every change of state,
section or plan, every ``checkpoint_interval_s`` of sim time while it runs, and on ``close``. A
core built with a checkpoint there (and without ``fresh``) takes its mission up again: running
or paused as it was, the same sections, and the plan it was executing from the checkpoint's
waypoint, under the same goal ids (the local planner answers those it finished meanwhile with
their result, and goes on with the one it is driving to); the tracker keeps its coverage.
"""

from __future__ import annotations

import logging
from pathlib import Path

import py_trees
from py_trees.common import Status

from common import messages as m
from common.grid import decode_png
from common.mapclient import KnownMap, fetch_map
from common.runner import Input, Inputs, Out, Ports, RequestError, Spec
from common.timesanity import Every
from services.executive import checkpoint
from services.executive.config import EXECUTIONS, ExecutiveConfig
from services.executive.ports import TreePorts
from services.executive.tree import Mission, create_root, outcome, snapshot

log = logging.getLogger("covnav.executive")

STATUS_QUEUE = 1024  # goal statuses between two steps
RESET_TIMEOUT_S = 5.0  # wall seconds the tracker has to take a start's reset


def make_core(cfg: ExecutiveConfig, ports: Ports) -> ExecutiveCore:
    """The core on the map ``covnav/map`` gives (asked once, at start), with the mission of its
    checkpoint resumed (unless ``cfg.fresh``)."""
    path = Path(cfg.checkpoint_path.format(robot=ports.robot)) if cfg.checkpoint_path else None
    return ExecutiveCore(cfg, fetch_map(ports, timeout_s=cfg.map_timeout_s), ports,
                         checkpoint_path=path)


class Refused(Exception):
    """A mission command the executive does not carry out (the reply says why)."""


class ExecutiveCore:
    def __init__(self, cfg: ExecutiveConfig, known: KnownMap, requests: Ports, *,
                 checkpoint_path: Path | None = None) -> None:
        self.spec = Spec(
            inputs=(Input("clock"), Input("pose", max_age_s=0),
                    Input("goal_status", queue=STATUS_QUEUE)),
            trigger="clock", rate_hz=cfg.tick_hz,
            outputs=("goal", "plan", "executive_state", "area"), serves=("mission",),
            watch_alive=True)
        self.cfg, self.requests = cfg, requests
        self.ports = TreePorts(cfg, known, requests)
        self.mission: Mission | None = None
        self.root: py_trees.behaviour.Behaviour | None = None
        self.state = m.MissionState.IDLE
        self.state_due = Every(1.0 / cfg.state_hz)
        self.seen_alive: set[str] = set()  # every service whose liveliness token was up
        self.services_down: list[str] = []  # of those, the ones whose token is gone now
        self.checkpoint_path = checkpoint_path
        self.checkpoint_due = Every(cfg.checkpoint_interval_s)
        self.checkpointed: tuple | None = None  # what the last checkpoint was written for
        self.checkpoint_failing = False  # the last write failed (logged once)
        if checkpoint_path is not None and cfg.fresh:
            log.info("fresh start: the checkpoint %s, if any, is not resumed", checkpoint_path)
        elif checkpoint_path is not None:
            self._resume(checkpoint_path)

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        self.ports.refresh(now_s, inputs)
        self._note_alive(inputs.alive)
        if self.state is m.MissionState.RUNNING:
            self._tick()
            self._checkpoint_if_due(now_s)
        if self.state_due.due(now_s):
            self.ports.emit("executive_state", self._state_msg())
            if self.state in (m.MissionState.RUNNING, m.MissionState.PAUSED):
                self.ports.publish_area()  # late joiners (a swapped-in local planner) get it too
        return self.ports.take_outputs()

    def _note_alive(self, alive: frozenset[str] | None) -> None:
        """Services seen alive whose token is gone are down (a restart policy brings them back;
        the mission state says so meanwhile)."""
        if alive is None:
            return
        self.seen_alive |= alive
        down = sorted(self.seen_alive - alive)
        if down != self.services_down:
            gone, back = set(down) - set(self.services_down), set(self.services_down) - set(down)
            if gone:
                log.warning("service(s) down: %s", ", ".join(sorted(gone)))
            if back:
                log.info("service(s) back: %s", ", ".join(sorted(back)))
            self.services_down = down

    def handle(self, name: str, request: m.MissionCommand, now_s: float) -> m.ExecutiveState:
        self.ports.now_s = now_s
        try:
            if request.command == m.MissionAction.START:
                self._start(request)
            elif request.command != m.MissionAction.STATUS:
                self._control(m.MissionAction(request.command))
        except Refused as exc:
            return self._state_msg(str(exc))
        if request.command != m.MissionAction.STATUS:
            self._write_checkpoint()
        return self._state_msg()

    def close(self) -> None:
        """On the way out: the mission as it is now."""
        self._write_checkpoint()

    def invalid(self, name: str, reason: str) -> m.ExecutiveState:
        return self._state_msg(f"invalid mission command: {reason}")

    def _tick(self) -> None:
        assert self.root is not None and self.mission is not None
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
        self.ports.emit("executive_state", self._state_msg())
        self._write_checkpoint()

    def _control(self, action: m.MissionAction) -> None:
        """Pause, resume or cancel the mission; Refused when there is none or its state forbids."""
        if self.mission is None:
            raise Refused(f"no mission to {action.value}")
        if self.root is not None and action is m.MissionAction.PAUSE \
                and self.state is m.MissionState.RUNNING:
            self.root.stop(Status.INVALID)  # cancels the current goal
            self.state = m.MissionState.PAUSED
        elif action is m.MissionAction.RESUME and self.state is m.MissionState.PAUSED:
            assert self.mission is not None
            self.mission.resumes += 1  # the canceled goal's id is answered "canceled" for good
            self.state = m.MissionState.RUNNING
        elif self.root is not None and action is m.MissionAction.CANCEL \
                and self.state in (m.MissionState.RUNNING, m.MissionState.PAUSED):
            self.root.stop(Status.INVALID)
            self.state = m.MissionState.CANCELED
        else:
            raise Refused(f"cannot {action.value!r} while {self.state.value}")

    def _start(self, req: m.MissionCommand) -> None:
        if self.state in (m.MissionState.RUNNING, m.MissionState.PAUSED) \
                and self.mission is not None:
            raise Refused(f"mission {self.mission.mission_id} is {self.state.value}; cancel first")
        try:
            region = decode_png(req.region_png) > 127 if req.region_png else None
        except ValueError as exc:
            raise Refused(f"region: {exc}") from None
        if req.sections < 1:
            raise Refused(f"sections must be >= 1, got {req.sections}")
        if req.execution and req.execution not in EXECUTIONS:
            raise Refused(f"execution must be one of {EXECUTIONS}, got {req.execution!r}")
        map_shape = self.ports.known.region.shape
        if region is not None and region.shape != map_shape:
            raise Refused(f"region is {region.shape}, map is {map_shape}")
        try:
            reset = self.requests.request("coverage_cmd", m.CoverageCommand(
                stamp=self.ports.now(), action=m.CoverageAction.RESET, mission_id=req.mission_id,
                region_png=req.region_png, keep_covered=req.keep_coverage),
                timeout_s=RESET_TIMEOUT_S)
        except RequestError as exc:
            raise Refused(f"coverage tracker: {exc}") from None
        if not isinstance(reset, m.CoverageStatus) or reset.code != m.CoverageCode.OK:
            raise Refused(f"coverage tracker refused the reset: {reset}")
        self.ports.mission = req
        self.ports.set_area(req.mission_id, region, max_speed_mps=req.max_speed_mps)
        self.mission = Mission(req.mission_id, req.algorithm, req.sections, region,
                               execution=req.execution or self.cfg.execution)
        self.root = create_root(self.cfg, self.mission, self.ports)
        self.state = m.MissionState.RUNNING
        log.info("mission %s started: %s, %d sections, %s execution, at most %.2f m/s%s",
                 req.mission_id, req.algorithm, req.sections, self.mission.execution,
                 self.ports.area.max_speed_mps if self.ports.area else 0,
                 f"; {reset.message}" if req.keep_coverage else "")

    def _resume(self, path: Path) -> None:
        """Take up the mission of the checkpoint at ``path``, if there is one for this map."""
        found = checkpoint.load(path, self.ports.known)
        if found is None:
            return
        mission = self.mission = found.mission
        self.state = found.state
        self.ports.mission = found.command
        self.ports.reverses = found.planner_reverses  # until the local planner says otherwise
        if not self.state.finished:
            self.ports.set_area(mission.mission_id, mission.region,
                                max_speed_mps=found.command.max_speed_mps)
            self.root = create_root(self.cfg, mission, self.ports)
            mission.message = f"resumed from the checkpoint of t={found.stamp:.1f} s sim"
        log.info("mission %s %s, from the checkpoint %s of t=%.1f s sim: section %d of %d, "
                 "%d plans, waypoint %d of %d in the current plan (%d/%d reached)",
                 mission.mission_id, "resumed " + self.state.value if not self.state.finished
                 else "ended " + self.state.value, path, found.stamp, mission.section + 1,
                 len(mission.sections), mission.plans, mission.waypoint, len(mission.plan),
                 mission.waypoints_reached, mission.waypoints_total)
        self.checkpointed = self._checkpoint_key()

    def _checkpoint_key(self) -> tuple:
        """What a checkpoint is written at once for when it changes."""
        mission = self.mission
        assert mission is not None
        return (mission.mission_id, self.state, mission.section, mission.plans,
                len(mission.sections_given_up), mission.resumes)

    def _checkpoint_if_due(self, now_s: float) -> None:
        if self.mission is not None and (self._checkpoint_key() != self.checkpointed
                                         or self.checkpoint_due.due(now_s)):
            self._write_checkpoint()

    def _write_checkpoint(self) -> None:
        if self.checkpoint_path is None or self.mission is None or self.ports.mission is None:
            return
        try:
            checkpoint.save(self.checkpoint_path, checkpoint.Checkpoint(
                stamp=self.ports.now(), state=self.state, command=self.ports.mission,
                mission=self.mission, map_key=checkpoint.map_key(self.ports.known),
                planner_reverses=self.ports.reverses))
        except OSError as exc:
            if not self.checkpoint_failing:
                log.error("cannot write the checkpoint %s (%s): a restart would not resume the "
                          "mission from here", self.checkpoint_path, exc)
            self.checkpoint_failing = True
        else:
            if self.checkpoint_failing:
                log.info("the checkpoint %s is written again", self.checkpoint_path)
            self.checkpoint_failing = False
        self.checkpointed = self._checkpoint_key()

    def _state_msg(self, message: str = "") -> m.ExecutiveState:
        mission, now_s = self.mission, self.ports.now()
        if mission is None:
            return m.ExecutiveState(stamp=now_s, mission_state=self.state, message=message,
                                    services_down=list(self.services_down))
        return m.ExecutiveState(
            stamp=now_s, mission_id=mission.mission_id, mission_state=self.state,
            message=message or mission.message, section=mission.section,
            sections_total=len(mission.sections), plans=mission.plans,
            waypoint_index=mission.waypoint, waypoints_total=mission.waypoints_total,
            waypoints_reached=mission.waypoints_reached, waypoints_failed=mission.waypoints_failed,
            waypoints_failed_by_reason=dict(sorted(mission.waypoints_failed_by_reason.items())),
            sections_given_up=list(mission.sections_given_up),
            tree=snapshot(self.root) if self.root is not None else [],
            services_down=list(self.services_down))
