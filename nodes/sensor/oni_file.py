"""The ``.oni`` container of OpenNI (records of OpenNI 1.x/2.x): inspection and repair.

Layout (OpenNI2 ``Source/Core/OniDataRecords.{h,cpp}``, ``OniFileRecorder.cpp``; all little-endian):
a 24-byte file header (``b"NI10"``, version 4×u8/u16/u32, max timestamp u64, max node id u32), then
records. Every record starts with a 28-byte header — magic ``b"NIR\\0"``, record type u32, node id
u32, *fields size* u32 (including this header), payload size u32, undo-record position u64 — and
the record's fields and payload follow. Property records carry a length-prefixed NUL-terminated
name, a u32 data size and the data. ``NODE_ADDED`` records name a stream (``Depth``, ``Image``,
``IR``) and hold its frame count and the position of its seek table; ``SEEK_TABLE`` payloads are
packed entries of (timestamp u64, configuration id u32, record position u64).

Why repair exists: OpenNI2's file player (``libOniFile``, ``PlayerStream::OnNewDataCallback``)
drops every frame of a stream whose recording has no ``xnCropping`` property — it asks the source
for ``ONI_STREAM_PROPERTY_CROPPING``, gets an error and returns without a word. The recorder writes
that property only when the recorded stream supports cropping, which the Dummy device (and other
drivers) do not. Such a file opens, reports its frame count, and then never delivers a frame: this
is the "playback stalls" seen with recordings of the Dummy device. :func:`repair` inserts a
"cropping disabled" property after each such stream's ``NODE_ADDED`` record and shifts every
absolute file position (undo positions, seek-table positions and entries) accordingly; the result
plays in any OpenNI2 player.
"""

from __future__ import annotations

import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, Iterator

from nodes.errors import UserError

FILE_MAGIC = b"NI10"
RECORD_MAGIC = b"NIR\0"
FILE_HEADER = struct.Struct("<4sBBHIQI")
RECORD_HEADER = struct.Struct("<4sIIIIQ")
SEEK_ENTRY = struct.Struct("<QIQ")

NODE_ADDED_1_0_0_4 = 0x02
INT_PROPERTY = 0x03
REAL_PROPERTY = 0x04
STRING_PROPERTY = 0x05
GENERAL_PROPERTY = 0x06
NODE_REMOVED = 0x07
NODE_DATA_BEGIN = 0x08
NODE_STATE_READY = 0x09
NEW_DATA = 0x0A
END = 0x0B
NODE_ADDED_1_0_0_5 = 0x0C
NODE_ADDED = 0x0D
SEEK_TABLE = 0x0E
NODE_ADDED_TYPES = (NODE_ADDED_1_0_0_4, NODE_ADDED_1_0_0_5, NODE_ADDED)
PROPERTY_TYPES = (INT_PROPERTY, REAL_PROPERTY, STRING_PROPERTY, GENERAL_PROPERTY)
KNOWN_TYPES = set(range(0x02, 0x0F))

#: XnProductionNodeType values of the streams the OpenNI2 player plays.
STREAM_NODE_TYPES = {2: "depth", 3: "color", 5: "ir"}


@dataclass
class Record:
    offset: int
    type: int
    node: int
    fields_size: int
    payload_size: int
    undo: int

    @property
    def end(self) -> int:
        return self.offset + self.fields_size + self.payload_size


@dataclass
class OniStream:
    node: int
    name: str
    kind: str
    codec: str
    frames: int
    node_added: Record
    timestamps_us: tuple[int, int] | None  # (min, max) recorded in NODE_ADDED, if the file has them
    properties: dict[str, bytes] = field(default_factory=dict)
    data_records: int = 0

    @property
    def has_cropping(self) -> bool:
        return "xnCropping" in self.properties

    @property
    def resolution(self) -> tuple[int, int, int] | None:
        """(width, height, fps) from the recorded ``xnMapOutputMode``."""
        mode = self.properties.get("xnMapOutputMode")
        return struct.unpack_from("<III", mode) if mode and len(mode) >= 12 else None


@dataclass
class OniInfo:
    path: Path
    version: tuple[int, int, int, int]
    streams: dict[int, OniStream]
    complete: bool  # has an END record (the recorder was closed properly)

    @property
    def playable(self) -> bool:
        return all(s.has_cropping for s in self.streams.values())


def _read_string(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    raw = buf[pos + 4: pos + 4 + n]
    return raw.split(b"\0", 1)[0].decode("latin-1"), pos + 4 + n


def iter_records(f: BinaryIO, path: Path, size: int) -> Iterator[tuple[Record, bytes]]:
    """Each record with its fields (header included; payload not read), validating the framing."""
    pos = FILE_HEADER.size
    while pos < size:
        f.seek(pos)
        head = f.read(RECORD_HEADER.size)
        if len(head) < RECORD_HEADER.size:
            raise UserError(f"{path}: truncated record header at byte {pos} (file ends at {size})")
        magic, rtype, node, fields_size, payload_size, undo = RECORD_HEADER.unpack(head)
        if magic != RECORD_MAGIC:
            if magic == b"\0\0\0\0" and rtype == 0:
                return  # zero padding after the last record (OpenNI2's recorder leaves some)
            raise UserError(f"{path}: byte {pos}: expected a record (magic 'NIR'), found {magic!r}: corrupt .oni file")
        if rtype not in KNOWN_TYPES or fields_size < RECORD_HEADER.size or pos + fields_size + payload_size > size:
            raise UserError(f"{path}: byte {pos}: record type {rtype} with {fields_size}+{payload_size} bytes "
                            f"does not fit the file ({size} bytes): corrupt or truncated .oni file")
        rec = Record(pos, rtype, node, fields_size, payload_size, undo)
        fields = head + f.read(fields_size - RECORD_HEADER.size)
        yield rec, fields
        if rtype == END:
            return
        pos = rec.end


def inspect(path: str | Path) -> OniInfo:
    """Read the streams, frame counts and properties of an ``.oni`` file (no frame decoding).

    Raises :class:`UserError` naming the file for a missing, unreadable, non-ONI or corrupt file.
    """
    path = Path(path)
    try:
        f = open(path, "rb")
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except OSError as e:
        raise UserError(f"{path}: cannot read: {e.strerror}") from None
    with f:
        size = path.stat().st_size
        head = f.read(FILE_HEADER.size)
        if len(head) < FILE_HEADER.size or head[:4] != FILE_MAGIC:
            raise UserError(f"{path}: not an OpenNI recording (expected the '.oni' magic 'NI10' at byte 0, "
                            f"found {head[:4]!r})")
        _, major, minor, maint, build, _, _ = FILE_HEADER.unpack(head)
        streams: dict[int, OniStream] = {}
        complete = False
        for rec, fields in iter_records(f, path, size):
            if rec.type in NODE_ADDED_TYPES:
                name, p = _read_string(fields, RECORD_HEADER.size)
                node_type, codec, frames = struct.unpack_from("<I4sI", fields, p)
                span = None
                if rec.type != NODE_ADDED_1_0_0_4 and len(fields) >= p + 28:
                    span = struct.unpack_from("<QQ", fields, p + 12)
                if node_type in STREAM_NODE_TYPES:
                    streams[rec.node] = OniStream(rec.node, name, STREAM_NODE_TYPES[node_type],
                                                  codec.decode("latin-1"), frames, rec, span)
            elif rec.type in PROPERTY_TYPES and rec.node in streams:
                name, p = _read_string(fields, RECORD_HEADER.size)
                (n,) = struct.unpack_from("<I", fields, p)
                streams[rec.node].properties[name] = fields[p + 4: p + 4 + n]
            elif rec.type == NEW_DATA and rec.node in streams:
                streams[rec.node].data_records += 1
            elif rec.type == END:
                complete = True
    if not streams:
        raise UserError(f"{path}: no depth, colour or IR stream in this recording")
    return OniInfo(path, (major, minor, maint, build), streams, complete)


def _property_record(node: int, name: str, data: bytes, rtype: int = GENERAL_PROPERTY) -> bytes:
    raw_name = name.encode() + b"\0"
    fields = struct.pack("<I", len(raw_name)) + raw_name + struct.pack("<I", len(data)) + data
    return RECORD_HEADER.pack(RECORD_MAGIC, rtype, node, RECORD_HEADER.size + len(fields), 0, 0) + fields


#: ``XnCropping`` {XnBool (int) enabled; u16 x, y, width, height}, all zero: cropping off.
CROPPING_OFF = struct.pack("<iHHHH", 0, 0, 0, 0, 0)


def field_of_view_property(hfov: float, vfov: float) -> tuple[str, bytes]:
    """The ``xnFOV`` property (two doubles, radians) the player turns into the streams' FOV."""
    return "xnFOV", struct.pack("<dd", hfov, vfov)


def int_property(name: str, value: int) -> tuple[str, bytes, int]:
    """An integer property (u64), e.g. ``int_property("xnMirror", 1)``, for :func:`insert_properties`."""
    return name, struct.pack("<Q", value), INT_PROPERTY


def insert_properties(src: str | Path, dst: str | Path, additions: dict[int, list[tuple]]) -> int:
    """Copy ``src`` to ``dst`` with property records — ``(name, data)`` (general) or
    ``(name, data, record type)`` — added to streams (by node id), right after each stream's
    ``NODE_ADDED`` record; every absolute position in the file is shifted. Returns the number of
    records inserted."""
    src, dst = Path(src), Path(dst)
    info = inspect(src)
    inserts: dict[int, bytes] = {}  # original offset of the record the bytes go in front of
    with open(src, "rb") as f:
        size = src.stat().st_size
        records = [(rec, fields) for rec, fields in iter_records(f, src, size)]
        count = 0
        for node, props in additions.items():
            added = info.streams[node].node_added
            blob = b"".join(_property_record(node, *prop) for prop in props)
            inserts[added.end] = inserts.get(added.end, b"") + blob
            count += len(props)
        points = sorted(inserts)

        def moved(pos: int) -> int:
            return pos + sum(len(inserts[p]) for p in points if p <= pos)

        with open(dst, "wb") as out:
            f.seek(0)
            out.write(f.read(FILE_HEADER.size))
            for rec, fields in records:
                if rec.offset in inserts:
                    out.write(inserts[rec.offset])
                fields = bytearray(fields)
                if rec.undo:
                    struct.pack_into("<Q", fields, 20, moved(rec.undo))
                if rec.type == NODE_ADDED:
                    (seek_table,) = struct.unpack_from("<Q", fields, rec.fields_size - 8)
                    if seek_table:
                        struct.pack_into("<Q", fields, rec.fields_size - 8, moved(seek_table))
                out.write(fields)
                f.seek(rec.offset + rec.fields_size)
                if rec.type == SEEK_TABLE:
                    table = bytearray(f.read(rec.payload_size))
                    for i in range(len(table) // SEEK_ENTRY.size):
                        t, c, p = SEEK_ENTRY.unpack_from(table, i * SEEK_ENTRY.size)
                        if p:
                            SEEK_ENTRY.pack_into(table, i * SEEK_ENTRY.size, t, c, moved(p))
                    out.write(table)
                else:
                    remaining = rec.payload_size
                    while remaining:
                        chunk = f.read(min(remaining, 1 << 20))
                        out.write(chunk)
                        remaining -= len(chunk)
    return count


def repair(src: str | Path, dst: str | Path | None = None) -> list[str]:
    """Make ``src`` playable by OpenNI2's file player (see the module docstring), writing ``dst``
    (``None``: in place). Returns the names of the streams repaired (empty: nothing to do)."""
    src = Path(src)
    info = inspect(src)
    missing = {n: [("xnCropping", CROPPING_OFF)] for n, s in info.streams.items() if not s.has_cropping}
    target = Path(dst) if dst is not None else src
    if not missing:
        if target != src:
            shutil.copyfile(src, target)
        return []
    tmp = target.with_name(target.name + ".repairing")
    try:
        insert_properties(src, tmp, missing)
        tmp.replace(target)
    finally:
        tmp.unlink(missing_ok=True)
    return [info.streams[n].name for n in missing]
