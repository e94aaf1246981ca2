"""The recorder's Rerun side with real Rerun sinks (no bus: a stand-in node hands it samples): the
.rrd file and a live viewer's stream get the same data at once, the blueprint goes first and names
its views, each recording has its own id under the one application id, and the map frame is drawn
y-up with the map images placed in it.

The live sink is a real Rerun relay (``rerun --serve-relay``, the binary rerun-sdk ships) that
writes what it receives to a file of its own, read back here."""

from __future__ import annotations

import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from common import messages as m
from common.bus import DropCounter
from common.grid import encode_png
from common.rerun_adapter import APPLICATION_ID
from common.viewer import executable, free_port
from services.recorder.config import RecorderConfig
from services.recorder.recorder import Recorder

ROBOT = "r1"
MAP = m.MapMsg(stamp=0.0, name="strip", image_png=encode_png(np.full((10, 40), 254, np.uint8)),
               resolution_m=0.1, origin_x_m=-1.0, origin_y_m=2.0)  # x -1..3 m, y 2..3 m
pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")  # the relay's, killed
VIEWS = {"map", "lidar", "coverage progress", "speed [m/s]", "localisation error [m]",
         "behaviour tree", "log"}


@dataclass
class StandInNode:
    """What the Recorder uses of a Node: a robot name, a subscriber to declare, the map query."""

    bus: object = field(default_factory=lambda: type("Bus", (), {"robot": ROBOT})())
    session: object = field(default_factory=lambda: type(
        "Session", (), {"declare_subscriber": staticmethod(lambda expr, callback: None)})())
    drops: DropCounter = field(default_factory=lambda: DropCounter("recorder"))

    def request(self, name: str, msg: m.Message, *, timeout_s: float) -> m.Message:
        return MAP

    def judge(self, name: str, msg: m.Message) -> bool:
        return True


def record(cfg: RecorderConfig) -> None:
    """One second of a mission through the recorder: the robot drives along +x facing +y, its
    pose 3 cm off the truth, a scan (one return 1 m ahead) at 10 Hz, progress."""
    recorder = Recorder(StandInNode(), cfg)  # type: ignore[arg-type]
    for i in range(50):
        t = round(0.02 * i, 2)
        samples: list[tuple[str, m.Message]] = [
            ("sim/ground_truth", m.GroundTruth(stamp=t, x_m=t, y_m=2.5, yaw_rad=np.pi / 2)),
            ("localizer/pose", m.PoseEstimate(stamp=t, x_m=t + 0.03, y_m=2.5, yaw_rad=np.pi / 2,
                                              covariance=np.eye(3))),
            ("coverage/progress", m.CoverageProgress(stamp=t, fraction=t / 2))]
        if i % 5 == 0:
            samples.append(("perception/scan", m.LaserScan(
                stamp=t, ranges=np.array([1.0], np.float32), angle_min_rad=0.0)))
        for key, msg in samples:
            recorder.samples.put((f"covnav/{ROBOT}/{key}", m.encode(msg), 0))
    recorder.step(0.1)
    recorder.close()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> dict[str, Path]:
    """A recording to a file and, at the same time, to a live relay that saves what it gets."""
    tmp = tmp_path_factory.mktemp("rec")
    port = free_port()
    relay = subprocess.Popen([executable(), "--serve-relay", "--bind", "127.0.0.1", "--port",
                              str(port), "--save", str(tmp / "live.rrd")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        record(RecorderConfig(rrd=str(tmp / "file.rrd"), raw_log=False, recording_id="mission-a",
                              connect_url=f"rerun+http://127.0.0.1:{port}/relay",
                              view_scan_period_s=0.2))
        _settled(tmp / "live.rrd")
    finally:
        relay.terminate()
        relay.wait(timeout=10)
    record(RecorderConfig(rrd=str(tmp / "second.rrd"), raw_log=False))
    record(RecorderConfig(rrd=str(tmp / "third.rrd"), raw_log=False))
    return {name: tmp / f"{name}.rrd" for name in ("file", "live", "second", "third")}


def test_the_file_and_the_live_viewer_both_receive_the_recording(recorded):
    file_store, live_store = (_entities(recorded[name]) for name in ("file", "live"))
    wanted = {f"/world/covnav/{ROBOT}/localizer/pose", f"/covnav/{ROBOT}/localizer/pose/error_m",
              f"/covnav/{ROBOT}/coverage/progress/fraction", "/map/occupancy"}
    assert wanted <= set(file_store), sorted(file_store)
    assert wanted <= set(live_store), sorted(live_store)
    assert live_store == file_store  # the same rows in both
    assert [(r.application_id, r.recording_id) for name in ("file", "live")
            for r in RrdReader(recorded[name]).recordings()] == [(APPLICATION_ID, "mission-a")] * 2


def test_the_localisation_error_pairs_each_pose_with_its_ground_truth(recorded):
    errors = _column(recorded["file"], f"/covnav/{ROBOT}/localizer/pose/error_m", "Scalars:scalars")
    assert errors and np.allclose(errors, 0.03)


def test_a_scan_is_placed_in_the_map_frame_by_the_truth_of_its_own_stamp(recorded):
    # the return 1 m ahead of a robot at (t, 2.5) facing +y is at (t, 3.5); the truth viewed
    # last (up to view_period_s older) would put it behind; scans viewed every 0.2 s
    points = _column(recorded["file"], f"/world/covnav/{ROBOT}/perception/scan", "Points2D:positions")
    scan_stamps = np.round(np.arange(0.0, 1.0, 0.1), 2)
    assert len(points) >= 3
    assert all(np.isclose(scan_stamps, x).any() and y == pytest.approx(3.5) for x, y in points)


def test_the_blueprint_is_sent_and_names_the_views(recorded):
    for name in ("file", "live"):
        blueprints = RrdReader(recorded[name]).blueprints()
        assert [b.application_id for b in blueprints] == [APPLICATION_ID]
        names = {value for chunk in RrdReader(recorded[name]).stream(store=blueprints[0])
                 for value in _values(chunk.to_record_batch(), "ViewBlueprint:display_name")}
        assert names == VIEWS


def test_each_recording_has_an_id_of_its_own_under_the_one_application_id(recorded):
    ids = [(r.application_id, r.recording_id) for name in ("second", "third")
           for r in RrdReader(recorded[name]).recordings()]
    assert [app for app, _ in ids] == [APPLICATION_ID] * 2
    assert ids[0][1] != ids[1][1] and "mission-a" not in {rid for _, rid in ids}


def test_the_map_frame_is_drawn_y_up_and_the_map_image_placed_in_it(recorded):
    flip = _column(recorded["file"], "/world", "Transform3D:scale")
    assert flip == _column(recorded["file"], "/map", "Transform3D:scale") == [[1.0, -1.0, 1.0]]
    # pixel (0, 0), the image's top-left corner, is the map's top-left corner (x_min, y_max);
    # one pixel right is +resolution in x, one pixel down is -resolution in y
    assert _column(recorded["file"], "/map/occupancy", "Transform3D:translation") == \
        [pytest.approx([-1.0, 3.0, 0.0])]
    assert _column(recorded["file"], "/map/occupancy", "Transform3D:scale") == \
        [pytest.approx([0.1, -0.1, 1.0])]


def _settled(path: Path, *, timeout_s: float = 5.0) -> None:
    """Until the relay has stopped writing what it received (the file's size holds for 0.2 s)."""
    deadline, size = time.monotonic() + timeout_s, -1
    while time.monotonic() < deadline:
        now = path.stat().st_size if path.exists() else -1
        if now > 0 and now == size:
            return
        size = now
        time.sleep(0.2)


def _entities(path: Path) -> dict[str, int]:
    """Rows per entity path in the recording (the properties Rerun adds left out)."""
    rows: dict[str, int] = {}
    for chunk in RrdReader(path).stream():
        if not chunk.entity_path.startswith("/__"):
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


def _column(path: Path, entity: str, column: str) -> list:
    """Every value of one component column of one entity, in logging order."""
    return [value for chunk in RrdReader(path).stream() if chunk.entity_path == entity
            for value in _values(chunk.to_record_batch(), column)]


def _values(batch: pa.RecordBatch, column: str) -> list:
    """A component column's values, each row's single value unwrapped (a vector stays a list)."""
    if column not in batch.schema.names:
        return []
    return [row[0] for row in batch.column(column).to_pylist() if row]
