"""The recorder's two outputs from the same samples (no bus, no Rerun sink: a stand-in view
records what it is handed): the view takes one sample per key per period (``view_period_s``,
scans and clouds ``view_scan_period_s``, the lidar ``view_lidar_period_s``) and decodes nothing
it does not show; the raw log keeps every sample, payloads verbatim, the lidar within 1 mm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_recorder_rerun import ROBOT, StandInNode

from common import messages as m
from common.mcaplog import read_log
from common.range_image import MAX_ERROR_M
from common.rerun_adapter import HANDLERS, VIEWED, RerunLogger
from services.recorder.config import RecorderConfig
from services.recorder.recorder import Recorder, view_periods_s

SECONDS = 5.0
RATES_HZ = {"sim/odom": 50, "sim/clock": 50, "perception/scan": 10, "sim/lidar/points": 10,
            "localizer/map_from_odom": 10}


class ViewedStamps:
    """Stands in for the RerunLogger: the stamps handed to it, per entity path."""

    def __init__(self) -> None:
        self.stamps: dict[str, list[float]] = {}

    def log(self, path: str, msg: m.Message, *, truth: m.GroundTruth | None) -> None:
        self.stamps.setdefault(path.removeprefix(f"covnav/{ROBOT}/"), []).append(msg.stamp)

    def log_map(self, msg: m.MapMsg) -> None:
        pass


def revolution(stamp: float) -> m.LidarPoints:
    """A 4 x 64 lidar revolution, every ray returning at 2 m plus a stamp-dependent ripple."""
    el = np.radians([-10.0, -3.0, 3.0, 10.0])[:, None]
    az = -math.pi + np.arange(64)[None, :] * (2 * math.pi / 64)
    r = 2.0 + 0.1 * np.sin(3 * az + stamp) + 0 * el
    rays = np.stack(np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                        np.sin(el)), axis=-1)
    points = (rays * r[..., None]).reshape(-1, 3).astype(np.float32)
    return m.LidarPoints(stamp=stamp, points=points, ring=np.repeat(np.arange(4, dtype=np.uint16), 64))


def sample(key: str, stamp: float) -> m.Message:
    if key == "sim/odom":
        return m.Odometry(stamp=stamp, x_m=stamp)
    if key == "sim/clock":
        return m.Clock(stamp=stamp)
    if key == "perception/scan":
        return m.LaserScan(stamp=stamp, ranges=np.array([1.0, 2.0], np.float32), angle_min_rad=0.0)
    if key == "localizer/map_from_odom":
        return m.MapFromOdom(stamp=stamp)
    return revolution(stamp)


@pytest.fixture
def recorded(tmp_path) -> tuple[dict[str, list[float]], dict[str, list[m.Message]], list]:
    """5 s of samples through a recorder: (viewed stamps, sent messages, raw log records) per key."""
    cfg = RecorderConfig(rrd="", mcap=str(tmp_path / "raw.mcap"))
    recorder = Recorder(StandInNode(), cfg)  # type: ignore[arg-type]
    recorder.view = ViewedStamps()  # type: ignore[assignment]
    sent: dict[str, list[m.Message]] = {key: [] for key in RATES_HZ}
    for tick in range(int(SECONDS * 50)):
        t = round(tick / 50, 2)
        for key, rate_hz in RATES_HZ.items():
            if tick % (50 // rate_hz) == 0:
                sent[key].append(msg := sample(key, t))
                recorder.samples.put((f"covnav/{ROBOT}/{key}", m.encode(msg), tick))
    recorder.step(0.1)
    recorder.close()
    return recorder.view.stamps, sent, list(read_log(cfg.mcap_path()))  # type: ignore[attr-defined]


def test_the_view_keeps_one_sample_per_period_of_its_type(recorded):
    viewed, _sent, _raw = recorded
    cfg = RecorderConfig()
    for key, period_s in [("sim/odom", cfg.view_period_s), ("sim/clock", cfg.view_period_s),
                          ("perception/scan", cfg.view_scan_period_s),
                          ("sim/lidar/points", cfg.view_lidar_period_s)]:
        expected = np.arange(0.0, SECONDS, period_s)
        assert viewed[key] == pytest.approx(expected), key
    assert "localizer/map_from_odom" not in viewed  # no view of it: not even decoded


def test_the_raw_log_keeps_every_sample(recorded):
    _viewed, sent, raw = recorded
    by_topic: dict[str, list] = {}
    for record in raw:
        by_topic.setdefault(record.topic.removeprefix(f"covnav/{ROBOT}/"), []).append(record)
    assert {key: len(records) for key, records in by_topic.items()} == \
        {key: len(msgs) for key, msgs in sent.items()}
    for key, msgs in sent.items():
        records = by_topic[key]
        assert [r.sim_stamp_s for r in records] == [msg.stamp for msg in msgs]
        if key != "sim/lidar/points":
            assert [r.payload for r in records] == [m.encode(msg) for msg in msgs]
            continue
        for record, msg in zip(records, msgs, strict=True):
            logged = record.message()
            assert isinstance(logged, m.LidarPoints) and isinstance(msg, m.LidarPoints)
            assert np.array_equal(logged.ring, msg.ring)
            assert np.abs(logged.points - msg.points).max() <= MAX_ERROR_M


def test_every_viewed_type_has_a_period_and_a_handler():
    periods = view_periods_s(RecorderConfig(view_period_s=0.3, view_scan_period_s=0.7,
                                            view_lidar_period_s=3.0))
    assert set(periods) == VIEWED == set(HANDLERS)
    assert periods[m.LidarPoints] == 3.0
    assert periods[m.LaserScan] == periods[m.Cloud2D] == 0.7
    assert {periods[cls] for cls in VIEWED - {m.LidarPoints, m.LaserScan, m.Cloud2D}} == {0.3}
    logger = RerunLogger()
    assert all(callable(handler) for handler in logger._handlers.values())
