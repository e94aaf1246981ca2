"""The coverage tracker's core: paints the footprint along the pose stream, on the runner
(``common.runner``).

Inputs: the localizer's poses (the trigger, every one queued: each is painted, and the newest
one's stamp is the core's time) and the ground-truth poses (every one, painted at the next pose
step). Outputs: the covered fraction of the region at ``progress_hz`` and the covered mask at
``map_hz``. Serves the coverage command: reset (a new mission with its region; the covered cells
are wiped unless ``keep_covered``), status (the covered mask), uncovered (the still uncovered
free cells of a section).
The state is saved every ``save_interval_s`` of sim time and on ``close``, and restored on start.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from common import messages as m
from common.grid import decode_png, encode_png
from common.mapclient import KnownMap, fetch_map
from common.robot import PANTHER
from common.runner import Input, Inputs, Out, Ports, Spec, outputs_of
from common.timesanity import Every
from services.coverage_tracker.config import TrackerConfig
from services.coverage_tracker.store import TrackerState, load_state, save_state
from services.coverage_tracker.tracker import CoverageTrack, covered_fraction

log = logging.getLogger("covnav.coverage_tracker")

POSE_QUEUE = 512  # poses between two steps (one per step while the loop keeps up)
TRUTH_QUEUE = 1024  # ground-truth poses are taken at pose steps: 20 s of 50 Hz without a pose


def make_core(cfg: TrackerConfig, ports: Ports) -> TrackerCore:
    """The core on the map ``covnav/map`` gives (asked once, at start), its state restored."""
    known = fetch_map(ports, timeout_s=cfg.map_timeout_s)
    state_path = Path(cfg.state_path.format(robot=ports.robot)) if cfg.state_path else None
    return TrackerCore(cfg, known, state_path=state_path)


class InvalidRequest(ValueError):
    """A coverage command the tracker cannot act on (answered INVALID_REQUEST)."""


class TrackerCore:
    def __init__(self, cfg: TrackerConfig, known: KnownMap, *, state_path: Path | None) -> None:
        self.spec = Spec(
            inputs=(Input("pose", queue=POSE_QUEUE, accept=_valid_pose),
                    Input("ground_truth", queue=TRUTH_QUEUE)),
            trigger="pose", outputs=("progress", "coverage_map"), serves=("coverage_cmd",))
        self.known = known
        self.free = known.occupancy.free
        self.region = known.region & self.free
        self.mission_id = ""
        self.belief = CoverageTrack(known.spec, PANTHER, cfg.max_jump_m)
        self.truth = CoverageTrack(known.spec, PANTHER, cfg.max_jump_m)
        self.stamp = 0.0  # of the newest pose painted
        self.progress_due = Every(1.0 / cfg.progress_hz)
        self.map_due = Every(1.0 / cfg.map_hz)
        self.save_due = Every(cfg.save_interval_s)
        self.state_path = state_path
        self._restore()

    def step(self, now_s: float, inputs: Inputs) -> list[Out]:
        for gt in inputs.new("ground_truth"):
            self.truth.add_pose(gt.x_m, gt.y_m, gt.yaw_rad)
        for pose in inputs.new("pose"):
            self.belief.add_pose(pose.x_m, pose.y_m, pose.yaw_rad)
        self.stamp = now_s
        out = outputs_of([self._progress(now_s), self._map(now_s)])
        if self.save_due.due(now_s):
            self.save()
        return out

    def handle(self, name: str, request: m.CoverageCommand, now_s: float) -> m.CoverageStatus:
        try:
            if request.action == m.CoverageAction.RESET:
                return self._reset(request, now_s)
            if request.action == m.CoverageAction.UNCOVERED:
                return self._uncovered(request.region_png, now_s)
            return self._status(now_s, m.CoverageCode.OK, "")
        except InvalidRequest as exc:
            return self._status(now_s, m.CoverageCode.INVALID_REQUEST, str(exc))

    def invalid(self, name: str, reason: str) -> m.CoverageStatus:
        return self._status(self.stamp, m.CoverageCode.INVALID_REQUEST, reason)

    def close(self) -> None:
        self.save()

    def save(self) -> None:
        if self.state_path is not None:
            save_state(self.state_path, TrackerState(self.mission_id, self.region, self.belief.covered,
                                                     self.truth.covered, self.stamp))

    def _restore(self) -> None:
        state = load_state(self.state_path, self.free.shape) if self.state_path else None
        if state is None:
            return
        self.mission_id, self.region = state.mission_id, state.region & self.free
        self.belief.covered[:] = state.belief
        self.truth.covered[:] = state.truth
        log.info("restored mission %r from %s: %.3f covered", self.mission_id, self.state_path,
                 covered_fraction(self.belief.covered, self.region))

    def _progress(self, now_s: float) -> Out | None:
        if not self.progress_due.due(now_s):
            return None
        area = self.known.spec.cell_area_m2
        frac = covered_fraction(self.belief.covered, self.region)
        return ("progress", m.CoverageProgress(
            stamp=now_s, fraction=frac, covered_m2=frac * self.region.sum() * area,
            region_m2=float(self.region.sum() * area),
            gt_fraction=covered_fraction(self.truth.covered, self.region),
            mission_id=self.mission_id))

    def _map(self, now_s: float) -> Out | None:
        if not self.map_due.due(now_s):
            return None
        return ("coverage_map", m.CoverageMap(stamp=now_s, mission_id=self.mission_id,
                                              covered_png=encode_png(self.belief.covered > 0)))

    def _reset(self, request: m.CoverageCommand, now_s: float) -> m.CoverageStatus:
        if request.region_png:
            self.region = self._mask(request.region_png, "region") & self.free
        if not request.keep_covered:
            self.belief.reset()
            self.truth.reset()
        self.mission_id = request.mission_id
        self.progress_due.restart()
        self.map_due.restart()
        self.save()
        kept = f", {covered_fraction(self.belief.covered, self.region):.3f} covered kept" \
            if request.keep_covered else ""
        return self._status(now_s, m.CoverageCode.OK,
                            f"reset for mission {request.mission_id!r}{kept}")

    def _uncovered(self, section_png: bytes, now_s: float) -> m.CoverageStatus:
        """Free cells of the section (default: the region) that are not covered yet, as the mask."""
        section = self._mask(section_png, "section") if section_png else self.region
        uncovered = section & self.free & (self.belief.covered == 0)
        status = self._status(now_s, m.CoverageCode.OK, f"{int(uncovered.sum())} cells uncovered")
        return dataclasses.replace(status, covered_png=encode_png(uncovered))

    def _mask(self, png: bytes, what: str) -> np.ndarray:
        """A mask on the map grid from a request; InvalidRequest when it does not decode or fit."""
        try:
            mask = decode_png(png) > 127
        except ValueError as exc:
            raise InvalidRequest(f"{what}: {exc}") from None
        if mask.shape != self.free.shape:
            raise InvalidRequest(f"{what} is {mask.shape}, map is {self.free.shape}")
        return mask

    def _status(self, now_s: float, code: m.CoverageCode, message: str) -> m.CoverageStatus:
        return m.CoverageStatus(stamp=now_s, code=code, message=message,
                                mission_id=self.mission_id,
                                covered_png=encode_png(self.belief.covered > 0),
                                fraction=covered_fraction(self.belief.covered, self.region))


def _valid_pose(pose: m.PoseEstimate) -> str | None:
    return None if pose.valid else "pose marked invalid"
