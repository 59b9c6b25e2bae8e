"""Fixtures for the OpenNI2 tests: recordings of the real Dummy device made with OpenNI2's own
recorder (once per session), and a NiTE2 install layout for the stand-in."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from nodes.sensor import library, oni_file
from nodes.sensor.device import Sensor, parse_uri


def record_dummy(path: Path, frames: int, color: bool = False) -> list:
    """Record the Dummy device with OpenNI2's Recorder, *without* repairing the file, and return
    the depth images read live while recording (to compare playback against)."""
    return library.call(_record_dummy, path, frames, color)


def _record_dummy(path: Path, frames: int, color: bool) -> list:
    ni = library.openni2()
    sensor = Sensor(parse_uri("dummy"), color=color)
    sensor.open()
    live = []
    try:
        rec = ni.Recorder(str(path).encode())
        for stream in sensor.streams.values():
            rec.attach(stream, False)
        rec.start()
        while len(live) < frames:
            live.extend(f.image for f in sensor.read(1.0) if f.sensor == "depth")
        rec.stop()
        rec.close()
    finally:
        sensor.close()
    return live


@pytest.fixture(scope="session")
def raw_recording(tmp_path_factory):
    """(path, live frames): a Dummy recording exactly as OpenNI2's recorder writes it."""
    path = tmp_path_factory.mktemp("oni") / "dummy_raw.oni"
    live = record_dummy(path, 40)
    return path, live


@pytest.fixture(scope="session")
def recording(raw_recording, tmp_path_factory):
    """(path, live frames): the same recording, repaired so that OpenNI2 can play it."""
    raw, live = raw_recording
    path = tmp_path_factory.mktemp("oni") / "dummy.oni"
    oni_file.repair(raw, path)
    return path, live


@pytest.fixture
def mirrored_recording(recording, tmp_path):
    """The recording declaring mirrored depth (``xnMirror`` = 1, as a mirroring device records)."""
    src, live = recording
    dst = tmp_path / "mirrored.oni"
    node = next(iter(oni_file.inspect(src).streams))
    oni_file.insert_properties(src, dst, {node: [oni_file.int_property("xnMirror", 1)]})
    return dst, live


@pytest.fixture
def nite_install(tmp_path, monkeypatch):
    """A NiTE2 Redist folder layout (library file and data folder) with NITE2_REDIST64 set, and the
    stand-in in place of the openni.nite2 bindings."""
    from nodes.sensor import nite
    from tests.sensor import nite2_standin
    redist = tmp_path / "NiTE-Linux-x64-2.2" / "Redist"
    (redist / "NiTE2").mkdir(parents=True)
    (redist / "libNiTE2.so").write_bytes(b"")
    monkeypatch.setenv("NITE2_REDIST64", str(redist))
    monkeypatch.setattr(nite, "nite2_module", lambda: nite2_standin)
    monkeypatch.setattr(nite2_standin, "SCENE", nite2_standin.Scene())
    monkeypatch.setattr(nite2_standin, "_nite2_initialized", False)
    yield redist
    shutil.rmtree(redist, ignore_errors=True)
