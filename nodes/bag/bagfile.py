"""Bags: MCAP files holding depthpuppet messages exactly as they travelled on the wire.

Layout of a bag (MCAP, https://mcap.dev/spec — the container ROS 2 and Foxglove use):

* profile ``depthpuppet``; one **channel per topic**, channel metadata ``{"latched": "true"|"false"}``;
* one **schema per message type**: name = the type name (``Skeleton``), encoding
  ``depthpuppet.spec+json``, data = ``MessageSpec.schema()`` as JSON plus a ``"layout"`` key
  spelling out the byte layout below, so that a reader with no depthpuppet code can find the fields;
* each MCAP **message** record: ``log_time`` = when the recorder received it (ns since the epoch),
  ``publish_time`` = the publisher's ``pub_time``, ``sequence`` = the publisher's ``seq`` (mod 2³²);
  ``data`` = the message's ZeroMQ frames after the topic frame (see ``messages/wire.py``)::

      u32 n                     number of frames (1 header + one per array sent)
      n × u32 length            byte length of each frame
      frame 0: header           44-byte little-endian prefix <4sHHQddQI at byte offsets
                                0 magic "DPUP", 4 wire version, 6 flags, 8 seq, 16 stamp,
                                24 pub_time, 32 publisher id, 40 JSON length; then UTF-8 JSON
                                {"type", "version", "fields": {scalar: value},
                                 "arrays": [[name, dtype, shape], …]}
      frame i ≥ 1               raw little-endian C-order bytes of arrays[i-1]

* chunks are small (``chunk_size``) and the writer also closes a chunk every ``chunk_seconds``
  and flushes it to the OS, so after a SIGKILL everything up to the last complete chunk is readable;
  a file without the MCAP footer is reported as *not closed*.

Reading is a sequential scan of top-level records (not the summary index), so that a file which
was never closed reads the same way as one that was. Damage is reported as a
:class:`~nodes.errors.UserError` naming the file and the byte offset.
"""

from __future__ import annotations

import io
import json
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import numpy as np
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Message as McapMessage, Metadata, Schema
from mcap.data_stream import ReadDataStream
from mcap.stream_reader import CRCValidationError, breakup_chunk
from mcap.writer import CompressionType, Writer

import messages as msg
from messages.wire import PREFIX
from nodes.errors import UserError

PROFILE = "depthpuppet"
SCHEMA_ENCODING = "depthpuppet.spec+json"
MESSAGE_ENCODING = "depthpuppet.frames"
MAGIC = b"\x89MCAP0\r\n"
RECORDING_METADATA = "depthpuppet.recording"
LAYOUT = (
    "data = u32 n, n x u32 frame lengths, then the n frames. Frame 0 is the header: a 44-byte "
    "little-endian prefix <4sHHQddQI (byte offsets: 0 magic 'DPUP', 4 wire version, 6 flags, 8 seq, "
    "16 stamp, 24 pub_time, 32 publisher, 40 json_len) followed by json_len bytes of UTF-8 JSON {type, version, fields: "
    "{scalar: value}, arrays: [[name, dtype, shape], ...]}. Frame i>=1 holds the raw little-endian "
    "C-order bytes of arrays[i-1].")
COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
_U32 = struct.Struct("<I")
_RECORD_HEAD = struct.Struct("<BQ")


def schema_json(spec: msg.MessageSpec) -> bytes:
    """The schema stored with every channel of this type (``MessageSpec.schema()`` + layout)."""
    return json.dumps({**spec.schema(), "layout": LAYOUT}, indent=1).encode()


def pack_frames(frames: Sequence) -> bytes:
    """MCAP message data for the wire frames ``frames`` (header first, no topic frame)."""
    views = [memoryview(f).cast("B") if not isinstance(f, bytes) else f for f in
             (getattr(f, "buffer", f) for f in frames)]
    head = struct.pack(f"<{1 + len(views)}I", len(views), *(len(v) for v in views))
    return b"".join([head, *views])


def unpack_frames(data: bytes | memoryview) -> list[memoryview]:
    """Inverse of :func:`pack_frames`: views into ``data`` (no copy). Raises ``ValueError``."""
    view = memoryview(data)
    if len(view) < 4:
        raise ValueError("message data shorter than its frame count")
    (n,) = _U32.unpack_from(view)
    table_end = 4 + 4 * n
    if n < 1 or table_end > len(view):
        raise ValueError(f"frame count {n} does not fit in {len(view)} bytes")
    lengths = struct.unpack_from(f"<{n}I", view, 4)
    if table_end + sum(lengths) != len(view):
        raise ValueError(f"frame lengths add up to {table_end + sum(lengths)} bytes, data has {len(view)}")
    out, pos = [], table_end
    for length in lengths:
        out.append(view[pos:pos + length])
        pos += length
    return out


@dataclass(frozen=True)
class HeaderInfo:
    """What a recorder needs from a wire header frame without decoding the arrays."""
    type_name: str
    seq: int
    stamp: float
    pub_time: float
    publisher: int


def read_header(header_frame) -> HeaderInfo:
    """Parse the prefix and type name of a header frame. Raises ``ValueError`` when malformed."""
    view = memoryview(getattr(header_frame, "buffer", header_frame))
    if len(view) < PREFIX.size:
        raise ValueError(f"header of {len(view)} bytes, shorter than the {PREFIX.size}-byte prefix")
    magic, _wv, _flags, seq, stamp, pub_time, publisher, json_len = PREFIX.unpack_from(view)
    if magic != msg.wire.MAGIC or json_len != len(view) - PREFIX.size:
        raise ValueError("not a depthpuppet header frame")
    try:
        type_name = json.loads(bytes(view[PREFIX.size:]))["type"]
    except (ValueError, KeyError, TypeError):
        raise ValueError("header JSON unreadable") from None
    if type_name not in msg.TYPES:
        raise ValueError(f"unknown message type {type_name!r}")
    return HeaderInfo(type_name, seq, stamp, pub_time, publisher)


def _ns(seconds: float) -> int:
    return max(0, int(round(seconds * 1e9))) if np.isfinite(seconds) else 0


class BagWriter:
    """Write wire frames (or messages) to an MCAP bag.

    ``add_frames`` stores the frames as received (the recorder's path, no decode); ``add`` encodes a
    message first (the importers' path). ``close`` writes the summary and the footer; until then the
    file is readable up to the last flushed chunk (every ``chunk_size`` bytes or ``chunk_seconds``).
    """

    def __init__(self, path: str | Path, *, chunk_size: int = 256 * 1024, chunk_seconds: float = 1.0,
                 compression: str = "none", library: str = "depthpuppet") -> None:
        self.path = Path(path)
        if compression not in COMPRESSION:
            raise UserError(f"{path}: compression {compression!r}: expected one of {sorted(COMPRESSION)}")
        try:
            self._file = open(self.path, "wb")
        except OSError as e:
            raise UserError(f"{path}: cannot write: {e.strerror}") from None
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSION[compression])
        self._writer.start(profile=PROFILE, library=library)
        self._file.flush()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._chunk_seconds = chunk_seconds
        self._last_flush = time.monotonic()
        self._seq: dict[str, int] = {}
        self.message_count = 0
        self.closed = False

    def channel(self, topic: str, type_name: str, latched: bool = False) -> int:
        """The channel id for ``topic`` (created on first use)."""
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(type_name)
            if sid is None:
                spec = msg.TYPES[type_name].spec
                sid = self._writer.register_schema(type_name, SCHEMA_ENCODING, schema_json(spec))
                self._schemas[type_name] = sid
            cid = self._writer.register_channel(
                topic, MESSAGE_ENCODING, sid, {"latched": "true" if latched else "false", "type": type_name})
            self._channels[topic] = cid
        return cid

    def add_frames(self, topic: str, frames: Sequence, log_time: float, *, header: HeaderInfo | None = None,
                   latched: bool = False) -> HeaderInfo:
        """Store one message given as its wire frames (header + arrays). Returns its parsed header."""
        h = header or read_header(frames[0])
        cid = self.channel(topic, h.type_name, latched)
        self._writer.add_message(cid, log_time=_ns(log_time), data=pack_frames(frames),
                                 publish_time=_ns(h.pub_time), sequence=h.seq & 0xFFFFFFFF)
        self.message_count += 1
        self._file.flush()  # chunks the writer finished go to the OS now (crash safety)
        if self._chunk_seconds and time.monotonic() - self._last_flush > self._chunk_seconds:
            self.flush()
        return h

    def add(self, topic: str, message: msg.Message, log_time: float | None = None, *,
            latched: bool = False, pub_time: float | None = None) -> None:
        """Encode and store ``message``; seq counts per topic from 1, log_time defaults to the stamp."""
        seq = self._seq.get(topic, 0) + 1
        self._seq[topic] = seq
        t = message.stamp if log_time is None else log_time
        frames = msg.encode(topic, message, seq, t if pub_time is None else pub_time)[1:]
        self.add_frames(topic, frames, t, latched=latched)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS."""
        self._writer.flush()
        self._last_flush = time.monotonic()

    def close(self, metadata: dict[str, str] | None = None) -> None:
        if self.closed:
            return
        if metadata:
            self.add_metadata(RECORDING_METADATA, metadata)
        self._writer.finish()
        self._file.close()
        self.closed = True

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    type_name: str
    latched: bool
    schema: dict


def _bump_version(frames: list, version: int) -> list:
    """The same wire frames with the header's type version set to ``version`` (arrays untouched)."""
    header = bytes(frames[0])
    prefix = list(msg.wire.PREFIX.unpack_from(header))
    doc = json.loads(header[msg.wire.PREFIX.size:])
    doc["version"] = version
    text = json.dumps(doc, separators=(",", ":")).encode()
    prefix[-1] = len(text)
    return [msg.wire.PREFIX.pack(*prefix) + text, *frames[1:]]


#: Reading older bags: (type, stored version) → a function from its wire frames to the current
#: version's. Skeleton v1 → v2: v2 only adds the optional ``joint_flags``, so a v1 record is a v2
#: record without them (messages/WIRE.md, "Versions").
MIGRATIONS = {("Skeleton", 1): lambda frames: _bump_version(frames, 2)}


@dataclass
class BagMessage:
    """One stored message: where it came from, when, and its wire frames (views, no copy)."""
    topic: str
    type_name: str
    log_time: float       # seconds since the epoch, when the recorder received it
    publish_time: float   # the publisher's pub_time
    sequence: int
    latched: bool
    frames: list[memoryview]

    def decode(self) -> msg.Message:
        """The message (arrays are read-only views into the bag's buffer)."""
        return msg.decode([msg.topic_frame(self.topic), *self.frames], msg.TYPES[self.type_name])[1]


@dataclass
class ScanResult:
    """What a full scan found besides the messages (filled in as the scan goes)."""
    closed: bool = False
    truncated_at: int | None = None   # byte offset of the incomplete record, if any
    file_size: int = 0
    library: str = ""
    profile: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


class BagReader:
    """Sequential reader of a depthpuppet bag, tolerant of files that were never closed.

    ``messages()`` yields :class:`BagMessage` in file order (= receive order for a recording).
    A missing footer is normal after a crash (``scan.closed`` is False). A record cut off by the
    end of the file raises :class:`UserError` unless ``allow_truncated`` (then reading stops
    there and ``scan.truncated_at`` says where); corruption (bad magic, CRC mismatch, impossible
    lengths, undecodable record) always raises :class:`UserError` naming the byte offset.
    """

    def __init__(self, path: str | Path, *, allow_truncated: bool = False) -> None:
        self.path = Path(path)
        self.allow_truncated = allow_truncated
        try:
            self.size = os.path.getsize(self.path)
        except OSError as e:
            raise UserError(f"{path}: cannot read: {e.strerror}") from None
        if self.size == 0:
            raise UserError(f"{path}: byte 0: file is empty, expected an MCAP bag")
        with open(self.path, "rb") as f:
            magic = f.read(len(MAGIC))
        if magic != MAGIC[:len(magic)] or len(magic) < len(MAGIC):
            what = "file too short for the MCAP magic" if magic == MAGIC[:len(magic)] else "not an MCAP file (bad magic)"
            raise UserError(f"{path}: byte 0: {what}")
        self.channels: dict[int, ChannelInfo] = {}
        self.scan = ScanResult(file_size=self.size)

    def _fail(self, pos: int, what: str) -> UserError:
        return UserError(f"{self.path}: byte {pos}: {what}")

    def _records(self, f) -> Iterator[tuple[int, int, bytes]]:
        """Top-level (offset, opcode, body) with completeness checks."""
        pos = len(MAGIC)
        f.seek(pos)
        while pos < self.size:
            head = f.read(_RECORD_HEAD.size)
            if len(head) < _RECORD_HEAD.size:
                if self._truncated(pos, "file ends inside a record header"):
                    return
            opcode, length = _RECORD_HEAD.unpack(head)
            if opcode == 0 or 0x11 <= opcode < 0x80:
                raise self._fail(pos, f"invalid record opcode 0x{opcode:02x} (corrupted file)")
            end = pos + _RECORD_HEAD.size + length
            if end > self.size:
                name = Opcode(opcode).name if opcode in Opcode._value2member_map_ else f"0x{opcode:02x}"
                if self._truncated(pos, f"file ends inside a {name} record of {length} bytes "
                                        f"(truncated at {self.size} bytes)"):
                    return
            body = f.read(length)
            yield pos, opcode, body
            pos = end
            if opcode == Opcode.FOOTER:
                tail = f.read(len(MAGIC))
                if tail != MAGIC:
                    raise self._fail(pos, "footer not followed by the closing MCAP magic")
                self.scan.closed = True
                return

    def _truncated(self, pos: int, what: str) -> bool:
        self.scan.truncated_at = pos
        if not self.allow_truncated:
            raise self._fail(pos, what + "; use --allow-truncated to read what comes before")
        return True

    def _channel(self, ch: Channel, schemas: dict[int, Schema], pos: int) -> None:
        if ch.id in self.channels:
            return
        schema = schemas.get(ch.schema_id)
        if schema is None or schema.encoding != SCHEMA_ENCODING or ch.message_encoding != MESSAGE_ENCODING:
            raise self._fail(pos, f"channel {ch.topic!r} is not a depthpuppet channel "
                                  f"(schema encoding {getattr(schema, 'encoding', None)!r})")
        try:
            schema_doc = json.loads(schema.data)
        except ValueError:
            raise self._fail(pos, f"schema {schema.name!r} is not JSON") from None
        if schema.name not in msg.TYPES:
            raise self._fail(pos, f"channel {ch.topic!r}: unknown message type {schema.name!r}")
        if (schema.name, schema_doc.get("version")) in MIGRATIONS:
            schema_doc = {**schema_doc, "migrated_from": schema_doc.get("version"),
                          "version": msg.TYPES[schema.name].spec.version}
        if schema_doc.get("version") != msg.TYPES[schema.name].spec.version:
            raise self._fail(pos, f"channel {ch.topic!r}: {schema.name} version {schema_doc.get('version')}, "
                                  f"this program reads version {msg.TYPES[schema.name].spec.version}")
        self.channels[ch.id] = ChannelInfo(ch.id, ch.topic, schema.name,
                                           ch.metadata.get("latched") == "true", schema_doc)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Every message in file order (optionally only on ``topics``)."""
        wanted = None if topics is None else set(topics)
        schemas: dict[int, Schema] = {}
        with open(self.path, "rb") as f:
            for pos, opcode, body in self._records(f):
                try:
                    stream = ReadDataStream(io.BytesIO(body))
                    if opcode == Opcode.CHUNK:
                        inner = breakup_chunk(Chunk.read(stream), validate_crc=True)
                    elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                        inner = [{Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read}[opcode](stream)
                                 if opcode != Opcode.MESSAGE else McapMessage.read(stream, len(body))]
                    elif opcode == Opcode.HEADER:
                        h = Header.read(stream)
                        self.scan.profile, self.scan.library = h.profile, h.library
                        continue
                    elif opcode == Opcode.METADATA:
                        m = Metadata.read(stream)
                        self.scan.metadata[m.name] = dict(m.metadata)
                        continue
                    else:
                        continue
                except CRCValidationError:
                    raise self._fail(pos, f"{Opcode(opcode).name} record fails its CRC check (corrupted data)") from None
                except (McapError, ValueError, struct.error, UnicodeDecodeError, zlib.error, KeyError) as e:
                    raise self._fail(pos, f"unreadable {Opcode(opcode).name} record ({e or type(e).__name__})") from None
                except Exception as e:  # decompressors raise their own error types
                    raise self._fail(pos, f"unreadable {Opcode(opcode).name} record ({type(e).__name__}: {e})") from None
                for rec in inner:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        self._channel(rec, schemas, pos)
                    elif isinstance(rec, McapMessage):
                        ch = self.channels.get(rec.channel_id)
                        if ch is None:
                            raise self._fail(pos, f"message on unknown channel {rec.channel_id}")
                        if wanted is not None and ch.topic not in wanted:
                            continue
                        try:
                            frames = unpack_frames(rec.data)
                        except ValueError as e:
                            raise self._fail(pos, f"message on {ch.topic!r}: {e}") from None
                        old = ch.schema.get("migrated_from")
                        if old is not None:
                            frames = MIGRATIONS[(ch.type_name, old)](frames)
                        yield BagMessage(ch.topic, ch.type_name, rec.log_time * 1e-9, rec.publish_time * 1e-9,
                                         rec.sequence, ch.latched, frames)
