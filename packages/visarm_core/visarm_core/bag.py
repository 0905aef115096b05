"""MCAP bags with the ROS 2 profile: plain functions and one writer class.

Messages are stored as CDR (exactly the bytes that travelled over DDS) with
``ros2msg`` schemas carrying the full dependency text, so Foxglove,
``mcap_ros2`` and ``rosbags`` decode them. Log time = receive time, publish
time = header stamp.
"""

from __future__ import annotations

import json
import struct
import sys
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterator

import numpy as np

# mcap is imported where a bag is read or written: a node that only packs CDR (tf_message,
# header_stamp_ns, qos_metadata) does not pay its import (about 0.13 s of start-up)


class BagError(RuntimeError):
    """A bag cannot be read or written; the message names the file and the problem."""


ZSTD_LEVEL = 1  # measured on a noisy 640 x 480 frame: 1.8 ms, ratio 1.80; level 3: 9.7, 1.83


class _Zstd:
    """What ``mcap.writer`` calls as ``zstandard.compress`` for a chunk, at :data:`ZSTD_LEVEL`.

    mcap's writer compresses at zstandard's default level (3) and has no option for another:
    5x the CPU for 2 % smaller bags, which a recorder beside the graph cannot spare."""

    def __init__(self, zstandard_module):
        self._z = zstandard_module

    def compress(self, data: bytes) -> bytes:
        return self._z.ZstdCompressor(level=ZSTD_LEVEL).compress(data)


def _mcap_writer():
    """``mcap.writer`` with its chunks compressed at :data:`ZSTD_LEVEL`."""
    import mcap.writer as mw

    if mw.zstandard is not None and not isinstance(mw.zstandard, _Zstd):
        mw.zstandard = _Zstd(mw.zstandard)
    return mw


@lru_cache(maxsize=None)
def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


#: ``ros2msg`` definitions of the types the graph records and serves, exactly as rosbags'
#: Jazzy store generates them (tests/unit/test_bag.py holds the file equal to it): building that
#: store cost the recorder, the viewer bridge and the CLI about 0.2 CPU-s each at every start
MSGDEFS_FILE = Path(__file__).with_name("msgdefs.json")


@lru_cache(maxsize=None)
def _shipped_msgdefs() -> dict[str, str]:
    return json.loads(MSGDEFS_FILE.read_text())


def generate_msgdefs(type_names) -> dict[str, str]:
    """``{type: ros2msg text}`` of ``type_names`` from rosbags' Jazzy store (what
    :data:`MSGDEFS_FILE` holds, sorted by type)."""
    ts = _typestore()
    return {t: ts.generate_msgdef(t, ros_version=2)[0] for t in sorted(set(type_names))}


def msgdef(type_name: str) -> str:
    """Full ``ros2msg`` definition text (with dependencies) of e.g. ``sensor_msgs/msg/Image``
    (:data:`MSGDEFS_FILE`'s, else rosbags' store's)."""
    text = _shipped_msgdefs().get(type_name)
    return text if text is not None else generate_msgdefs([type_name])[type_name]


def tf_message(transforms, stamp_ns: int) -> bytes:
    """CDR of a ``tf2_msgs/msg/TFMessage`` of ``(parent, child, T_parent_child 4x4)``
    transforms at ``stamp_ns`` [ns] (no tf2 Python package needed).

    Packed directly (little-endian CDR, alignment counted from after the 4-byte encapsulation
    header): the recorder writes one per state message, and building rosbags message objects
    cost ten times as much; a unit test holds the bytes equal to rosbags' serialiser.
    """
    transforms = list(transforms)
    sec, nsec = int(stamp_ns // 1_000_000_000), int(stamp_ns % 1_000_000_000)
    from . import cdr
    from .transforms import quat_from_R

    quats = [quat_from_R(np.asarray(T, float)[:3, :3]) for _, _, T in transforms]
    body = bytearray(struct.pack("<I", len(transforms)))
    for (parent, child, T), quat in zip(transforms, quats):
        cdr.pad(body, 4)
        body += cdr.header(sec, nsec, parent)
        cdr.put_string(body, child)
        cdr.pad(body, 8)
        body += struct.pack("<7d", *np.asarray(T, float)[:3, 3], *quat)
    return cdr.LE + bytes(body)


def string_message(text: str) -> bytes:
    """CDR of a ``std_msgs/msg/String`` (``/robot_description``), packed directly as
    :func:`tf_message` is (a unit test holds it equal to rosbags' serialiser)."""
    from . import cdr

    body = bytearray()
    cdr.put_string(body, text)
    return cdr.LE + bytes(body)


_INF = "    sec: 2147483647\n    nsec: 4294967295\n"


def qos_metadata(reliable: bool, transient_local: bool, depth: int) -> str:
    """``offered_qos_profiles`` channel metadata in rosbag2's YAML layout (rosbags reads it)."""
    return (
        f"- history: 1\n  depth: {depth}\n  reliability: {1 if reliable else 2}\n"
        f"  durability: {1 if transient_local else 2}\n  deadline:\n{_INF}  lifespan:\n{_INF}"
        f"  liveliness: 1\n  liveliness_lease_duration:\n{_INF}  "
        "avoid_ros_namespace_conventions: false\n"
    )


def header_stamp_ns(cdr: bytes) -> int | None:
    """Stamp [ns] of a CDR message whose first field is a Header or a Time, else None."""
    if len(cdr) < 12:
        return None
    little = cdr[1] == 1
    sec, nsec = struct.unpack("<iI" if little else ">iI", cdr[4:12])
    return sec * 1_000_000_000 + nsec


class BagWriter:
    """Write CDR messages to MCAP (ROS 2 profile, chunked, compressed).

    Args:
        path: output ``.mcap`` file (parent folders are created).
        compression: ``zstd``, ``lz4`` or ``none``.
        chunk_size: bytes per chunk; a crash loses at most the open chunk.
        chunk_s: a chunk is also closed once it is this old [s] of wall time (0: by size only),
            so a slow stream (no images) loses at most that much to a crash.
        split_bytes / split_s: start a new file (``name_001.mcap``, ...) after this
            many bytes or seconds of log time (0 = never); every file is a
            complete bag with all schemas and channels.
    """

    def __init__(
        self,
        path: str | Path,
        compression: str = "zstd",
        chunk_size: int = 4 * 1024 * 1024,
        split_bytes: int = 0,
        split_s: float = 0.0,
        chunk_s: float = 0.0,
    ):
        CompressionType = _mcap_writer().CompressionType

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._comp = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }
        if compression not in self._comp:
            raise BagError(f"{path}: unknown compression '{compression}' (zstd, lz4, none)")
        self._compression, self._chunk = compression, chunk_size
        self.split_bytes, self.split_ns = int(split_bytes), int(split_s * 1e9)
        self.chunk_s, self._chunk_t0 = float(chunk_s), None
        self.files: list[Path] = []
        self._topics: dict[str, tuple[str, str]] = {}
        self._attachments: list[tuple] = []
        self._f = None
        self._seq: dict[str, int] = {}
        self.count = 0
        self.failed: BagError | None = None  # a write error stopped the recording
        self._guarded(self._open, self.path)

    def _guarded(self, fn, *args):
        """``fn(*args)``; a write error (a full disk, a device gone) closes the file as it is
        and raises one BagError saying what is left and how to get it back."""
        if self.failed is not None:
            raise self.failed
        try:
            return fn(*args)
        except OSError as e:
            self.failed = BagError(
                f"{self.files[-1] if self.files else self.path}: cannot write "
                f"({e.strerror or e}): recording stopped after {self.count} messages; "
                "`visarm bag recover` gives back what the file holds"
            )
            try:
                if self._f is not None:
                    self._f.close()
            except OSError:
                pass  # the buffered tail cannot reach the disk either
            self._f = None
            raise self.failed from None

    def _open(self, path: Path) -> None:
        self._f = open(path, "wb")
        self.files.append(path)
        self._w = (
            _mcap_writer().Writer(  # chunk and data-section CRCs: a reader can tell a damaged bag
                self._f,
                chunk_size=self._chunk,
                compression=self._comp[self._compression],
                enable_data_crcs=True,
            )
        )
        self._w.start(profile="ros2", library="visarm")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._t0_ns = None
        for topic, (type_name, qos) in self._topics.items():
            self._register(topic, type_name, qos)
        for a in self._attachments:
            self._w.add_attachment(*a)

    def status(self) -> tuple[str, str, dict]:
        """``(level, message, values)`` for the diagnostics: error once a write failed."""
        values = {"messages": self.count, "files": len(self.files)}
        if self.failed is not None:
            return "error", str(self.failed), values
        return "ok", f"recording to {self.files[-1]}", values

    def bytes_written(self) -> int:
        """Bytes in the current file so far (finished chunks)."""
        return self._f.tell() if self._f else 0

    def _maybe_split(self, log_time_ns: int) -> None:
        if self._t0_ns is None:
            self._t0_ns = log_time_ns
        over = (self.split_bytes and self.bytes_written() >= self.split_bytes) or (
            self.split_ns and log_time_ns - self._t0_ns >= self.split_ns
        )
        if over:
            self._w.finish()
            self._f.close()
            self._open(
                self.path.with_name(f"{self.path.stem}_{len(self.files):03d}{self.path.suffix}")
            )

    def add_topic(self, topic: str, type_name: str, qos_yaml: str = "") -> int:
        """Register a topic (idempotent); returns its channel id."""
        if topic in self._channels:
            return self._channels[topic]
        self._topics[topic] = (type_name, qos_yaml)
        self._seq.setdefault(topic, 0)
        return self._guarded(self._register, topic, type_name, qos_yaml)

    def _register(self, topic: str, type_name: str, qos_yaml: str) -> int:
        if type_name not in self._schemas:
            self._schemas[type_name] = self._w.register_schema(
                name=type_name, encoding="ros2msg", data=msgdef(type_name).encode()
            )
        meta = {"offered_qos_profiles": qos_yaml} if qos_yaml else {}
        cid = self._w.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name], metadata=meta
        )
        self._channels[topic] = cid
        return cid

    def write(
        self, topic: str, cdr: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Append one serialized message of a registered topic; BagError once a write failed
        (see :meth:`_guarded`)."""
        self._guarded(self._write, topic, cdr, log_time_ns, publish_time_ns)
        self._seq[topic] += 1
        self.count += 1

    def _write(self, topic: str, cdr: bytes, log_time_ns: int, publish_time_ns: int | None):
        if self.split_bytes or self.split_ns:
            self._maybe_split(log_time_ns)
        self._w.add_message(
            channel_id=self._channels[topic],
            log_time=log_time_ns,
            data=bytes(cdr),
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=self._seq[topic],
        )
        if self.chunk_s > 0:
            now = time.monotonic()
            if self._chunk_t0 is None:
                self._chunk_t0 = now
            elif now - self._chunk_t0 >= self.chunk_s:
                self._w.flush()  # the open chunk to the file: what a crash can lose is bounded
                self._chunk_t0 = None

    def attach(
        self, name: str, data: bytes, media_type: str = "application/yaml", log_time_ns: int = 0
    ) -> None:
        """Store a file (e.g. the run's resolved scenario) as an MCAP attachment."""
        a = (log_time_ns, log_time_ns, name, media_type, data)
        self._attachments.append(a)
        self._guarded(self._w.add_attachment, *a)

    def close(self) -> None:
        """Write the summary and close the file (idempotent; after a write error the file is
        left as it is, for ``visarm bag recover``)."""
        if self._f is not None:
            self._guarded(self._finish)

    def _finish(self) -> None:
        self._w.finish()
        self._f.close()
        self._f = None


@dataclass
class BagMessage:
    """One decoded message: topic, ROS type, log and publish time [ns], message object."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    msg: object


def _type_name(schema_name: str) -> str:
    return schema_name if "/msg/" in schema_name else schema_name.replace("/", "/msg/", 1)


def _stream_messages(f, topics=None):
    """(schema, channel, message) records of a damaged file, in file order, until the damage."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels = {}, {}
    for r in StreamReader(f, skip_magic=False).records:
        if isinstance(r, Schema):
            schemas[r.id] = r
        elif isinstance(r, Channel):
            channels[r.id] = r
        elif isinstance(r, Message):
            ch = channels.get(r.channel_id)
            if (
                ch is not None
                and (topics is None or ch.topic in topics)
                and ch.schema_id in schemas
            ):
                yield schemas[ch.schema_id], ch, r


def _summary(f):
    from mcap.reader import make_reader

    try:
        return make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - a damaged summary section: treat as missing
        return None


def bag_topics(path: str | Path) -> dict[str, str]:
    """``{topic: type}`` of a bag (of its readable part when it is truncated)."""
    with _open(path) as f:
        summ = _summary(f)
        if summ is not None:
            return {
                ch.topic: _type_name(summ.schemas[ch.schema_id].name)
                for ch in summ.channels.values()
            }
        f.seek(0)
        out = {}
        try:
            for schema, channel, _ in _stream_messages(f):
                out.setdefault(channel.topic, _type_name(schema.name))
        except Exception:  # noqa: BLE001 - stop at the damage
            pass
        if not out:
            raise BagError(f"{path}: no readable messages (not a complete MCAP file)")
        return out


def bag_attachment(path: str | Path, name: str) -> bytes | None:
    """The data of the attachment called ``name``, or None."""
    from mcap.reader import NonSeekingReader, make_reader

    with _open(path) as f:
        reader = make_reader(f) if _summary(f) is not None else None
        f.seek(0)
        try:
            it = (
                reader.iter_attachments()
                if reader is not None
                else NonSeekingReader(f).iter_attachments()
            )
            for a in it:
                if a.name == name:
                    return bytes(a.data)
        except Exception:  # noqa: BLE001
            return None
    return None


def read_bag(path: str | Path, topics: list[str] | None = None) -> Iterator[BagMessage]:
    """Decode the messages of a bag (in log-time order) with the rosbags CDR decoder.

    A truncated bag (a crashed recorder) yields every message up to the
    damage, then raises :class:`BagError` saying how many were readable.
    Types outside ROS 2 Jazzy's standard set are decoded from the bag's own
    ``ros2msg`` schema text; a topic whose type cannot be decoded at all is
    skipped with one warning on stderr naming it (the other topics are read).

    Raises:
        BagError: missing file, not MCAP, or corrupt data (after the readable part).
    """
    from mcap.reader import make_reader

    ts = _typestore()
    n = 0
    with _open(path) as f:
        complete = _summary(f) is not None
        f.seek(0)
        it = (
            make_reader(f).iter_messages(topics=topics, log_time_order=True)
            if complete
            else _stream_messages(f, topics)
        )
        skipped: set[str] = set()
        try:
            for schema, channel, message in it:
                tname = _type_name(schema.name)
                if not _known_type(ts, schema, tname):
                    if channel.topic not in skipped:
                        skipped.add(channel.topic)
                        print(
                            f"warning: {path}: topic {channel.topic}: message type '{tname}' "
                            "cannot be decoded "
                            "(not a standard type and no usable schema in the bag); skipped",
                            file=sys.stderr,
                        )
                    continue
                yield BagMessage(
                    channel.topic,
                    tname,
                    message.log_time,
                    message.publish_time,
                    ts.deserialize_cdr(message.data, tname),
                )
                n += 1
        except Exception as e:  # noqa: BLE001 - any decode failure is a damaged bag
            raise BagError(
                f"{path}: corrupt or truncated MCAP data after {n} readable messages "
                f"({type(e).__name__}: {e})"
            ) from None
        if not complete:
            raise BagError(f"{path}: truncated MCAP file (no summary): {n} messages were readable")


def _known_type(ts, schema, tname: str) -> bool:
    """Whether ``tname`` decodes: a standard type, or registered now from the schema's ros2msg
    text."""
    if tname in ts.types:
        return True
    if schema.encoding != "ros2msg" or not schema.data:
        return False
    from rosbags.typesys import get_types_from_msg

    try:
        ts.register(get_types_from_msg(schema.data.decode(), tname))
    except Exception:  # noqa: BLE001 - an unparsable schema: the topic is skipped
        return False
    return tname in ts.types


def _open(path):
    p = Path(path)
    if not p.is_file():
        raise BagError(f"{p}: bag file not found")
    f = open(p, "rb")
    if f.read(8) != b"\x89MCAP0\r\n":
        f.close()
        raise BagError(f"{p}: not an MCAP file (bad magic)")
    f.seek(0)
    return f


@dataclass
class Recovered:
    """What :func:`recover` got back: messages, attachments, and whether (and where) the input
    was damaged."""

    messages: int
    attachments: int
    damaged: bool
    reason: str = ""


def recover(src: str | Path, dst: str | Path) -> Recovered:
    """Rewrite a damaged bag (a recorder killed, a disk full, a power cut) record by record into
    ``dst`` with its summary and indexes, so the standard readers (``mcap``'s ``make_reader``,
    ``rosbags``) read everything before the damage: at most the chunk being written is lost.

    Raises:
        BagError: ``src`` missing or not MCAP; ``dst`` not writable.
    """
    from mcap import records as R
    from mcap.stream_reader import StreamReader

    mw = _mcap_writer()
    f = _open(src)
    try:
        out = open(dst, "wb")
    except OSError as e:
        f.close()
        raise BagError(f"{dst}: cannot write the recovered bag: {e.strerror or e}") from None
    w = mw.Writer(out, compression=mw.CompressionType.ZSTD, enable_data_crcs=True)
    w.start(profile="ros2", library="visarm recover")
    schemas, channels = {}, {}
    n = n_att = 0
    reason = ""
    try:
        for rec in StreamReader(f, skip_magic=False).records:
            if isinstance(rec, R.Schema) and rec.id not in schemas:
                schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, R.Channel) and rec.id not in channels:
                channels[rec.id] = w.register_channel(
                    rec.topic, rec.message_encoding, schemas.get(rec.schema_id, 0), rec.metadata
                )
            elif isinstance(rec, R.Message) and rec.channel_id in channels:
                w.add_message(
                    channels[rec.channel_id],
                    rec.log_time,
                    rec.data,
                    rec.publish_time,
                    rec.sequence,
                )
                n += 1
            elif isinstance(rec, R.Attachment):
                w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                n_att += 1
            elif isinstance(rec, R.Metadata):
                w.add_metadata(rec.name, rec.metadata)
            elif isinstance(rec, R.DataEnd):
                break  # the rest is the summary: rebuilt by the writer
    except Exception as e:  # noqa: BLE001 - the damage: everything before it is kept
        reason = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    finally:
        f.close()
        w.finish()
        out.close()
    return Recovered(n, n_att, bool(reason), reason)
