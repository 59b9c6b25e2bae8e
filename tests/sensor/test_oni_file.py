"""``.oni`` files: why OpenNI2's player stalls on recordings of the Dummy device, the repair, and
what the repaired file gives back — all against the real OpenNI2 runtime."""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import pytest

from nodes.sensor import library, oni_file
from nodes.sensor.device import Sensor, intrinsics_from_fov, parse_uri
from nodes.errors import UserError


def _play(path, seconds: float, speed: float = -1.0) -> list:
    """Frame indices and images OpenNI2's player delivers within ``seconds``."""
    return library.call(_play_here, path, seconds, speed)


def _play_here(path, seconds: float, speed: float) -> list:
    ni = library.openni2()
    dev = ni.Device(str(path).encode())
    stream = dev.create_depth_stream()
    dev.playback.set_speed(speed)
    dev.playback.set_repeat_enabled(False)
    stream.start()
    got, end = [], time.monotonic() + seconds
    n = stream.get_number_of_frames()
    try:
        while time.monotonic() < end and len(got) < n:
            if ni.wait_for_any_stream([stream], 0.1) is None:
                continue
            f = stream.read_frame()
            got.append((f.frameIndex, np.frombuffer(f.get_buffer_as_uint16(), np.uint16).reshape(f.height, f.width).copy()))
            f.close()
    finally:
        stream.stop()
        time.sleep(0.1)
        stream.close()
        dev.close()
    return got


def test_raw_recording_announces_frames_but_lacks_cropping(raw_recording):
    path, live = raw_recording
    info = oni_file.inspect(path)
    (depth,) = info.streams.values()
    assert (depth.name, depth.kind, depth.codec, depth.resolution) == ("Depth", "depth", "16zT", (320, 240, 30))
    assert depth.frames == depth.data_records > 0
    assert info.complete
    assert not depth.has_cropping and not info.playable


def test_openni2_player_delivers_nothing_from_the_raw_file(raw_recording):
    """The stall, reproduced: the file opens and announces its frames, and the player never
    delivers one (PlayerStream drops frames of sources without a cropping property)."""
    path, _ = raw_recording
    assert _play(path, 1.5) == []


def test_repaired_file_plays_every_frame_losslessly(raw_recording, recording):
    raw, live = raw_recording
    path, _ = recording
    info = oni_file.inspect(path)
    assert info.playable and info.streams[1].frames == oni_file.inspect(raw).streams[1].frames
    played = _play(path, 10.0)
    assert [i for i, _ in played] == list(range(1, info.streams[1].frames + 1))
    # lossless: the played frames are a contiguous run of the frames read live while recording
    first = next(k for k, img in enumerate(live) if np.array_equal(img, played[0][1]))
    for k, (_, img) in enumerate(played):
        assert np.array_equal(img, live[first + k])


def _records(path):
    with open(path, "rb") as f:
        return list(oni_file.iter_records(f, path, path.stat().st_size))


def test_repair_shifts_every_position(raw_recording, recording):
    """Seek-table entries and undo positions must point at the moved records. (Not checked by
    seeking: OpenNI2 2.2's player waits forever when a seek fails, so nothing here seeks.)"""
    raw, _ = raw_recording
    path, _ = recording
    before, after = _records(raw), _records(path)
    assert len(after) == len(before) + 1
    inserted = [r for r, fields in after if r.type == oni_file.GENERAL_PROPERTY and b"xnCropping" in fields]
    assert len(inserted) == 1 and inserted[0].fields_size == 59
    by_offset = {r.offset: (r, fields) for r, fields in after}
    data = path.read_bytes()
    for r, fields in after:
        if r.undo:
            assert by_offset[r.undo][0].type == r.type or r.type == oni_file.NODE_REMOVED
        if r.type == oni_file.NODE_ADDED:
            (seek_table,) = struct.unpack_from("<Q", fields, r.fields_size - 8)
            assert by_offset[seek_table][0].type == oni_file.SEEK_TABLE
        if r.type == oni_file.SEEK_TABLE:
            table = data[r.offset + r.fields_size: r.end]
            entries = [oni_file.SEEK_ENTRY.unpack_from(table, i * 20) for i in range(1, len(table) // 20)]
            assert len(entries) == oni_file.inspect(path).streams[1].frames
            for ts, _, pos in entries:
                target, tfields = by_offset[pos]
                assert target.type == oni_file.NEW_DATA
                assert struct.unpack_from("<Q", tfields, 28)[0] == ts
    # everything else is byte-identical: payloads of the data records did not change
    raw_payloads = [raw.read_bytes()[r.offset + r.fields_size: r.end] for r, _ in before if r.type == oni_file.NEW_DATA]
    new_payloads = [data[r.offset + r.fields_size: r.end] for r, _ in after if r.type == oni_file.NEW_DATA]
    assert raw_payloads == new_payloads


def test_repair_is_idempotent(recording, tmp_path):
    path, _ = recording
    out = tmp_path / "again.oni"
    assert oni_file.repair(path, out) == []
    assert out.read_bytes() == path.read_bytes()


def test_field_of_view_recorded_in_the_file_gives_openni2s_own_geometry(recording, tmp_path):
    """Our intrinsics reproduce OpenNI2's depth-to-world conversion for a stream with a known FOV."""
    src, _ = recording
    dst = tmp_path / "fov.oni"
    hfov, vfov = math.radians(57.0), math.radians(43.0)
    oni_file.insert_properties(src, dst, {1: [oni_file.field_of_view_property(hfov, vfov)]})
    library.call(_check_fov, dst, hfov, vfov)


def _check_fov(path, hfov, vfov) -> None:
    sensor = Sensor(parse_uri(str(path)))
    sensor.open()
    try:
        assert not sensor.fov_assumed
        k = sensor.intrinsics["depth"]
        assert (k.fx, k.fy) == pytest.approx((320 / (2 * math.tan(hfov / 2)), 240 / (2 * math.tan(vfov / 2))), rel=1e-6)
        ni = library.openni2()
        stream = sensor.streams["depth"]
        for u, v, z in [(0, 0, 1000), (319, 239, 2500), (100, 200, 800), (160, 120, 1500)]:
            wx, wy, wz = ni.convert_depth_to_world(stream, u, v, z)
            # OpenNI2 world x grows to the image's right; the canonical x is its negation here
            assert (u - k.cx) * z / k.fx == pytest.approx(wx, abs=0.5)
            assert -(v - k.cy) * z / k.fy == pytest.approx(wy, abs=0.5)
            assert wz == pytest.approx(z)
    finally:
        sensor.close()


def test_nominal_fov_gives_the_published_kinect_focal_length():
    k = intrinsics_from_fov(640, 480, *__import__("nodes.sensor.device", fromlist=["x"]).NOMINAL_FOV)
    assert k.fx == pytest.approx(575.8, abs=0.1) and k.fy == pytest.approx(575.8, abs=0.1)
    assert (k.cx, k.cy) == (320, 240)


@pytest.mark.parametrize("damage, expected", [
    (lambda b: b"XXXX" + b[4:], "not an OpenNI recording"),
    (lambda b: b[:3000], "corrupt or truncated"),
    (lambda b: b[:800] + b"garbage!" * 8 + b[864:], "corrupt"),
    (lambda b: b"", "not an OpenNI recording"),
])
def test_corrupt_files_are_named_with_the_problem(recording, tmp_path, damage, expected):
    path, _ = recording
    bad = tmp_path / "bad.oni"
    bad.write_bytes(damage(path.read_bytes()))
    with pytest.raises(UserError) as e:
        oni_file.inspect(bad)
    assert str(bad) in str(e.value) and expected in str(e.value)
