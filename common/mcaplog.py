"""covnav session logs in MCAP (https://mcap.dev): the raw payload of every sample on every key of
the registry, written by the recorder and read back by ``covnav log`` and ``covnav replay``.

``read_log(path)`` is the reader's entry point, ``process_records(path)`` the same log as process
replay's samples and exchanges (``common/process_replay.py``); ``LogWriter`` is the writer.

Layout:
- one channel per registry key, topic = the key expression (``covnav/r1/sim/odom``), message
  encoding ``msgpack`` (the bytes exactly as they crossed the bus), schema name = the key's
  message type, schema encoding ``covnav-dataclass`` (the data lists the type's fields); channel
  metadata ``key`` holds the registry name;
- lidar revolutions go to a second channel on the lidar topic, message encoding
  ``covnav-range-image`` (``common/range_image.py``: uint16 mm + beam table, within 1 mm);
  a revolution that does not fit a range image stays on the ``msgpack`` channel, verbatim;
- answered queries are samples of the ``query_log`` key like any other: one channel, each
  ``QueryRecord`` naming the served key and holding the request and reply payloads;
- times: ``log_time`` = wall clock when the recorder received the sample [ns since the epoch];
  ``publish_time`` = the message's sim stamp [ns] (0 when the payload did not decode). MCAP
  orders and indexes by ``log_time``, so a log reads back in arrival order, and the sim time
  (what replay paces by) travels beside it untouched by the wall clock;
- chunks compressed with zstd.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import msgpack
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from common import messages as m
from common.keys import KEYS, Key
from common.process_replay import Exchange, Record, Sample
from common.range_image import RangeImageEncoder, decode_revolution

MSGPACK = "msgpack"
RANGE_IMAGE = "covnav-range-image"
SCHEMA_ENCODING = "covnav-dataclass"
CHUNK_BYTES = 4 * 1024 * 1024
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class LogRecord:
    """One logged sample. ``payload`` is the message's bus payload (msgpack): verbatim, except a
    range-image lidar revolution, re-encoded from its decoded points (within 1 mm)."""

    key: str  # registry name
    topic: str  # key expression
    sim_stamp_s: float
    wall_ns: int
    payload: bytes

    def message(self) -> m.Message:
        """The decoded message; raises MessageError for a payload that was already bad on the bus."""
        return m.decode(self.payload, KEYS[self.key].message)


def read_log(path: str | Path, *, keys: Iterable[str] | None = None) -> Iterator[LogRecord]:
    """Every record of the log (of ``keys`` only, if given), in log-time (arrival) order."""
    wanted = set(keys) if keys is not None else None
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            name = channel.metadata.get("key", "")
            if name not in KEYS or (wanted is not None and name not in wanted):
                continue
            payload = message.data
            if channel.message_encoding == RANGE_IMAGE:
                payload = m.encode(decode_revolution(payload))
            yield LogRecord(name, channel.topic, message.publish_time / NS_PER_S, message.log_time,
                            payload)


def process_records(path: str | Path, *, keys: Iterable[str] | None = None) -> Iterator[Record]:
    """The log as process replay reads it: a ``Sample`` per published message and an
    ``Exchange`` per query record (served key, request, reply), at their log times. Payloads that
    do not decode (they were bad on the bus too) are left out."""
    for record in read_log(path, keys=keys):
        try:
            msg = record.message()
            if not isinstance(msg, m.QueryRecord):
                yield Sample(record.key, record.wall_ns, msg)
                continue
            served = KEYS[msg.key]
            assert served.reply is not None
            yield Exchange(msg.key, record.wall_ns, m.decode(msg.request, served.message),
                           m.decode(msg.reply, served.reply))
        except (m.MessageError, KeyError):
            continue


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    key: str
    encoding: str
    schema: str
    messages: int


@dataclass(frozen=True)
class LogInfo:
    """What ``covnav log info`` prints: channels with their counts, and the time spans."""

    channels: list[ChannelInfo]
    sim_start_s: float
    sim_end_s: float
    wall_start_ns: int
    wall_end_ns: int
    bytes: int


def log_info(path: str | Path) -> LogInfo:
    """Channels and counts from the log's summary; the sim span from the messages' stamps."""
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            raise ValueError(f"{path}: no MCAP summary (was the log closed?)")
        counts = summary.statistics.channel_message_counts
        channels = [ChannelInfo(c.topic, c.metadata.get("key", ""), c.message_encoding,
                                summary.schemas[c.schema_id].name if c.schema_id else "",
                                counts.get(c.id, 0))
                    for c in sorted(summary.channels.values(), key=lambda c: (c.topic, c.id))]
        stamps = [msg.publish_time for _s, _c, msg in reader.iter_messages() if msg.publish_time]
        return LogInfo(channels, min(stamps, default=0) / NS_PER_S, max(stamps, default=0) / NS_PER_S,
                       summary.statistics.message_start_time, summary.statistics.message_end_time,
                       Path(path).stat().st_size)


def format_info(path: str | Path, info: LogInfo) -> str:
    lines = [f"{path}: {info.bytes / 1e6:.2f} MB, {sum(c.messages for c in info.channels)} messages",
             f"  sim time {info.sim_start_s:.3f} .. {info.sim_end_s:.3f} s "
             f"({info.sim_end_s - info.sim_start_s:.1f} s), wall "
             f"{(info.wall_end_ns - info.wall_start_ns) / NS_PER_S:.1f} s"]
    width = max((len(c.topic) for c in info.channels), default=0)
    for c in info.channels:
        lines.append(f"  {c.topic:<{width}}  {c.messages:>7}  {c.schema} ({c.encoding})")
    return "\n".join(lines)


class LogWriter:
    """Writes samples as they arrive: ``write(key, topic, payload, wall_ns=...)``; ``close()``
    finishes the file (its summary and index). Payloads without a stamp are kept too, stamped 0.
    Only lidar payloads are decoded (validated); of the others only the stamp is read."""

    def __init__(self, path: str | Path, *, range_images: bool = True) -> None:
        self._stream: BinaryIO = open(path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._stream, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="covnav")
        self._channels: dict[tuple[str, str], int] = {}
        self._schemas: dict[str, int] = {}
        self._lidar = RangeImageEncoder() if range_images else None
        self.range_images = 0  # lidar revolutions written as range images
        self.raw_lidar = 0  # ... and verbatim, because they did not fit one
        self.undecodable = 0

    def write(self, k: Key, topic: str, payload: bytes, *, wall_ns: int,
              stamp_s: float | None = None) -> None:
        """Log one sample of key ``k`` on ``topic``, received at ``wall_ns``; ``stamp_s`` is its
        ``stamp_of`` if the caller has read it (None: read here)."""
        data, encoding = payload, MSGPACK
        if self._lidar is not None and k.message is m.LidarPoints:
            msg = _decoded(payload, k)
            image = self._lidar.encode(msg) if isinstance(msg, m.LidarPoints) else None
            if image is not None:
                data, encoding = image, RANGE_IMAGE
                self.range_images += 1
            else:
                self.raw_lidar += 1
            stamp_s = msg.stamp if msg is not None else None
        elif stamp_s is None:
            stamp_s = stamp_of(payload)
        if stamp_s is None:
            self.undecodable += 1
        stamp_ns = round(stamp_s * NS_PER_S) if stamp_s is not None and stamp_s >= 0 else 0
        self._writer.add_message(channel_id=self._channel(k, topic, encoding), log_time=wall_ns,
                                 publish_time=stamp_ns, data=data)

    def close(self) -> None:
        self._writer.finish()
        self._stream.close()

    def _channel(self, k: Key, topic: str, encoding: str) -> int:
        channel = self._channels.get((topic, encoding))
        if channel is None:
            channel = self._writer.register_channel(
                topic=topic, message_encoding=encoding, schema_id=self._schema(k.message),
                metadata={"key": k.name, "kind": k.kind})
            self._channels[(topic, encoding)] = channel
        return channel

    def _schema(self, cls: type[m.Message]) -> int:
        schema = self._schemas.get(cls.__name__)
        if schema is None:
            hints = typing.get_type_hints(cls)
            fields = {f.name: str(hints[f.name]) for f in dataclasses.fields(cls)}
            schema = self._writer.register_schema(
                name=cls.__name__, encoding=SCHEMA_ENCODING,
                data=json.dumps({"schema_version": m.SCHEMA_VERSION, "fields": fields}).encode())
            self._schemas[cls.__name__] = schema
        return schema


def _decoded(payload: bytes, k: Key) -> m.Message | None:
    try:
        return m.decode(payload, k.message)
    except m.MessageError:
        return None



def stamp_of(payload: bytes) -> float | None:
    """The finite ``stamp`` of a covnav payload, the rest unvalidated (None: there is none)."""
    try:
        body = msgpack.unpackb(payload, raw=False)
    except Exception:  # msgpack raises several unrelated exception types
        return None
    stamp = body.get("stamp") if isinstance(body, dict) else None
    if isinstance(stamp, bool) or not isinstance(stamp, (int, float)) or not math.isfinite(stamp):
        return None
    return float(stamp)
