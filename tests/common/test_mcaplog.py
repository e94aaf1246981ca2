"""The MCAP session log: every key's payload comes back byte for byte (the lidar within 1 mm, as
a range image), with its key, sim stamp and wall stamp; ``log info`` counts it; an undecodable
payload is kept too."""

from __future__ import annotations

import dataclasses

import numpy as np
from test_messages import sample

from common import messages as m
from common.keys import KEYS
from common.logtools import log_main
from common.mcaplog import LogWriter, log_info, process_records, read_log
from common.process_replay import Exchange, Sample


def lidar_revolution(stamp: float) -> m.LidarPoints:
    """A 16 x 256 revolution on the beam grid (ranges 1-9 m), as the sim lays it out."""
    el = np.linspace(-np.pi / 4, np.pi / 4, 16)[:, None]
    az = np.linspace(-np.pi, np.pi, 256, endpoint=False)[None, :]
    r = 1.0 + 8.0 * np.random.default_rng(int(stamp)).random((16, 256))
    pts = np.stack(np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                       np.sin(el)), -1) * r[..., None]
    ring = np.repeat(np.arange(16, dtype=np.uint16), 256)
    return m.LidarPoints(stamp=stamp, points=pts.reshape(-1, 3).astype(np.float32), ring=ring,
                         sensor_in_base=(0.1, 0.0, 0.5, 0.0))


def test_every_key_round_trips_with_its_stamps(tmp_path):
    path = tmp_path / "log.mcap"
    written = []
    writer = LogWriter(path)
    for i, k in enumerate(k for k in KEYS.values() if k.kind == "pub"):
        msg = lidar_revolution(2.0) if k.name == "lidar" else \
            dataclasses.replace(sample(k.message), stamp=1.0 + i)
        payload = m.encode(msg)
        writer.write(k, k.expr("r1"), payload, wall_ns=1_000 + i)
        written.append((k.name, k.expr("r1"), msg.stamp, 1_000 + i, payload))
    writer.write(KEYS["odom"], "covnav/r1/sim/odom", b"\xc1 not msgpack", wall_ns=5_000)
    writer.close()
    assert writer.range_images == 1 and writer.undecodable == 1

    records = list(read_log(path))
    assert len(records) == len(written) + 1
    for record, (name, topic, stamp, wall_ns, payload) in zip(records, written, strict=False):
        assert (record.key, record.topic, record.sim_stamp_s, record.wall_ns) == \
            (name, topic, stamp, wall_ns)
        if name == "lidar":
            back, original = record.message(), m.decode(payload, m.LidarPoints)
            assert np.abs(back.points - original.points).max() <= 1e-3
            assert np.array_equal(back.ring, original.ring)
        else:
            assert record.payload == payload, name
    assert records[-1].payload == b"\xc1 not msgpack" and records[-1].sim_stamp_s == 0.0
    assert [r.key for r in read_log(path, keys=["clock", "lidar"])] == ["clock", "lidar"]


def test_log_info_counts_channels_and_the_sim_span(tmp_path, capsys):
    path = tmp_path / "log.mcap"
    writer = LogWriter(path)
    for i in range(10):
        writer.write(KEYS["clock"], "covnav/r1/sim/clock", m.encode(m.Clock(stamp=0.5 + 0.1 * i)),
                     wall_ns=i)
    writer.write(KEYS["lidar"], "covnav/r1/sim/lidar/points", m.encode(lidar_revolution(0.7)),
                 wall_ns=20)
    writer.close()
    info = log_info(path)
    counts = {(c.topic, c.encoding): c.messages for c in info.channels}
    assert counts == {("covnav/r1/sim/clock", "msgpack"): 10,
                      ("covnav/r1/sim/lidar/points", "covnav-range-image"): 1}
    assert (info.sim_start_s, round(info.sim_end_s, 6)) == (0.5, 1.4)
    assert log_main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "covnav/r1/sim/clock" in out and "LidarPoints (covnav-range-image)" in out


def test_process_records_give_samples_and_exchanges(tmp_path):
    path = tmp_path / "log.mcap"
    writer = LogWriter(path)
    odom = m.Odometry(stamp=1.0, x_m=2.0)
    writer.write(KEYS["odom"], "covnav/r1/sim/odom", m.encode(odom), wall_ns=10)
    record = m.QueryRecord(stamp=1.5, service="sim", key="map",
                           request=m.encode(m.MapRequest(stamp=0.0)),
                           reply=m.encode(m.MapMsg(stamp=1.5, name="w")))
    writer.write(KEYS["query_log"], "covnav/r1/log/query", m.encode(record), wall_ns=20)
    writer.close()
    sample, exchange = list(process_records(path))
    assert isinstance(sample, Sample) and (sample.name, sample.log_ns, sample.msg) == ("odom", 10, odom)
    assert isinstance(exchange, Exchange) and (exchange.name, exchange.log_ns) == ("map", 20)
    assert exchange.request == m.MapRequest(stamp=0.0) and exchange.reply.name == "w"
