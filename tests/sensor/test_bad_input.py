"""Bad input: one clear line naming the problem, exit status 2, no traceback — from real processes."""

from __future__ import annotations

import os
import re

import pytest

from nodes.runtime.testing import spawn


def _fails_cleanly(args: list[str], expected: str, env: dict | None = None) -> str:
    with spawn(["depthpuppet", *args], env={"NITE2_REDIST64": "", **(env or {})}) as p:
        code = p.wait(30)
    # the node's own INFO/WARNING log lines (e.g. "NiTE2 not found", assumed field of view) aside
    lines = [l for l in p.output.splitlines() if l.strip() and not re.match(r"^\[\S+\] (INFO|WARNING) ", l)]
    assert code == 2, p.output
    assert "Traceback" not in p.output, p.output
    assert len(lines) == 1 and lines[0].startswith("depthpuppet: "), p.output
    assert expected in lines[0], p.output
    return lines[0]


@pytest.fixture
def bad_files(tmp_path, raw_recording, recording):
    good = recording[0].read_bytes()
    (tmp_path / "text.oni").write_text("hello, I am not a recording\n")
    (tmp_path / "truncated.oni").write_bytes(good[: len(good) // 3])
    (tmp_path / "folder.oni").mkdir()
    return {"text": tmp_path / "text.oni", "truncated": tmp_path / "truncated.oni",
            "folder": tmp_path / "folder.oni", "raw": raw_recording[0], "missing": tmp_path / "nope.oni"}


@pytest.mark.parametrize("case, expected", [
    ("missing", "recording not found"),
    ("folder", "cannot read"),
    ("text", "not an OpenNI recording"),
    ("truncated", "corrupt or truncated .oni file"),
    ("raw", "lacks the 'xnCropping' property"),
])
def test_bad_recording(bad_files, case, expected):
    line = _fails_cleanly(["run", "sensor_openni2", "-p", f"uri={bad_files[case]}"], expected)
    assert str(bad_files[case].name) in line


def test_unknown_uri():
    line = _fails_cleanly(["run", "sensor_openni2", "-p", "uri=1d27/0609@9/9"], "no such OpenNI2 device")
    assert "1d27/0609@9/9" in line and "uri=dummy" in line


def test_no_device_connected():
    _fails_cleanly(["run", "sensor_openni2"], "no OpenNI2 device found")


@pytest.mark.parametrize("param, expected", [
    ("mode=VGA", "parameter 'mode'"),
    ("mode=1024x768@30", "has no depth mode 1024x768@30; it has 320x240@30"),
    ("fov=[58]", "parameter 'fov'"),
    ("skeleton=nite", "NiTE2 not found"),
])
def test_bad_parameters(param, expected):
    _fails_cleanly(["run", "sensor_openni2", "-p", "uri=dummy", "-p", param], expected)


def test_convert_of_a_bad_file(bad_files, tmp_path):
    _fails_cleanly(["oni", "convert", str(bad_files["truncated"]), "-o", str(tmp_path / "x.mcap")], "corrupt")
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files regardless of permissions")
def test_unreadable_file(recording, tmp_path):
    f = tmp_path / "locked.oni"
    f.write_bytes(recording[0].read_bytes())
    f.chmod(0)
    _fails_cleanly(["run", "sensor_openni2", "-p", f"uri={f}"], "cannot read")
