"""The viewer node over real sockets, rendering for real (headless): hand-published meshes in,
PNG frames out; the newest frame only; a publisher restarting with another mesh; clean exit."""

from __future__ import annotations

import time

import numpy as np
import pytest
import trimesh
from PIL import Image

import messages as msg
from nodes.runtime import UserError
from nodes.runtime.testing import TopicPublisher, spin_node, wait_until
from nodes.viewer.node import ViewerNode
from tests.viewer.helpers import character_mask, read_index

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def body(repo_root):
    mesh = trimesh.load(repo_root / "rigs" / "makehuman" / "body.obj", process=False)
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32)


def frames_written(folder) -> list[dict]:
    return read_index(folder) if (folder / "frames.jsonl").exists() else []


def test_draws_the_newest_mesh_and_survives_a_restarted_publisher(tmp_path, body):
    vertices, faces = body
    out = tmp_path / "frames"
    with spin_node(ViewerNode, headless="true", output_dir=str(out), width=320, height=240,
                   skeleton=False, rig=False) as viewer:
        with TopicPublisher("/mesh/topology", msg.MeshTopology, latched=True) as topo, \
                TopicPublisher("/mesh", msg.MeshVertices) as mesh:
            topo.publish(msg.MeshTopology(rig="makehuman", faces=faces, rest_vertices=vertices, stamp=time.time()))
            mesh.wait_for_subscribers(1)
            wait_until(lambda: viewer.renderer_ready and viewer.topology is not None, 60, message="viewer ready")
            # a burst far faster than rendering: the viewer must skip to the newest, not queue
            for i in range(40):
                mesh.publish(msg.MeshVertices(vertices=vertices + np.float32(0.005 * i), stamp=time.time()))
            # (ZeroMQ's high-water mark of 1 drops the newest messages of a burst while one waits,
            # so the burst's own last frame may never arrive: the next one, once it is idle, must)
            wait_until(lambda: not viewer.worker.busy, 30, message="idle")
            mesh.publish(msg.MeshVertices(vertices=vertices, stamp=time.time()))
            last_seq = mesh.node.pub.seq
            # the last frame published is drawn, and is the last drawn
            wait_until(lambda: frames_written(out) and frames_written(out)[-1]["seq"] == last_seq, 30,
                       message="newest frame drawn")
            drawn = frames_written(out)
            assert 2 <= len(drawn) < 30  # most of the burst was skipped, not queued
            first_area = character_mask(np.asarray(Image.open(out / drawn[-1]["file"]))).sum()

            # the same vertex count is required: a mesh from another character is dropped, counted
            mesh.publish(msg.MeshVertices(vertices=np.zeros((10, 3), np.float32), stamp=time.time()))
            wait_until(lambda: viewer.counts["wrong_size"] == 1, 10, message="wrong size counted")

        # the skin node restarts with another character (half the size): new publishers, new topology
        small = vertices * np.float32(0.5)
        with TopicPublisher("/mesh/topology", msg.MeshTopology, latched=True) as topo, \
                TopicPublisher("/mesh", msg.MeshVertices) as mesh:
            topo.publish(msg.MeshTopology(rig="small", faces=faces, rest_vertices=small, stamp=time.time()))
            wait_until(lambda: viewer.topology is not None and viewer.topology.rig == "small", 20,
                       message="new topology")
            mesh.wait_for_subscribers(1)
            n = len(frames_written(out))
            mesh.publish(msg.MeshVertices(vertices=small, stamp=time.time()))
            wait_until(lambda: len(frames_written(out)) > n, 20, message="frame of the new character")
            last = frames_written(out)[-1]
            small_area = character_mask(np.asarray(Image.open(out / last["file"]))).sum()
            # half the size at the same camera distance: a quarter of the pixels
            assert 0.15 < small_area / first_area < 0.4, (small_area, first_area)
        process = viewer.worker.process
    # closed cleanly: the render process has finished the GIF and exited
    assert not process.is_alive() and process.exitcode == 0
    assert (out / "viewer.gif").stat().st_size > 0
    receipts = (out / "receipts.csv").read_text().splitlines()
    assert receipts[0] == "stamp,seq,receipt,latency_ms" and len(receipts) - 1 == viewer.received


def test_a_window_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    node = ViewerNode(params={"headless": "false"})
    with pytest.raises(UserError, match="headless.*needs a display"):
        node.setup()


@pytest.fixture
def x_display(monkeypatch):
    """A private X server (Xvfb) for the window mode; skipped where Xvfb is not installed."""
    import os
    import shutil
    import subprocess
    from pathlib import Path

    if not shutil.which("Xvfb") and os.geteuid() == 0 and shutil.which("apt-get"):
        # the window path is what a user with a screen gets: install the X server it is tested on
        subprocess.run(["apt-get", "-o", "DPkg::Lock::Timeout=300", "install", "-y", "-qq", "--no-install-recommends",
                        "xvfb"], env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
    if not shutil.which("Xvfb"):
        pytest.skip("Xvfb not installed and cannot be installed here (apt-get install xvfb)")
    number = 100 + os.getpid() % 400
    server = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_until(lambda: Path(f"/tmp/.X11-unix/X{number}").exists() or server.poll() is not None, 10,
                   message="Xvfb up")
        assert server.poll() is None, "Xvfb exited"
        monkeypatch.setenv("DISPLAY", f":{number}")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(5)


def test_window_mode_draws_on_a_display(x_display, tmp_path, body):
    vertices, faces = body
    out = tmp_path / "window"
    with spin_node(ViewerNode, headless="auto", write_frames="true", output_dir=str(out), width=320, height=240,
                   rig=False, skeleton=False) as viewer:
        with TopicPublisher("/mesh/topology", msg.MeshTopology, latched=True) as topo, \
                TopicPublisher("/mesh", msg.MeshVertices) as mesh:
            topo.publish(msg.MeshTopology(rig="makehuman", faces=faces, rest_vertices=vertices, stamp=time.time()))
            mesh.wait_for_subscribers(1)
            wait_until(lambda: viewer.renderer_ready and viewer.topology is not None, 60, message="window ready")
            mesh.publish(msg.MeshVertices(vertices=vertices, stamp=time.time()))
            wait_until(lambda: frames_written(out), 30, message="a frame from the window")
    record = frames_written(out)[0]
    assert "view" not in record  # the window's camera is the user's: no matrices claimed
    assert character_mask(np.asarray(Image.open(out / record["file"]))).mean() > 0.005


def test_every_n_and_max_frames_then_exit(tmp_path, body):
    vertices, faces = body
    out = tmp_path / "some"
    with spin_node(ViewerNode, headless="true", output_dir=str(out), width=160, height=120, every_n=3,
                   max_frames=2, exit_after=True, gif=False, rig=False, skeleton=False) as viewer:
        with TopicPublisher("/mesh/topology", msg.MeshTopology, latched=True) as topo, \
                TopicPublisher("/mesh", msg.MeshVertices) as mesh:
            topo.publish(msg.MeshTopology(rig="makehuman", faces=faces, rest_vertices=vertices, stamp=time.time()))
            mesh.wait_for_subscribers(1)
            wait_until(lambda: viewer.renderer_ready and viewer.topology is not None, 60, message="viewer ready")
            for k in range(1, 8):
                mesh.publish(msg.MeshVertices(vertices=vertices, stamp=time.time()))
                # once it has drawn messages 1 and 4 it may exit at once (a fast renderer does)
                wait_until(lambda: viewer.received == k or viewer.stopping, 10, message=f"message {k} received")
                if viewer.stopping:
                    break
            wait_until(lambda: viewer.stopping, 30, message="exit after max_frames")
            assert viewer.received >= 4
    assert viewer.exit_code == 0
    assert [r["seq"] for r in read_index(out)] == [1, 4]  # every third message, two of them
    assert not (out / "viewer.gif").exists()


def test_a_dead_renderer_stops_the_node_with_an_error(tmp_path):
    import os
    import signal

    with spin_node(ViewerNode, headless="true", output_dir=str(tmp_path), width=160, height=120) as viewer:
        wait_until(lambda: viewer.renderer_ready, 60, message="renderer ready")
        os.kill(viewer.worker.process.pid, signal.SIGKILL)
        wait_until(lambda: viewer.stopping, 10, message="viewer stops")
        assert viewer.exit_code == 1  # (leaving spin_node asks for a shutdown with status 0)
