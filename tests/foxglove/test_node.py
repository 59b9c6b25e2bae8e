"""The foxglove node's user mistakes: one line naming the parameter, non-zero exit, no traceback."""

from __future__ import annotations

import socket

import pytest

from nodes.runtime.testing import spawn

pytestmark = pytest.mark.slow


def _fails(args: list[str], expected: str) -> None:
    with spawn(["depthpuppet", "run", "foxglove", *args]) as p:
        code = p.wait(timeout=60)
    assert code != 0, p.output
    assert expected in p.output and "Traceback" not in p.output, p.output


def test_port_in_use_is_one_clear_line():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        _fails(["-p", f"port={s.getsockname()[1]}"], "cannot listen on 127.0.0.1:")


def test_bad_camera_position_names_the_parameter():
    _fails(["-p", "camera_position=[1, 2]", "-p", "port=0"], "parameter 'camera_position': expected [x, y, z]")
