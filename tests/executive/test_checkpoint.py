"""The mission checkpoint's file: a round trip keeps every field, a write is atomic (temp file,
fsync, rename: an interrupted write leaves the previous checkpoint whole), the document names
its format and version, and what does not read back is moved aside, never raised."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from common import messages as m
from common.grid import FREE_PX, GridSpec, OccupancyMap, encode_png
from common.mapclient import KnownMap
from services.executive import checkpoint
from services.executive.tree import FailedWaypoint, Mission

SHAPE = (30, 40)


def known_map() -> KnownMap:
    image = np.full(SHAPE, FREE_PX, np.uint8)
    image[:, :3] = 0
    return KnownMap(OccupancyMap(image, GridSpec(0.1, -1.0, 2.0, SHAPE[1], SHAPE[0])),
                    np.ones(SHAPE, bool))


def sample(state: m.MissionState = m.MissionState.RUNNING) -> checkpoint.Checkpoint:
    region = np.zeros(SHAPE, bool)
    region[5:25, 5:35] = True
    left, right = region.copy(), region.copy()
    left[:, 20:], right[:, :20] = False, False
    command = m.MissionCommand(stamp=0.0, command=m.MissionAction.START, mission_id="cp",
                               algorithm="grid_tsp", sections=2, region_png=encode_png(region),
                               params={"spacing_m": 0.5}, execution="continuous", max_speed_mps=0.6,
                               keep_coverage=True)
    mission = Mission(
        "cp", "grid_tsp", 2, region, execution="continuous", sections=[left, right], section=1,
        plans_in_section=1, failures_in_section=1, wall_lanes_done=True,
        sections_given_up=[m.GivenUpSection(section=0, reason=m.SectionGiveUp.PLAN_CAP, plans=4,
                                            detail="still uncovered after 4 plans")],
        plan=np.array([[0.5, 1.25, 0.1], [1.0 / 3.0, 2.0, -3.0]]), plan_kind="wall_lanes",
        plan_offset=17, waypoint=1, resumes=2, plans=6, preempted_plans=1, waypoints_total=19,
        waypoints_reached=15, waypoints_failed=2,
        waypoints_failed_by_reason={m.GoalFailure.TIMED_OUT: 1, m.GoalFailure.NO_PROGRESS: 1},
        failed_waypoints=[FailedWaypoint("cp-3", 1.5, 2.5, m.GoalFailure.TIMED_OUT),
                          FailedWaypoint("cp-9r1", 0.25, 3.0, m.GoalFailure.NO_PROGRESS)],
        message="section 1: wall lanes, 2 waypoints")
    return checkpoint.Checkpoint(stamp=123.375, state=state, command=command, mission=mission,
                                 map_key=checkpoint.map_key(known_map()), planner_reverses=True)


def test_a_checkpoint_reads_back_field_for_field(tmp_path):
    written = sample(m.MissionState.PAUSED)
    checkpoint.save(tmp_path / "cp.json", written)
    back = checkpoint.load(tmp_path / "cp.json", known_map())
    assert back is not None
    assert (back.stamp, back.state, back.command, back.map_key, back.planner_reverses) == \
        (written.stamp, written.state, written.command, written.map_key, True)
    a, b = written.mission, back.mission
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if name in ("region", "plan"):
            assert np.array_equal(x, y), name
        elif name == "sections":
            assert all(np.array_equal(p, q) for p, q in zip(x, y, strict=True)), name
        else:
            assert x == y, name


def test_the_document_names_its_format_and_version(tmp_path):
    checkpoint.save(tmp_path / "cp.json", sample())
    doc = json.loads((tmp_path / "cp.json").read_text())
    assert doc["format"] == "covnav-executive-checkpoint" and doc["version"] == 1
    assert doc["mission"]["mission_id"] == "cp" and doc["plan"]["waypoint"] == 1
    assert doc["sections"]["current"] == 1 and len(doc["sections"]["masks_png"]) == 2
    assert [w["goal_id"] for w in doc["counts"]["failed_waypoints"]] == ["cp-3", "cp-9r1"]


def test_a_write_goes_to_a_temp_file_fsynced_before_it_replaces_the_checkpoint(tmp_path,
                                                                               monkeypatch):
    path = tmp_path / "cp.json"
    checkpoint.save(path, sample(m.MissionState.RUNNING))
    before = path.read_bytes()
    calls: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (calls.append(f"replace {os.path.basename(a)}"),
                                                     real_replace(a, b))[1])
    checkpoint.save(path, sample(m.MissionState.PAUSED))
    assert calls == ["fsync", "replace cp.json.tmp"]
    assert path.read_bytes() != before and not (tmp_path / "cp.json.tmp").exists()

    def crash(fd):  # the process dies between writing and renaming
        raise OSError("disk gone")

    monkeypatch.setattr(os, "fsync", crash)
    with pytest.raises(OSError):
        checkpoint.save(path, sample(m.MissionState.CANCELED))
    back = checkpoint.load(path, known_map())
    assert back is not None and back.state is m.MissionState.PAUSED  # the previous one, whole


def test_no_checkpoint_is_none_without_a_warning(tmp_path, caplog):
    assert checkpoint.load(tmp_path / "none.json", known_map()) is None
    assert not caplog.records


@pytest.mark.parametrize("edit", [
    lambda doc: doc.update(version=2),
    lambda doc: doc.update(format="something-else"),
    lambda doc: doc["mission"].update(state="sleeping"),
    lambda doc: doc["plan"].update(poses=[[1.0, 2.0]]),
    lambda doc: doc["sections"].update(masks_png=["bm90IGEgcG5n"]),
    lambda doc: doc["sections"].update(current=7),
    lambda doc: doc["counts"].pop("waypoints_reached"),
], ids=["newer_version", "other_format", "unknown_state", "poses_not_xyyaw", "mask_not_png",
        "section_out_of_range", "field_missing"])
def test_what_does_not_read_back_is_moved_aside_with_a_warning(tmp_path, caplog, edit):
    path = tmp_path / "cp.json"
    checkpoint.save(path, sample())
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    assert checkpoint.load(path, known_map()) is None
    assert not path.exists()
    assert json.loads((tmp_path / "cp.json.corrupt").read_text()) == doc  # kept for a post-mortem
    assert [r.levelname for r in caplog.records] == ["WARNING"]
    assert "corrupt checkpoint" in caplog.records[0].getMessage()
