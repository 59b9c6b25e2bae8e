"""``depthpuppet bag export --foxglove``: a take recorded from the running demo graph becomes an MCAP
file whose every message decodes with Foxglove's schema definitions — both the compiled classes of
foxglove-schemas-protobuf and the FileDescriptorSet stored in the file itself (what Foxglove uses)."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from nodes.bag.bagfile import BagReader

from .conftest import REPO, cli
from .test_live import SCHEMAS

pytestmark = pytest.mark.slow


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(cli(*args), cwd=REPO, capture_output=True, text=True, timeout=300)


def class_from_schema(name: str, data: bytes):
    """The message class Foxglove would build from the schema record (a FileDescriptorSet)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


@pytest.fixture(scope="module")
def exported(demo_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "take.foxglove.mcap"
    r = run_cli("bag", "export", "--foxglove", str(demo_run.bag), "-o", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    return out, r.stdout


def test_every_exported_message_decodes_with_foxglove_schemas(exported, demo_run):
    out, _ = exported
    counts: dict[str, int] = {}
    embedded = {}
    with open(out, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.message_encoding == "json":
                assert schema.encoding == "jsonschema"
                assert json.loads(message.data)["node"]
                continue
            assert (schema.encoding, channel.message_encoding) == ("protobuf", "protobuf")
            compiled = SCHEMAS[schema.name]()
            compiled.ParseFromString(message.data)
            if schema.name not in embedded:
                embedded[schema.name] = class_from_schema(schema.name, schema.data)
            from_file = embedded[schema.name]()
            from_file.ParseFromString(message.data)
            assert from_file.SerializeToString(deterministic=True) == compiled.SerializeToString(deterministic=True)
    bag_counts = {t: sum(1 for _ in BagReader(demo_run.bag).messages([t])) for t in ("/mesh", "/skeleton", "/depth")}
    # lossless: every recorded frame of these topics is in the export
    assert counts["/mesh"] == bag_counts["/mesh"] > 50
    assert counts["/skeleton"] == bag_counts["/skeleton"]
    assert counts["/depth"] == counts["/depth/calibration"] == counts["/depth/points"] == bag_counts["/depth"] > 0
    assert {"/rig", "/tf", "/skeleton/filtered"} <= set(counts)   # (logging.yaml does not record /diagnostics)


def test_exported_character_is_the_recorded_mesh_at_its_log_time(exported, demo_run):
    out, _ = exported
    recorded = {round(m.log_time * 1e9): m.decode() for m in BagReader(demo_run.bag).messages(["/mesh"])}
    with open(out, "rb") as f:
        checked = 0
        for _, channel, message in make_reader(f).iter_messages(topics=["/mesh"]):
            entity = SCHEMAS["foxglove.SceneUpdate"].FromString(message.data).entities[0]
            vertices = np.array([(p.x, p.y, p.z) for p in entity.triangles[0].points])
            source = recorded[message.log_time]
            assert np.array_equal(vertices, source.vertices.astype(np.float64))
            checked += 1
            if checked == 20:
                break
    assert checked == 20


def test_bad_input_gets_one_line_and_a_non_zero_exit(tmp_path, exported):
    out, _ = exported
    cases = [
        (("bag", "export", "--foxglove", str(tmp_path / "missing.mcap"), "-o", str(tmp_path / "x.mcap")), "not found"),
        (("bag", "export", "--foxglove", str(REPO / "launch" / "demo_take.mcap"), "-o", str(out)), "exists"),
        (("bag", "export", "--foxglove", str(REPO / "launch" / "demo.yaml"), "-o", str(tmp_path / "y.mcap")),
         "not an MCAP file"),
        # a Foxglove MCAP is not a depthpuppet bag: exporting it again is refused by name
        (("bag", "export", "--foxglove", str(out), "-o", str(tmp_path / "z.mcap")), "not a depthpuppet channel"),
    ]
    for args, expected in cases:
        r = run_cli(*args)
        assert r.returncode != 0
        assert expected in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "x.mcap").exists() and not (tmp_path / "z.mcap").exists()


def test_imported_take_exports_the_skeleton_and_its_frames(tmp_path):
    out = tmp_path / "demo.foxglove.mcap"
    r = run_cli("bag", "export", "--foxglove", "launch/demo_take.mcap", "-o", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    counts = {c.topic: summary.statistics.channel_message_counts[c.id] for c in summary.channels.values()}
    assert counts["/skeleton"] == 249 and counts["/tf"] >= 1
