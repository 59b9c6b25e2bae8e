"""Item 3: the GIF survives Ctrl-C and SIGKILL (written as the frames come), a new run keeps the
old GIF until it has one of its own, PNG frames are bounded on loops; item 10: no BrokenPipe
traceback from the render process and no pile of depthpuppet-xdg-* folders."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nodes.runtime.testing import spawn, wait_until
from nodes.viewer.output import FrameWriter

pytestmark = pytest.mark.timeout(240)


def frame(i: int) -> Image.Image:
    a = np.zeros((60, 100, 3 + i % 2), np.uint8)  # RGB and RGBA, as renderers hand them
    a[:, i % 90:i % 90 + 10] = (255, 200, 40, 255)[:a.shape[2]]
    return Image.fromarray(a)


def gif_frames(path: Path) -> int:
    data = path.read_bytes()
    assert data[:6] == b"GIF89a" and data[-1:] == b";"  # header and trailer: a complete file
    with Image.open(path) as g:
        return g.n_frames


def test_the_gif_on_disk_is_complete_after_every_frame(tmp_path):
    writer = FrameWriter(tmp_path, gif_fps=10.0, gif_width=80)
    kept = 0
    for i in range(30):
        writer.write(frame(i), {"stamp": 100.0 + i / 30})
        kept += i % 3 == 0
        assert gif_frames(tmp_path / "viewer.gif") == kept  # what a kill at this point leaves
    writer.finish()
    with Image.open(tmp_path / "viewer.gif") as g:
        durations = []
        for k in range(g.n_frames):
            g.seek(k)
            durations.append(g.info["duration"])
    assert durations == [100] * 10


def test_a_killed_writer_leaves_a_readable_gif(tmp_path):
    script = textwrap.dedent(f"""
        import numpy as np, os, signal
        from PIL import Image
        from nodes.viewer.output import FrameWriter
        w = FrameWriter({str(tmp_path)!r}, gif_fps=15.0, gif_width=64)
        for i in range(40):
            a = np.zeros((48, 64, 3), np.uint8); a[:, i:i + 8] = 255
            w.write(Image.fromarray(a), {{"stamp": i / 15}})
        os.kill(os.getpid(), signal.SIGKILL)  # no finish(): like the launcher's SIGKILL
    """)
    r = subprocess.run([sys.executable, "-c", script], timeout=60)
    assert r.returncode == -signal.SIGKILL
    assert gif_frames(tmp_path / "viewer.gif") == 40


def test_a_new_run_keeps_the_old_gif_until_it_draws(tmp_path):
    old = FrameWriter(tmp_path, gif_width=64)
    for i in range(5):
        old.write(frame(i), {"stamp": i / 10})
    old.finish()
    before = (tmp_path / "viewer.gif").read_bytes()
    new = FrameWriter(tmp_path, gif_width=64)
    assert (tmp_path / "viewer.gif").read_bytes() == before  # nothing drawn yet: the old one stays
    new.write(frame(50), {"stamp": 0.0})
    assert gif_frames(tmp_path / "viewer.gif") == 1
    new.finish()


def test_png_frames_and_their_index_are_bounded_on_a_loop(tmp_path):
    writer = FrameWriter(tmp_path, gif=False, max_files=10)
    for i in range(95):
        writer.write(frame(i), {"stamp": i / 30})
    writer.finish()
    pngs = sorted(p.name for p in tmp_path.glob("frame_*.png"))
    assert pngs == [f"frame_{i:06d}.png" for i in range(86, 96)]
    index = [json.loads(line) for line in (tmp_path / "frames.jsonl").read_text().splitlines()]
    assert 10 <= len(index) < 20 and index[-1]["file"] == "frame_000095.png"
    assert all((tmp_path / r["file"]).exists() for r in index[-10:])


GRAPH = """
nodes:
  - {name: mesh, node: "tests.bag.helper_nodes:MeshTalker", params: {rate: 30.0, count: 100000, vertices: 2000, subscribers: 0}}
  - name: viewer
    node: viewer
    required: true
    params: {headless: "true", output_dir: "%s", width: 160, height: 120, skeleton: false, rig: false}
"""


def test_ctrl_c_on_a_launch_keeps_the_viewers_gif_and_prints_no_traceback(tmp_path):
    out = tmp_path / "frames"
    path = tmp_path / "l.yaml"
    path.write_text(GRAPH % out)
    with spawn(["depthpuppet", "launch", str(path)]) as launch:
        wait_until(lambda: (out / "viewer.gif").exists() and gif_frames(out / "viewer.gif") >= 3, 150,
                   interval=0.2, message="three GIF frames drawn")
        launch.popen.send_signal(signal.SIGINT)
        launch.wait(timeout=30)
    print(launch.output[-2000:])
    assert gif_frames(out / "viewer.gif") >= 3
    assert "Traceback" not in launch.output and "BrokenPipe" not in launch.output


def test_a_killed_viewer_leaves_its_gif_and_the_render_process_prints_no_traceback(tmp_path):
    out = tmp_path / "frames"
    path = tmp_path / "l.yaml"
    path.write_text(GRAPH % out)
    from nodes.runtime.discovery import Directory
    with spawn(["depthpuppet", "launch", str(path)]) as launch:
        wait_until(lambda: (out / "viewer.gif").exists() and gif_frames(out / "viewer.gif") >= 2, 150,
                   interval=0.2, message="two GIF frames drawn")
        pid = next(r.pid for r in Directory().records() if r.name == "viewer")
        os.kill(pid, signal.SIGKILL)
        launch.wait(timeout=60)
    print(launch.output[-2000:])
    assert gif_frames(out / "viewer.gif") >= 2
    assert "Traceback" not in launch.output and "BrokenPipe" not in launch.output


def test_render_processes_share_one_xdg_folder(tmp_path, monkeypatch):
    from nodes.viewer.scene import prepare_headless_environment
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    tempfile.tempdir = None
    try:
        for _ in range(3):
            monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
            prepare_headless_environment()
        assert sorted(p.name for p in tmp_path.glob("depthpuppet-xdg-*")) == [f"depthpuppet-xdg-{os.getuid()}"]
        assert (tmp_path / f"depthpuppet-xdg-{os.getuid()}").stat().st_mode & 0o777 == 0o700
    finally:
        tempfile.tempdir = None
