"""coverage_tracker: paints the footprint along the pose stream; publishes coverage progress.

Reads:  covnav/map (query, once), covnav/<robot>/localizer/pose (PoseEstimate, the belief),
        covnav/<robot>/sim/ground_truth (GroundTruth, for evaluation)
Writes: covnav/<robot>/coverage/progress (CoverageProgress), covnav/<robot>/coverage/map
Serves: covnav/<robot>/coverage/command (reset: a new mission with its region; status: the covered
        mask; uncovered: the still uncovered free cells of a given section)
Progress is measured over the free cells of the region (the a-priori map, not eroded). The state
is saved atomically every ``save_interval_s`` of sim time and on exit, and restored on start, so a
SIGKILL loses at most one interval. Time is the latest pose's stamp (the Node drops poses stamped
ahead of the sim clock; the schedules re-anchor when stamps go back, as after a sim restart).
"""

from __future__ import annotations

import dataclasses
import logging
import sys
from pathlib import Path

from common import messages as m
from common.bus import Fifo, Node
from common.grid import decode_png, encode_png
from common.mapclient import fetch_map
from common.robot import PANTHER
from common.service import run
from common.timesanity import Every
from services.coverage_tracker.config import TrackerConfig
from services.coverage_tracker.store import TrackerState, load_state, save_state
from services.coverage_tracker.tracker import CoverageTrack, covered_fraction

log = logging.getLogger("covnav.coverage_tracker")


def make_loop(node: Node, cfg: TrackerConfig):
    known = fetch_map(node, timeout_s=cfg.map_timeout_s)
    return TrackerLoop(node, cfg, known)


class TrackerLoop:
    def __init__(self, node: Node, cfg: TrackerConfig, known) -> None:
        self.node, self.cfg, self.known = node, cfg, known
        self.free = known.occupancy.free
        self.region = known.region & self.free
        self.mission_id = ""
        self.belief = CoverageTrack(known.spec, PANTHER, cfg.max_jump_m)
        self.truth = CoverageTrack(known.spec, PANTHER, cfg.max_jump_m)
        self.poses = node.subscribe("pose", Fifo[m.PoseEstimate](512), accept=_valid_pose)
        self.gt = node.subscribe("ground_truth", Fifo[m.GroundTruth](512))
        self.progress_pub = node.publisher("progress")
        self.map_pub = node.publisher("coverage_map")
        self.commands = node.queryable("coverage_cmd")
        self.stamp = 0.0
        self.progress_due = Every(1.0 / cfg.progress_hz)
        self.map_due = Every(1.0 / cfg.map_hz)
        self.state_path = Path(cfg.state_path.format(robot=node.bus.robot)) if cfg.state_path else None
        self.save_due = Every(cfg.save_interval_s)
        self._restore()

    def _restore(self) -> None:
        state = load_state(self.state_path, self.free.shape) if self.state_path else None
        if state is None:
            return
        self.mission_id, self.region = state.mission_id, state.region & self.free
        self.belief.covered[:] = state.belief
        self.truth.covered[:] = state.truth
        log.info("restored mission %r from %s: %.3f covered", self.mission_id, self.state_path,
                 covered_fraction(self.belief.covered, self.region))

    def save(self) -> None:
        if self.state_path is not None:
            save_state(self.state_path, TrackerState(self.mission_id, self.region, self.belief.covered,
                                                     self.truth.covered, self.stamp))

    def close(self) -> None:
        self.save()

    def step(self, timeout_s: float) -> bool:
        self.commands.poll(self._on_command, self._invalid)
        got = False
        for gt in self.gt.drain():
            self.truth.add_pose(gt.x_m, gt.y_m, gt.yaw_rad)
        pose = self.poses.get(timeout_s)
        while pose is not None:
            self.belief.add_pose(pose.x_m, pose.y_m, pose.yaw_rad)
            self.stamp = pose.stamp
            got = True
            pose = self.poses.get()
        if got:
            self._publish()
            if self.save_due.due(self.stamp):
                self.save()
        return got

    def _publish(self) -> None:
        if self.progress_due.due(self.stamp):
            area = self.known.spec.cell_area_m2
            frac = covered_fraction(self.belief.covered, self.region)
            self.progress_pub.put(m.CoverageProgress(
                stamp=self.stamp, fraction=frac, covered_m2=frac * self.region.sum() * area,
                region_m2=float(self.region.sum() * area),
                gt_fraction=covered_fraction(self.truth.covered, self.region),
                mission_id=self.mission_id))
        if self.map_due.due(self.stamp):
            self.map_pub.put(m.CoverageMap(stamp=self.stamp, mission_id=self.mission_id,
                                           covered_png=encode_png(self.belief.covered > 0)))

    def _on_command(self, req: m.Message) -> m.CoverageStatus:
        assert isinstance(req, m.CoverageCommand)
        if req.action == "reset":
            if req.region_png:
                try:
                    region = decode_png(req.region_png) > 127
                except ValueError as exc:
                    return self._status("INVALID_REQUEST", f"region: {exc}")
                if region.shape != self.free.shape:
                    return self._status("INVALID_REQUEST",
                                        f"region is {region.shape}, map is {self.free.shape}")
                self.region = region & self.free
            self.belief.reset()
            self.truth.reset()
            self.mission_id = req.mission_id
            self.progress_due.restart()
            self.map_due.restart()
            self.save()
            return self._status("OK", f"reset for mission {req.mission_id!r}")
        if req.action == "status":
            return self._status("OK", "")
        if req.action == "uncovered":
            return self._uncovered(req.region_png)
        return self._status("INVALID_REQUEST",
                            f"unknown action {req.action!r} (reset | status | uncovered)")

    def _uncovered(self, section_png: bytes) -> m.CoverageStatus:
        """Free cells of the section (default: the region) that are not covered yet, as the mask."""
        section = self.region
        if section_png:
            try:
                section = decode_png(section_png) > 127
            except ValueError as exc:
                return self._status("INVALID_REQUEST", f"section: {exc}")
            if section.shape != self.free.shape:
                return self._status("INVALID_REQUEST",
                                    f"section is {section.shape}, map is {self.free.shape}")
        uncovered = section & self.free & (self.belief.covered == 0)
        status = self._status("OK", f"{int(uncovered.sum())} cells uncovered")
        return dataclasses.replace(status, covered_png=encode_png(uncovered))

    def _status(self, code: str, message: str) -> m.CoverageStatus:
        return m.CoverageStatus(stamp=self.stamp, code=code, message=message,
                                mission_id=self.mission_id,
                                covered_png=encode_png(self.belief.covered > 0),
                                fraction=covered_fraction(self.belief.covered, self.region))

    def _invalid(self, reason: str) -> m.CoverageStatus:
        return self._status("INVALID_REQUEST", reason)


def _valid_pose(pose: m.PoseEstimate) -> str | None:
    return None if pose.valid else "pose marked invalid"


def main(argv: list[str] | None = None) -> int:
    return run("coverage_tracker", TrackerConfig, make_loop, argv, description=__doc__ or "")


if __name__ == "__main__":
    sys.exit(main())
