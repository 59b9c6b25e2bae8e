"""The wire contract: round trips, zero-copy, and rejection of everything malformed."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import messages as msg
from messages.wire import PREFIX


def sample_messages():
    rng = np.random.default_rng(0)
    return [
        msg.DepthImage(depth=rng.integers(0, 5000, (240, 320), dtype=np.uint16), fx=285.0, fy=285.0, cx=160, cy=120, stamp=1.5),
        msg.ColorImage(rgb=rng.integers(0, 255, (4, 5, 3), dtype=np.uint8), fx=1, fy=1, cx=2, cy=2),
        msg.Skeleton(positions=rng.normal(size=(15, 3)), confidence=np.ones(15), user_id=3, stamp=2.0),
        msg.FrameLabel(kind="swap", joints=np.array([2, 3])),
        msg.Pose(rig="makehuman", rotations=np.tile([1, 0, 0, 0], (20, 1)), root_translation=[0, 1, 0],
                 joint_flags=np.zeros(20), flags=msg.FLAG_OUTLIER),
        msg.Rig(name="r", joint_names=["hips", "spine"], parents=[-1, 0], rest_positions=np.zeros((2, 3))),
        msg.MeshTopology(rig="r", faces=np.zeros((7, 3)), rest_vertices=rng.normal(size=(9, 3))),
        msg.MeshVertices(vertices=rng.normal(size=(13000, 3)), normals=rng.normal(size=(13000, 3))),
        msg.MeshVertices(vertices=rng.normal(size=(10, 3))),
        msg.Diagnostics(node="n", pid=1, uptime=3.0, stats={"published": {"/x": {"count": 3}}}),
    ]


@pytest.mark.parametrize("m", sample_messages(), ids=lambda m: m.spec.name)
def test_round_trip_preserves_every_field(m):
    frames = msg.encode("/t", m, seq=42, pub_time=9.0, publisher=7)
    topic, out = msg.decode(frames)
    assert topic == "/t" and type(out) is type(m)
    assert (out.seq, out.pub_time, out.publisher) == (42, 9.0, 7)
    assert out.stamp == m.stamp or (np.isnan(out.stamp) and np.isnan(m.stamp))
    for s in m.spec.scalars:
        assert getattr(out, s.name) == getattr(m, s.name)
    for a in m.spec.arrays:
        x, y = getattr(m, a.name), getattr(out, a.name)
        if x is None:
            assert y is None
        else:
            assert y.dtype == np.dtype(a.dtype) and np.array_equal(x, y)


def test_arrays_travel_without_copies():
    m = msg.MeshVertices(vertices=np.ones((13000, 3), np.float32))
    frames = msg.encode("/mesh", m, 1, 0.0)
    assert frames[2] is m.vertices  # the array's own buffer is the frame
    _, out = msg.decode(frames)
    assert np.shares_memory(out.vertices, m.vertices)  # the decoded array views the frame


def test_construction_converts_dtype_and_checks_shapes():
    s = msg.Skeleton(positions=np.zeros((15, 3), np.float64), confidence=np.ones(15))
    assert s.positions.dtype == np.float32
    with pytest.raises(msg.MessageError, match="N is 14"):
        msg.Skeleton(positions=np.zeros((15, 3)), confidence=np.ones(14))
    with pytest.raises(msg.MessageError, match="expected shape N×3"):
        msg.Skeleton(positions=np.zeros((15, 4)), confidence=np.ones(15))
    with pytest.raises(msg.MessageError, match="required array missing"):
        msg.Skeleton(positions=np.zeros((15, 3)))
    with pytest.raises(msg.MessageError, match="unknown fields"):
        msg.Skeleton(positions=np.zeros((15, 3)), confidence=np.ones(15), colour=1)


def _with_header(frames, edit):
    prefix = bytes(frames[1][:PREFIX.size])
    meta = json.loads(bytes(frames[1][PREFIX.size:]))
    edit(meta)
    body = json.dumps(meta).encode()
    fields = list(PREFIX.unpack(prefix))
    fields[-1] = len(body)
    return [frames[0], PREFIX.pack(*fields) + body, *frames[2:]]


def _skeleton_frames():
    return msg.encode("/skeleton", msg.Skeleton(positions=np.zeros((15, 3)), confidence=np.ones(15)), 1, 0.0)


@pytest.mark.parametrize("mutate, reason", [
    (lambda f: f[:1], "at least a topic and a header"),
    (lambda f: [b"/skeleton", *f[1:]], "NUL-terminated"),
    (lambda f: [f[0], b"XXXX" + f[1][4:], *f[2:]], "bad magic"),
    (lambda f: [f[0], f[1][:10], *f[2:]], "shorter than"),
    (lambda f: [f[0], f[1] + b" ", *f[2:]], "JSON bytes"),
    (lambda f: f[:3], "array frames"),
    (lambda f: [*f[:2], f[2].tobytes()[:-4], f[3]], "bytes, shape"),
    (lambda f: _with_header(f, lambda m: m.update(type="Nope")), "unknown message type"),
    (lambda f: _with_header(f, lambda m: m.update(version=99)), "version 99"),
    (lambda f: _with_header(f, lambda m: m["arrays"][0].__setitem__(1, "float64")), "dtype 'float64'"),
    (lambda f: _with_header(f, lambda m: m["arrays"][1].__setitem__(2, [14])), "bytes, shape|N is"),
    (lambda f: _with_header(f, lambda m: m["fields"].update(user_id="x")), "expected int"),
    (lambda f: _with_header(f, lambda m: m["fields"].pop("joint_set")), "missing"),
    (lambda f: _with_header(f, lambda m: m["arrays"].__setitem__(0, ["bogus", "float32", [15, 3]])), "unknown array"),
])
def test_malformed_messages_are_rejected_with_a_reason(mutate, reason):
    with pytest.raises(msg.DecodeError, match=reason):
        msg.decode(mutate(_skeleton_frames()))


def test_decoder_checks_the_expected_type():
    with pytest.raises(msg.DecodeError, match="this topic carries Pose"):
        msg.decode(_skeleton_frames(), msg.Pose)


# ------------------------------------------------------------------ fuzzing: ≥ 10,000 inputs

def _decode_or_reason(frames):
    try:
        msg.decode(frames)
    except msg.DecodeError as e:
        assert str(e)  # every rejection says why
        return False
    return True


@settings(max_examples=5000, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(st.binary(max_size=300), min_size=0, max_size=6))
def test_fuzz_random_frames_never_crash_the_decoder(frames):
    _decode_or_reason(frames)


@settings(max_examples=5500, deadline=None, suppress_health_check=list(HealthCheck))
@given(which=st.integers(0, 9), frame=st.integers(0, 3), pos=st.integers(0, 10**6),
       byte=st.integers(0, 255), cut=st.integers(0, 400), op=st.sampled_from(["flip", "cut", "insert", "drop", "dup"]))
def test_fuzz_mutated_messages_never_crash_the_decoder(which, frame, pos, byte, cut, op):
    m = sample_messages()[which]
    frames = [bytes(memoryview(f).cast("B")) for f in msg.encode("/t", m, 1, 0.0)]
    i = frame % len(frames)
    b = bytearray(frames[i])
    if op == "flip" and b:
        b[pos % len(b)] ^= byte or 1
    elif op == "cut":
        del b[cut % (len(b) + 1):]
    elif op == "insert":
        b[pos % (len(b) + 1):pos % (len(b) + 1)] = bytes([byte])
    frames[i] = bytes(b)
    if op == "drop":
        del frames[i]
    elif op == "dup":
        frames.insert(i, frames[i])
    if _decode_or_reason(frames):
        # a mutation may land in data bytes and stay valid: then the structure must be intact
        _, out = msg.decode(frames)
        assert type(out) is type(m)
