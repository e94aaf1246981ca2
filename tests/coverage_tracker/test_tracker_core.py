"""The coverage tracker's core ticked through ``common.runner.Loop`` with fake poses: painting,
the progress and map rates, the reset / status / uncovered commands, refused requests, and the
state saved and restored."""

from __future__ import annotations

import numpy as np
import pytest

from common import messages as m
from common.grid import FREE_PX, GridSpec, OccupancyMap, decode_png, encode_png
from common.mapclient import KnownMap
from common.runner import Loop
from services.coverage_tracker.config import TrackerConfig
from services.coverage_tracker.core import TrackerCore

SPEC = GridSpec(0.05, 0.0, 0.0, 200, 100)  # 10 m x 5 m, all free
CFG = TrackerConfig()


def known_map() -> KnownMap:
    image = np.full((SPEC.height, SPEC.width), FREE_PX, np.uint8)
    return KnownMap(OccupancyMap(image, SPEC), np.ones((SPEC.height, SPEC.width), bool))


def tracker(cfg: TrackerConfig = CFG, state_path=None) -> Loop:
    return Loop(TrackerCore(cfg, known_map(), state_path=state_path))


def pose(t: float, x_m: float, y_m: float = 2.5) -> m.PoseEstimate:
    return m.PoseEstimate(stamp=t, x_m=x_m, y_m=y_m, yaw_rad=0.0, covariance=np.eye(3))


def drive(loop: Loop, x0: float, x1: float, *, t0: float = 0.0, dt: float = 0.02,
          per_step: int = 1, truth_y_m: float | None = None) -> list[tuple[str, m.Message]]:
    """Poses along y = 2.5 m from x0 to x1, ``per_step`` of them offered before each tick (and the
    ground truth along ``truth_y_m`` when given); every output of the ticks."""
    out: list[tuple[str, m.Message]] = []
    xs = np.arange(x0, x1, 0.02)
    for i, x in enumerate(xs):
        t = t0 + i * dt
        if truth_y_m is not None:
            loop.offer("ground_truth", m.GroundTruth(stamp=t, x_m=float(x), y_m=truth_y_m))
        loop.offer("pose", pose(t, float(x)))
        if (i + 1) % per_step == 0 or i == len(xs) - 1:
            out.extend(loop.tick() or [])
    return out


def command(loop: Loop, **kw) -> m.CoverageStatus:
    reply = loop.answer("coverage_cmd", m.CoverageCommand(stamp=0.0, **kw))
    assert isinstance(reply, m.CoverageStatus)
    return reply


def test_every_queued_pose_is_painted_and_the_ground_truth_beside_it():
    loop = tracker()
    out = drive(loop, 1.0, 5.0, per_step=10, truth_y_m=1.0)  # ten poses a step: none lost
    progress = [msg for name, msg in out if name == "progress"][-1]
    assert isinstance(progress, m.CoverageProgress)
    row, col = SPEC.world_to_index(3.0, 2.5)
    covered = decode_png(command(loop).covered_png) > 127
    assert covered[row, col] and np.array_equal(np.unique(covered.sum(axis=0)[30:90]), [18])
    assert 0.05 < progress.fraction < 0.2 and progress.gt_fraction > 0.05
    assert progress.region_m2 == pytest.approx(50.0)
    assert progress.covered_m2 == pytest.approx(progress.fraction * 50.0)


def test_progress_and_map_go_out_at_their_sim_rates_stamped_with_the_pose():
    loop = tracker()
    out = drive(loop, 0.5, 8.5)  # 400 poses at 50 Hz: 8 s of sim time
    stamps = {name: [msg.stamp for n, msg in out if n == name] for name in ("progress", "coverage_map")}
    assert len(stamps["progress"]) == pytest.approx(8 * CFG.progress_hz, abs=1)
    assert len(stamps["coverage_map"]) == pytest.approx(8 * CFG.map_hz, abs=1)
    assert np.all(np.diff(stamps["progress"]) >= 1.0 / CFG.progress_hz - 1e-9)
    fractions = [msg.fraction for n, msg in out if n == "progress"]
    assert fractions == sorted(fractions) and fractions[-1] > fractions[0]


def test_reset_starts_a_mission_on_its_region_and_clears_the_coverage():
    loop = tracker()
    drive(loop, 1.0, 4.0)
    assert command(loop).fraction > 0.0
    region = np.zeros((SPEC.height, SPEC.width), bool)
    region[:, :100] = True  # the western half
    reply = command(loop, action="reset", mission_id="m7", region_png=encode_png(region))
    assert reply.code is m.CoverageCode.OK and reply.mission_id == "m7" and reply.fraction == 0.0
    assert "m7" in reply.message
    out = drive(loop, 1.0, 4.0, t0=10.0)
    progress = next(msg for name, msg in out if name == "progress")  # at once after the reset
    assert isinstance(progress, m.CoverageProgress)
    assert progress.mission_id == "m7" and progress.region_m2 == pytest.approx(25.0)


def test_a_reset_that_keeps_the_coverage_takes_the_new_mission_and_region_only():
    loop = tracker()
    drive(loop, 1.0, 4.0)
    covered = decode_png(command(loop).covered_png)
    region = np.zeros((SPEC.height, SPEC.width), bool)
    region[:, :100] = True
    reply = command(loop, action="reset", mission_id="m8", region_png=encode_png(region),
                    keep_covered=True)
    assert reply.code is m.CoverageCode.OK and reply.mission_id == "m8"
    assert "covered kept" in reply.message and reply.fraction > 0.1  # of the western half now
    assert np.array_equal(decode_png(reply.covered_png), covered)


def test_uncovered_answers_the_free_uncovered_cells_of_a_section():
    loop = tracker()
    drive(loop, 1.0, 4.0)
    section = np.zeros((SPEC.height, SPEC.width), bool)
    section[:, :100] = True
    reply = command(loop, action="uncovered", region_png=encode_png(section))
    uncovered = decode_png(reply.covered_png) > 127
    covered = decode_png(command(loop).covered_png) > 127
    assert reply.code is m.CoverageCode.OK and uncovered.any()
    assert not (uncovered & ~section).any() and not (uncovered & covered).any()
    assert f"{int(uncovered.sum())} cells uncovered" == reply.message
    whole = decode_png(command(loop, action="uncovered").covered_png) > 127  # no section: the region
    assert np.array_equal(whole, ~covered)


@pytest.mark.parametrize("kw, match", [
    ({"action": "reset", "region_png": encode_png(np.ones((10, 10), bool))}, "region is"),
    ({"action": "uncovered", "region_png": encode_png(np.ones((10, 10), bool))}, "section is"),
])
def test_a_mask_of_the_wrong_size_is_refused_and_changes_nothing(kw, match):
    loop = tracker()
    drive(loop, 1.0, 4.0)
    before = command(loop)
    reply = command(loop, mission_id="other", **kw)
    assert reply.code is m.CoverageCode.INVALID_REQUEST and match in reply.message
    assert reply.mission_id == before.mission_id and reply.fraction == before.fraction


def test_a_request_that_does_not_decode_is_answered_invalid():
    loop = tracker()
    drive(loop, 1.0, 2.0)
    reply = loop.invalid("coverage_cmd", "not msgpack")
    assert isinstance(reply, m.CoverageStatus)
    assert reply.code is m.CoverageCode.INVALID_REQUEST and reply.message == "not msgpack"


def test_invalid_poses_are_refused_at_the_door():
    core = TrackerCore(CFG, known_map(), state_path=None)
    accept = core.spec.input("pose").accept
    assert accept is not None
    assert accept(m.PoseEstimate(stamp=0.0, covariance=np.eye(3), valid=False))
    assert accept(pose(0.0, 1.0)) is None


def test_the_state_is_saved_on_schedule_and_on_close_and_restored(tmp_path):
    path = tmp_path / "state.npz"
    cfg = TrackerConfig(save_interval_s=1.0)
    loop = tracker(cfg, path)
    command(loop, action="reset", mission_id="keep")
    drive(loop, 1.0, 3.0)  # 2 s: saved on schedule
    assert path.is_file()
    drive(loop, 3.0, 3.5, t0=2.0)
    loop.core.close()  # type: ignore[attr-defined]
    before = command(loop)
    again = tracker(cfg, path)
    after = command(again)
    assert after.mission_id == "keep" and after.fraction == pytest.approx(before.fraction)
    assert after.covered_png == before.covered_png
