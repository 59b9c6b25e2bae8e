"""Finding the OpenNI2 runtime on a standard install, and a clear error when it is missing."""

from __future__ import annotations

import sysconfig
from pathlib import Path

import pytest

from nodes.sensor import library
from nodes.runtime.testing import spawn


def test_finds_the_debian_library_without_any_setting(monkeypatch):
    for var in ("OPENNI2_REDIST64", "OPENNI2_REDIST", library.LIBRARY_ENV):
        monkeypatch.delenv(var, raising=False)
    path = library.find_library()
    assert path.name == "libOpenNI2.so.0"  # the versioned name: Debian ships no unversioned one
    assert path.parent == Path("/usr/lib") / sysconfig.get_config_var("MULTIARCH")


def test_the_bindings_default_search_misses_it():
    """Why the loader exists: the bindings look for an unversioned libOpenNI2.so elsewhere."""
    from openni import openni2
    assert openni2._dll_name == "libOpenNI2.so"
    assert not any((Path(d) / "libOpenNI2.so").is_file() for d in openni2._default_dll_directories)


def test_loaded_library_works():
    v = library.call(lambda: library.openni2().get_version())
    assert (v.major, v.minor) == (2, 2)
    assert library.loaded_library().name.startswith("libOpenNI2.so")


def test_missing_library_names_where_it_looked(tmp_path):
    with pytest.raises(library.OpenNIUnavailable) as e:
        library.find_library([tmp_path / "a", tmp_path / "b"])
    text = str(e.value)
    assert str(tmp_path / "a") in text and "libOpenNI2.so.0" in text and "apt install libopenni2-0" in text
    assert "\n" not in text


@pytest.mark.parametrize("setting, expected", [
    ("/nonexistent/libOpenNI2.so.0", "no such file"),
    (__file__, "cannot load the OpenNI2 runtime"),  # a file that is not a shared library
])
def test_library_missing_or_broken_is_one_line_exit_2(setting, expected):
    with spawn(["depthpuppet", "run", "sensor_openni2", "-p", "uri=dummy"],
               env={library.LIBRARY_ENV: setting}) as p:
        code = p.wait(30)
    assert code == 2, p.output
    lines = [l for l in p.output.splitlines() if l.strip() and "NiTE2" not in l]
    assert len(lines) == 1 and lines[0].startswith("depthpuppet: ") and expected in lines[0], p.output
    assert "Traceback" not in p.output


def test_openni2_is_only_called_on_its_thread():
    with pytest.raises(RuntimeError, match="OpenNI2 thread"):
        library.openni2()
    assert library.call(library.on_thread) is True
