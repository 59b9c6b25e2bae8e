"""Encoding and decoding of messages as ZeroMQ multipart messages (layout in ``WIRE.md``).

``encode`` returns the frames to hand to ``socket.send_multipart(frames, copy=False)``: the array
frames *are* the arrays' buffers (no copy). ``decode`` takes the frames from
``socket.recv_multipart(copy=False)`` and returns arrays that view the received buffers
(read-only, no copy). It validates everything against the declaration before building the message,
so a message is either accepted whole or rejected with a :class:`DecodeError` saying why.
"""

from __future__ import annotations

import functools
import json
import math
import struct
from typing import Sequence

import numpy as np

from .spec import Message, MessageError
from .types import TYPES

MAGIC = b"DPUP"
WIRE_VERSION = 1
#: magic, wire version, flags, seq, stamp, pub_time, publisher id, JSON length
PREFIX = struct.Struct("<4sHHQddQI")
MAX_HEADER_BYTES = 1 << 20


class DecodeError(MessageError):
    """A received message was rejected; ``str(err)`` is the reason."""


def topic_frame(topic: str) -> bytes:
    """Frame 0: the topic name, NUL-terminated, so that ZeroMQ's prefix matching is exact."""
    return topic.encode() + b"\0"


def encode(topic: str | bytes, msg: Message, seq: int, pub_time: float, publisher: int = 0) -> list:
    """Frames for ``msg`` on ``topic``. ``topic`` may be a precomputed :func:`topic_frame`."""
    spec = msg.spec
    d = msg.__dict__
    arrays = []
    shapes = []
    for a in spec.arrays:
        v = d.get(a.name)
        if v is None:
            shapes.append(None)
            continue
        if not v.flags.c_contiguous or v.dtype.byteorder == ">":
            v = np.ascontiguousarray(v, dtype=a.wire_dtype)
        arrays.append(v)
        shapes.append(v.shape)
    header_json = _header_json(spec, tuple(d[s.name] for s in spec.scalars), tuple(shapes))
    prefix = PREFIX.pack(MAGIC, WIRE_VERSION, 0, seq, msg.stamp, pub_time, publisher, len(header_json))
    t = topic if isinstance(topic, bytes) else topic_frame(topic)
    return [t, prefix + header_json, *arrays]


_ENCODE_CACHE: dict = {}


def _header_json(spec, scalar_values: tuple, shapes: tuple) -> bytes:
    """The JSON part of the header. Consecutive messages of a topic usually share it, so it is
    cached by (type, scalar values, shapes) when those are hashable."""
    try:
        key = (spec.name, scalar_values, shapes)  # a frozen dataclass hashes slowly
        cached = _ENCODE_CACHE.get(key)
    except TypeError:  # an unhashable scalar (a list, a JSON object)
        key, cached = None, None
    if cached is not None:
        return cached
    descr = [[a.name, a.dtype, list(shape)] for a, shape in zip(spec.arrays, shapes) if shape is not None]
    text = json.dumps(
        {"type": spec.name, "version": spec.version,
         "fields": {s.name: v for s, v in zip(spec.scalars, scalar_values)}, "arrays": descr},
        separators=(",", ":"), allow_nan=False, default=_json_default).encode()
    if key is not None:
        if len(_ENCODE_CACHE) > 256:
            _ENCODE_CACHE.clear()
        _ENCODE_CACHE[key] = text
    return text


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def _buffer(frame) -> memoryview:
    b = getattr(frame, "buffer", None)
    return memoryview(frame) if b is None else b


#: a jump in sequence numbers larger than this is a restart or a forged number, not lost messages
MAX_SEQUENCE_GAP = 1 << 20


def sequence_gap(last: int, seq: int) -> int | None:
    """Messages missing between sequence numbers ``last`` and ``seq`` of one publisher on one topic:
    ``seq - last - 1``, or None when ``seq`` does not continue ``last`` (it went back, or jumped by
    more than :data:`MAX_SEQUENCE_GAP`): a restart or a forgery, to re-base on rather than count
    (one message with seq 2**63 must not add 9.2e18 to "missed" for good). ``seq == last`` is a
    repeat, for the caller to drop."""
    missing = seq - last - 1
    return missing if 0 <= missing <= MAX_SEQUENCE_GAP else None
def _small(frame) -> bytes:
    """A small frame's bytes: a zmq.Frame caches them (one copy, ~0.1 µs on later calls, against
    ~2 µs for bytes(frame.buffer)); bytes and memoryviews are taken as they are."""
    if type(frame) is bytes:
        return frame
    b = getattr(frame, "bytes", None)
    return bytes(memoryview(frame)) if b is None else b


#: topic frame → topic name, for the few topics a process sees (a bounded cache)
_TOPICS: dict[bytes, str] = {}


def read_prefix(header_frame) -> tuple[int, float, float, int]:
    """``(seq, stamp, pub_time, publisher)`` from a header frame, without decoding the rest
    (for counting and skipping messages cheaply). Raises :class:`DecodeError` if it is no header."""
    buf = _small(header_frame)
    if len(buf) < PREFIX.size:
        raise DecodeError(f"header of {len(buf)} bytes is shorter than the {PREFIX.size}-byte prefix")
    magic, wire_version, _flags, seq, stamp, pub_time, publisher, _n = PREFIX.unpack_from(buf)
    if magic != MAGIC or wire_version != WIRE_VERSION:
        raise DecodeError(f"bad magic {magic!r} or wire version {wire_version}")
    return seq, stamp, pub_time, publisher


def decode(frames: Sequence, expected_type: type[Message] | None = None) -> tuple[str, Message]:
    """Decode a multipart message into ``(topic, message)`` or raise :class:`DecodeError`."""
    if len(frames) < 2:
        raise DecodeError(f"{len(frames)} frame(s); a message has at least a topic and a header")
    topic_b = _small(frames[0])
    topic = _TOPICS.get(topic_b)
    if topic is None:
        if not topic_b.endswith(b"\0"):
            raise DecodeError("topic frame is not NUL-terminated")
        try:
            topic = topic_b[:-1].decode()
        except UnicodeDecodeError:
            raise DecodeError("topic is not UTF-8") from None
        if len(_TOPICS) > 1024:
            _TOPICS.clear()
        _TOPICS[topic_b] = topic
    header = _small(frames[1])
    if len(header) < PREFIX.size:
        raise DecodeError(f"header of {len(header)} bytes is shorter than the {PREFIX.size}-byte prefix")
    magic, wire_version, _flags, seq, stamp, pub_time, publisher, json_len = PREFIX.unpack_from(header)
    if magic != MAGIC:
        raise DecodeError(f"bad magic {magic!r}, expected {MAGIC!r}")
    if wire_version != WIRE_VERSION:
        raise DecodeError(f"wire version {wire_version}, this decoder reads {WIRE_VERSION}")
    if json_len != len(header) - PREFIX.size or json_len > MAX_HEADER_BYTES:
        raise DecodeError(f"header says {json_len} JSON bytes, frame has {len(header) - PREFIX.size}")
    cls, scalars, layout = _parse_header_json(header[PREFIX.size:], expected_type)
    if not math.isfinite(stamp) and not math.isnan(stamp):
        raise DecodeError(f"stamp {stamp} is infinite")
    if len(frames) != 2 + len(layout):
        raise DecodeError(f"header lists {len(layout)} arrays, message has {len(frames) - 2} array frames")
    arrays: dict[str, np.ndarray] = {}
    for i, (name, wire, shape, expected) in enumerate(layout):
        buf = _buffer(frames[2 + i])
        if buf.nbytes != expected:
            raise DecodeError(f"{cls.spec.name}.{name}: {buf.nbytes} bytes, shape {list(shape)} needs {expected}")
        # a view of the received buffer (no copy); ndarray() is one call where frombuffer().reshape() is two
        arrays[name] = np.ndarray(shape, wire, buf)
    return topic, cls._from_wire(stamp, seq, pub_time, publisher, dict(scalars), arrays)


@functools.lru_cache(maxsize=256)
def _parse_header_json(text: bytes, expected_type: type[Message] | None):
    """Validate the JSON part of a header: ``(class, scalars, [(name, dtype, shape, bytes)])``.
    Cached: a topic's messages usually repeat the same header JSON (only failures are redone)."""
    try:
        meta = json.loads(text)
    except (UnicodeDecodeError, ValueError) as e:
        raise DecodeError(f"header JSON unreadable: {e}") from None
    if not isinstance(meta, dict):
        raise DecodeError("header JSON is not an object")
    type_name = meta.get("type")
    cls = TYPES.get(type_name) if isinstance(type_name, str) else None
    if cls is None:
        raise DecodeError(f"unknown message type {type_name!r}")
    if expected_type is not None and cls is not expected_type:
        raise DecodeError(f"type {type_name}, this topic carries {expected_type.spec.name}")
    spec = cls.spec
    if meta.get("version") != spec.version:
        raise DecodeError(f"{spec.name} version {meta.get('version')!r}, expected {spec.version}")

    fields = meta.get("fields")
    if not isinstance(fields, dict):
        raise DecodeError("header 'fields' is not an object")
    unknown = set(fields) - {s.name for s in spec.scalars}
    if unknown:
        raise DecodeError(f"{spec.name}: unknown fields {sorted(unknown)}")
    scalars = {}
    for s in spec.scalars:
        if s.name not in fields:
            raise DecodeError(f"{spec.name}.{s.name}: missing")
        try:
            scalars[s.name] = s.check(fields[s.name])
        except MessageError as e:
            raise DecodeError(f"{spec.name}.{e}") from None

    descr = meta.get("arrays")
    if not isinstance(descr, list):
        raise DecodeError("header 'arrays' is not a list")
    by_name = {a.name: a for a in spec.arrays}
    layout = []
    shapes: dict[str, _Shape] = {}
    for i, item in enumerate(descr):
        if not (isinstance(item, list) and len(item) == 3 and isinstance(item[0], str)
                and isinstance(item[2], list) and all(type(n) is int and n >= 0 for n in item[2])):
            raise DecodeError(f"array descriptor {i} is malformed")
        name, dtype, shape = item
        a = by_name.get(name)
        if a is None:
            raise DecodeError(f"{spec.name}: unknown array {name!r}")
        if name in shapes:
            raise DecodeError(f"{spec.name}.{name}: sent twice")
        if dtype != a.dtype:
            raise DecodeError(f"{spec.name}.{name}: dtype {dtype!r}, expected {a.dtype}")
        wire = a.wire_dtype
        shapes[name] = _Shape(shape)
        layout.append((name, wire, tuple(shape), wire.itemsize * math.prod(shape)))
    try:
        spec.check_arrays(shapes)
    except MessageError as e:
        raise DecodeError(str(e)) from None
    return cls, scalars, tuple(layout)


class _Shape:
    """Stands in for an array in shape checks (ndim and shape only)."""

    def __init__(self, shape) -> None:
        self.shape = tuple(shape)
        self.ndim = len(self.shape)
