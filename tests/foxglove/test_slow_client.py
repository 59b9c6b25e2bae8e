"""A Foxglove client that stops reading does not stall anything: the foxglove node keeps taking the
graph's frames at their rate, another client keeps getting them, the node's memory stays bounded
(the SDK keeps ``backlog`` messages per client and drops the oldest), and once the slow client reads
again it gets the newest frames, not a queue of stale ones."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pytest

import messages as msg
from nodes.runtime.testing import Spawned, TopicProbe, TopicPublisher, spawn, wait_until

pytestmark = pytest.mark.slow

V, F = 13_380, 26_000          # the MakeHuman body's size: ~0.7 MB a SceneUpdate
RATE = 30.0
STALL_S = 10.0


def test_a_client_that_stops_reading_stalls_nothing(ws_client, ws_client_env, tmp_path):
    rng = np.random.default_rng(0)
    topology = msg.MeshTopology(rig="body", faces=rng.integers(0, V, (F, 3)).astype(np.int32),
                                rest_vertices=rng.normal(size=(V, 3)).astype(np.float32))
    env = {"NODE_PATH": ws_client_env["NODE_PATH"]}
    with TopicPublisher("/mesh/topology", msg.MeshTopology, latched=True) as topo_pub, \
            TopicPublisher("/mesh", msg.MeshVertices) as mesh_pub, \
            TopicProbe("/diagnostics", msg.Diagnostics) as diagnostics, \
            spawn(["depthpuppet", "run", "foxglove", "-p", "port=0", "-p", "backlog=16",
                   "-p", "skeletons=[]", "-p", "diagnostics=false"]) as node:
        topo_pub.publish(topology)
        text = node.wait_for_output("Foxglove WebSocket server on ws://", timeout=30)
        url = "ws://" + text.split("Foxglove WebSocket server on ws://")[1].split()[0]
        mesh_pub.wait_for_subscribers(1)
        published: list[float] = []
        stop = threading.Event()

        def publish() -> None:
            frame = rng.normal(size=(V, 3)).astype(np.float32)
            next_t = time.monotonic()
            while not stop.is_set():
                now = time.time()
                mesh_pub.publish(msg.MeshVertices(vertices=frame, stamp=now))
                published.append(now)
                next_t += 1.0 / RATE
                time.sleep(max(0.0, next_t - time.monotonic()))

        publisher = threading.Thread(target=publish, daemon=True)
        publisher.start()
        slow = Spawned([*ws_client, url, str(tmp_path / "slow"), "/mesh", "--keep", "0", "--stall-after", "5"], env=env)
        healthy = Spawned([*ws_client, url, str(tmp_path / "healthy"), "/mesh", "--keep", "0"], env=env)
        try:
            slow.wait_for_output('"event":"stalled"', timeout=30)
            stalled_at = time.time()
            n_healthy0 = healthy.output.count('"event":"message"')
            time.sleep(STALL_S)   # the stall itself is what is measured: 10 s of frames not read
            stall_end = time.time()
            n_healthy1 = healthy.output.count('"event":"message"')
            during = sum(stalled_at <= t < stall_end for t in published)
            os.kill(slow.popen.pid, signal.SIGUSR1)
            slow.wait_for_output('"event":"resumed"', timeout=10)
            resumed_at = time.time()
            # once it reads again, the slow client is soon given frames logged after it resumed
            wait_until(lambda: any(e["logTime"] * 1e-9 > resumed_at for e in _messages(slow)), timeout=10,
                       message="a frame logged after the slow client resumed")
        finally:
            stop.set()
            publisher.join(5)
            slow.kill()
            healthy.kill()
        reports = [d for d in diagnostics.received if d.node == "foxglove"]
    assert during >= 0.8 * RATE * STALL_S, f"the test's own publisher fell behind: {during} frames"
    # the other client was served throughout the stall
    assert n_healthy1 - n_healthy0 >= 0.8 * during, (n_healthy1 - n_healthy0, during)
    # the node never stopped taking frames from the graph: its /mesh subscription kept the rate
    during_reports = [d for d in reports if stalled_at + 2 <= d.stamp <= stall_end]
    assert during_reports, "no diagnostics from the foxglove node during the stall"
    rates = [d.stats["subscribed"]["/mesh"]["rate_hz"] for d in during_reports]
    assert min(rates) >= 0.8 * RATE, rates
    # memory stays bounded: 10 s of unread frames would be 300 x 0.7 MB = 210 MB if queued
    rss_before = max(d.stats["rss_mb"] for d in reports if d.stamp <= stalled_at + 1)
    rss_after = max(d.stats["rss_mb"] for d in reports)
    assert rss_after - rss_before < 80, (rss_before, rss_after)
    # the slow client lost the frames it could not read (it was not sent a 10 s queue)
    got_slow = len(_messages(slow))
    assert got_slow < 0.5 * len(published), (got_slow, len(published))
    print(f"\npublished {len(published)}, during the stall {during}; healthy client got {n_healthy1 - n_healthy0}"
          f" during it; slow client got {got_slow} in all; node /mesh rate during the stall {min(rates)}-{max(rates)} Hz;"
          f" node max RSS {rss_before:.0f} -> {rss_after:.0f} MB")


def _messages(client: Spawned) -> list[dict]:
    """The client's message events, with logTime (ns, printed as a string) as an int."""
    events = [json.loads(line) for line in list(client.lines) if line.startswith("{")]
    return [{**e, "logTime": int(e["logTime"])} for e in events if e.get("event") == "message"]
