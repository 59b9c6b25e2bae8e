"""The MCAP layer: round trip, a plain `mcap` reader with no depthpuppet code, damaged files."""

from __future__ import annotations

import json
import struct
import subprocess
import sys

import numpy as np
import pytest

import messages as msg
from nodes.bag.bagfile import BagReader, BagWriter
from nodes.bag.info import bag_info
from nodes.errors import UserError


def skeleton(i: int) -> msg.Skeleton:
    rng = np.random.default_rng(i)
    return msg.Skeleton(positions=rng.standard_normal((15, 3)), confidence=rng.random(15), user_id=i % 3,
                        stamp=1000.0 + i / 30)


def write_bag(path, n=200, chunk_size=4096, mesh=True):
    with BagWriter(path, chunk_size=chunk_size) as bag:
        for i in range(n):
            bag.add("/skeleton", skeleton(i), log_time=2000.0 + i / 30)
        if mesh:
            bag.add("/mesh/topology", msg.MeshTopology(rig="r", faces=np.arange(9).reshape(3, 3),
                                                        rest_vertices=np.eye(3), stamp=5.0), log_time=3000.0,
                    latched=True)
    return path


def test_round_trip_keeps_payload_order_and_times(tmp_path):
    path = write_bag(tmp_path / "a.mcap")
    got = list(BagReader(path).messages())
    assert [m.topic for m in got] == ["/skeleton"] * 200 + ["/mesh/topology"]
    for i, m in enumerate(got[:200]):
        s, want = m.decode(), skeleton(i)
        np.testing.assert_array_equal(s.positions, want.positions)
        np.testing.assert_array_equal(s.confidence, want.confidence)
        assert s.user_id == want.user_id and s.stamp == want.stamp and s.seq == i + 1
        assert abs(m.log_time - (2000.0 + i / 30)) < 1e-6
    assert got[-1].latched and not got[0].latched
    info = bag_info(path)
    assert info.closed and info.topics["/skeleton"].count == 200 and info.gaps == 0
    assert abs(info.topics["/skeleton"].rate_hz - 30.0) < 1e-3


def test_info_counts_gaps_from_sequence_numbers(tmp_path):
    path = tmp_path / "g.mcap"
    with BagWriter(path) as bag:
        for seq in (1, 2, 3, 7, 8, 10):   # 4, 5, 6 and 9 never arrived
            frames = msg.encode("/skeleton", skeleton(seq), seq, 1.0, publisher=42)[1:]
            bag.add_frames("/skeleton", frames, log_time=seq / 30)
    assert bag_info(path).topics["/skeleton"].gaps == 4


PLAIN_READER = r'''
import json, struct, sys
import numpy as np
from mcap.reader import make_reader
out = []
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        doc = json.loads(schema.data)
        data = message.data
        (n,) = struct.unpack_from("<I", data, 0)
        lengths = struct.unpack_from(f"<{n}I", data, 4)
        frames, pos = [], 4 + 4 * n
        for length in lengths:
            frames.append(data[pos:pos + length]); pos += length
        header = frames[0]
        (json_len,) = struct.unpack_from("<I", header, 40)
        meta = json.loads(header[44:44 + json_len])
        stamp = struct.unpack_from("<d", header, 16)[0]
        declared = {a["name"]: a for a in doc["arrays"]}
        arrays = {}
        for (name, dtype, shape), frame in zip(meta["arrays"], frames[1:]):
            assert declared[name]["dtype"] == dtype
            arrays[name] = np.frombuffer(frame, dtype=np.dtype(dtype).newbyteorder("<")).reshape(shape).tolist()
        out.append({"topic": channel.topic, "type": doc["name"], "stamp": stamp, "fields": meta["fields"],
                    "arrays": arrays})
print(json.dumps(out))
'''


def test_plain_mcap_reader_without_depthpuppet_finds_the_fields(tmp_path):
    path = write_bag(tmp_path / "p.mcap", n=5)
    # a separate interpreter that imports only mcap, numpy and the standard library
    code = "import sys; sys.modules['messages'] = None; sys.modules['nodes'] = None\n" + PLAIN_READER
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert [g["topic"] for g in got] == ["/skeleton"] * 5 + ["/mesh/topology"]
    for i, g in enumerate(got[:5]):
        want = skeleton(i)
        assert g["type"] == "Skeleton" and g["stamp"] == want.stamp and g["fields"]["user_id"] == want.user_id
        np.testing.assert_array_equal(np.array(g["arrays"]["positions"], np.float32), want.positions)
    assert got[-1]["fields"]["rig"] == "r" and got[-1]["arrays"]["faces"] == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]


def test_file_without_footer_reads_as_not_closed(tmp_path):
    path = tmp_path / "open.mcap"
    bag = BagWriter(path, chunk_size=2048)
    for i in range(100):
        bag.add("/skeleton", skeleton(i))
    bag.flush()   # what a crash leaves: complete chunks, no summary, no footer
    n = len(list(BagReader(path).messages()))
    info = bag_info(path)
    assert n == 100 and not info.closed and info.truncated_at is None
    bag.close()


def cli(*args):
    return subprocess.run([sys.executable, "-m", "nodes.cli", *args], capture_output=True, text=True, timeout=60)


def assert_one_line_error(result, path, position_word="byte"):
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert str(path) in lines[0] and position_word in lines[0], lines[0]
    return lines[0]


def test_bad_bags_give_one_line_naming_file_and_position(tmp_path):
    good = write_bag(tmp_path / "good.mcap", n=300, chunk_size=2048)
    data = good.read_bytes()

    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert "empty" in assert_one_line_error(cli("bag", "info", str(empty)), empty)

    text = tmp_path / "text.mcap"
    text.write_text("hello, I am not a bag\n")
    assert "not an MCAP" in assert_one_line_error(cli("bag", "info", str(text)), text)

    # cut inside a chunk, after the first few chunks
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(data[: len(data) // 2 + 7])
    line = assert_one_line_error(cli("bag", "info", str(truncated)), truncated)
    assert "truncated" in line or "ends inside" in line
    # ... and the part before the cut is still usable on request
    ok = cli("bag", "info", "--allow-truncated", str(truncated))
    assert ok.returncode == 0 and "truncated at byte" in ok.stdout

    # flip bytes inside the payload of the second chunk: the chunk CRC catches it
    corrupted = tmp_path / "corrupted.mcap"
    bad = bytearray(data)
    second_chunk = [m for m in _record_offsets(data) if m[1] == 0x06][1][0]
    bad[second_chunk + 200: second_chunk + 204] = b"\xde\xad\xbe\xef"
    corrupted.write_bytes(bytes(bad))
    line = assert_one_line_error(cli("bag", "info", str(corrupted)), corrupted)
    assert f"byte {second_chunk}" in line and "CRC" in line

    # garbage where a record header should be
    garbage = tmp_path / "garbage.mcap"
    bad = bytearray(data)
    bad[second_chunk] = 0x55
    garbage.write_bytes(bytes(bad))
    assert f"byte {second_chunk}" in assert_one_line_error(cli("bag", "play", str(garbage)), garbage)


def _record_offsets(data: bytes):
    out, pos = [], 8
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op))
        if op == 0x02:  # footer
            break
        pos += 9 + length
    return out


def test_reader_rejects_foreign_channels(tmp_path):
    from mcap.writer import Writer
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    with pytest.raises(UserError, match="not a depthpuppet channel"):
        list(BagReader(path).messages())
