"""Queue policies (a slow subscriber stalls nobody), and network exposure (loopback by default,
tcp with CURVE on purpose, peers across "hosts")."""

from __future__ import annotations

import time

import numpy as np
import pytest

import messages as msg
from nodes.runtime import Node, UserError
from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn, spin_node, wait_until
from nodes.runtime.transport import write_curve_keys


class SlowViewer(Node):
    """Takes 50 ms per message, like a renderer on a slow machine."""

    def __init__(self, queue):
        super().__init__(name=f"slow_{queue}")
        self.queue = queue
        self.ages: list[float] = []

    def setup(self):
        self.sub = self.subscribe("/skeleton", msg.Skeleton, self.on, queue=self.queue)

    def on(self, m):
        self.ages.append(time.time() - m.pub_time)
        time.sleep(0.05)


def test_slow_latest_subscriber_sees_fresh_messages_and_stalls_nobody():
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker", "-p", "rate=200"]):
        with TopicProbe("/skeleton", msg.Skeleton, queue=1000) as fast, spin_node(SlowViewer("latest")) as slow:
            wait_until(lambda: len(slow.ages) >= 5, 30, message="slow viewer started")
            fast_before, slow_before = len(fast.received), len(slow.ages)
            wait_until(lambda: len(slow.ages) >= slow_before + 30, 30, message="slow viewer got 30 more")
            fast_during = len(fast.received) - fast_before
            slow_during = len(slow.ages) - slow_before
            # the fast subscriber kept receiving everything while the slow one lagged
            assert fast.stats.missed == 0
            assert fast_during > 3 * slow_during
            # the slow one skips what it cannot draw, and what it draws is fresh, not a backlog
            assert slow.sub.stats.skipped + slow.sub.stats.missed > 2 * slow_during
            assert np.median(slow.ages[slow_before:]) < 0.06, slow.ages


class SlowRecorder(Node):
    def __init__(self):
        super().__init__(name="slow_recorder")
        self.seqs: list[int] = []

    def setup(self):
        self.sub = self.subscribe("/mesh", msg.MeshVertices, self.on, queue=5)

    def on(self, m):
        self.seqs.append(m.seq)
        time.sleep(0.02)


def test_slow_queued_subscriber_loses_messages_without_stalling_the_publisher(monkeypatch):
    monkeypatch.setenv("DEPTHPUPPET_SNDHWM", "10")
    mesh = msg.MeshVertices(vertices=np.zeros((13380, 3), np.float32))
    with TopicPublisher("/mesh", msg.MeshVertices) as pub, spin_node(SlowRecorder()) as slow:
        pub.wait_for_subscribers(1)
        burst_time = []

        def burst():
            t0 = time.perf_counter()
            for _ in range(300):
                pub.node.pub.publish(msg.MeshVertices(vertices=mesh.vertices))
            burst_time.append(time.perf_counter() - t0)

        pub.node.call_soon_threadsafe(burst)
        wait_until(lambda: burst_time, 10, message="burst published")
        # once the queue has drained, one more message arrives and reveals every gap before it
        counts = []
        wait_until(lambda: counts.append(len(slow.seqs)) or (len(counts) > 20 and counts[-1] == counts[-20]),
                   30, interval=0.05, message="subscriber drained its queue")
        pub.publish(msg.MeshVertices(vertices=mesh.vertices))
        wait_until(lambda: slow.seqs and slow.seqs[-1] == 301, 10, message="message 301 arrived")
        # 300 meshes (48 MB) went out in far less time than the subscriber needs for them (6 s)
        assert burst_time[0] < 2.0
        assert len(slow.seqs) < 150
        assert slow.seqs[0] == 1 and slow.seqs == sorted(slow.seqs)
        assert slow.sub.stats.missed == 301 - len(slow.seqs)  # every gap is counted


def test_tcp_with_curve_keys_carries_messages_and_outsiders_get_nothing(tmp_path, monkeypatch):
    keys, other = tmp_path / "graph.key", tmp_path / "other.key"
    write_curve_keys(str(keys))
    write_curve_keys(str(other))
    env = {"DEPTHPUPPET_TRANSPORT": "tcp", "DEPTHPUPPET_CURVE_KEYS": str(keys)}
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker", "-p", "rate=100"], env=env):
        monkeypatch.setenv("DEPTHPUPPET_CURVE_KEYS", str(keys))
        with TopicProbe("/skeleton", msg.Skeleton) as probe:
            probe.wait_for(10, timeout=20)
            assert all(ep.startswith("tcp://127.0.0.1:") for ep in probe.node.sub.endpoints)
        monkeypatch.setenv("DEPTHPUPPET_CURVE_KEYS", str(other))  # the wrong server key
        with TopicProbe("/skeleton", msg.Skeleton) as outsider:
            wait_until(outsider.connected, 10, message="outsider connected")
            time.sleep(1.0)  # long enough for 100 messages; none may arrive
            assert outsider.received == []


def test_binding_beyond_loopback_needs_keys(monkeypatch):
    monkeypatch.setenv("DEPTHPUPPET_TRANSPORT", "tcp")
    monkeypatch.setenv("DEPTHPUPPET_BIND", "0.0.0.0")
    monkeypatch.delenv("DEPTHPUPPET_CURVE_KEYS", raising=False)
    with pytest.raises(UserError, match="binding beyond loopback needs CURVE keys"):
        Node(name="exposed")


def test_default_endpoints_are_private_ipc_files(isolated_graph):
    node = Node(name="quiet")
    try:
        assert all(ep.startswith(f"ipc://{isolated_graph}/ep/") for ep in node._endpoints.values())
        assert (isolated_graph / "ep").stat().st_mode & 0o077 == 0  # other users cannot connect
    finally:
        node._close()


def test_peers_connect_a_subscriber_to_another_graph(tmp_path, monkeypatch):
    """Two graph directories stand for two hosts: the subscriber finds the publisher only
    through DEPTHPUPPET_PEERS, as it would across a network."""
    host_a = tmp_path / "host_a"
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker", "-p", "rate=100"],
               env={"DEPTHPUPPET_GRAPH_DIR": str(host_a), "DEPTHPUPPET_TRANSPORT": "tcp"}):
        from nodes.runtime.discovery import Directory
        rec = wait_until(lambda: Directory(host_a).records(), 20, message="talker registered")[0]
        monkeypatch.setenv("DEPTHPUPPET_PEERS", rec.endpoints["reliable"])
        with TopicProbe("/skeleton", msg.Skeleton) as probe:  # in this test's own graph directory
            probe.wait_for(5, timeout=20)


def test_oversized_messages_are_refused_and_the_subscriber_carries_on(monkeypatch):
    monkeypatch.setenv("DEPTHPUPPET_MAX_MESSAGE_BYTES", "100000")
    big = msg.MeshVertices(vertices=np.zeros((13380, 3), np.float32))   # 160 kB array frame
    small = msg.MeshVertices(vertices=np.zeros((100, 3), np.float32))
    with TopicPublisher("/mesh", msg.MeshVertices) as pub, TopicProbe("/mesh", msg.MeshVertices) as probe:
        pub.wait_for_subscribers(1)
        pub.publish(big)
        # ZeroMQ drops the connection that carried the oversized message and reconnects
        wait_until(lambda: (pub.publish(small), len(probe.received) >= 3)[1], 20, interval=0.2,
                   message="small messages arrive after the big one")
        assert all(m.vertices.shape == (100, 3) for m in probe.received)
