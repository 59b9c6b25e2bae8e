"""The runtime with real processes and real sockets: launch, order, latching, echo, respawn,
Ctrl-C, required nodes, garbage on the wire."""

from __future__ import annotations

import os
import signal
import textwrap
import time

import numpy as np
import zmq

import messages as msg
from nodes.runtime.discovery import Directory, NodeRecord
from nodes.runtime.testing import TopicProbe, spawn, wait_until


def write_launch(tmp_path, body: str, name="graph.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


def node_pid(name: str) -> int | None:
    recs = [r for r in Directory().records() if r.name == name]
    return recs[0].pid if recs else None


def pid_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    # a zombie still answers kill(0); it is gone for our purposes
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] == "Z"


THREE_NODES = """
    nodes:
      - {name: talker, node: "tests.runtime.example_nodes:Talker", params: {rate: 100.0}}
      - {name: relay, node: "tests.runtime.example_nodes:Relay", params: {input: /skeleton, output: /skeleton/relayed}, respawn: true, respawn_delay: 0.2}
      - {name: listener, node: "tests.runtime.example_nodes:Listener", params: {topic: /skeleton/relayed, every: 50}}
"""


def test_three_node_graph_delivers_in_order_and_late_subscribers_attach(tmp_path):
    launch = write_launch(tmp_path, THREE_NODES)
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        proc.wait_for_output("[listener] received seq=", timeout=30)
        with TopicProbe("/skeleton/relayed", msg.Skeleton) as probe:
            got = probe.wait_for(60, timeout=10)
        seqs = [m.seq for m in got]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        assert probe.stats.missed == 0
        # the relayed messages keep the talker's source stamp: latency is measurable end to end
        assert all(0 <= m.pub_time - m.stamp < 1.0 for m in got)


def test_late_subscriber_receives_latched_message_once(tmp_path):
    launch = write_launch(tmp_path, """
        nodes:
          - {name: talker, node: "tests.runtime.example_nodes:Talker", params: {topic: /latched, rate: 0.2, latched: true}}
    """, "latched.yaml")
    with spawn(["depthpuppet", "launch", str(launch)]):
        wait_until(lambda: node_pid("talker"), 30, message="talker up")
        with TopicProbe("/latched", msg.Skeleton) as first:  # the first one comes 5 s after start
            first.wait_for(1, timeout=15)
        # joins long after the message was published, and before the next one (5 s period)
        with TopicProbe("/latched", msg.Skeleton) as late:
            got = late.wait_for(1, timeout=3)
            assert got[0].seq == 1
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline:
                time.sleep(0.05)
            assert len(late.received) == 1  # once, not repeated


def test_topic_echo_attaches_to_a_running_graph(tmp_path):
    launch = write_launch(tmp_path, THREE_NODES)
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        proc.wait_for_output("[listener] received", timeout=30)
        with spawn(["depthpuppet", "topic", "echo", "/skeleton/relayed", "-n", "3"]) as echo:
            assert echo.wait(timeout=30) == 0, echo.output
        assert echo.output.count("--- Skeleton seq=") == 3, echo.output
        assert "positions: float32[15, 3]" in echo.output
        # the graph did not notice: the listener keeps counting without misses
        n = proc.output.count("[listener] received")
        wait_until(lambda: proc.output.count("[listener] received") > n, 15, message="listener continues")
        last = [line for line in proc.output.splitlines() if "[listener] received" in line][-1]
        assert "missed=0" in last, proc.output


def test_sigkilled_node_is_respawned_and_the_graph_continues(tmp_path):
    launch = write_launch(tmp_path, THREE_NODES)
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        proc.wait_for_output("[listener] received", timeout=30)
        old = wait_until(lambda: node_pid("relay"), 10, message="relay registered")
        os.kill(old, signal.SIGKILL)
        proc.wait_for_output("respawning 'relay'", timeout=10)
        new = wait_until(lambda: (p := node_pid("relay")) and p != old and p, 15, message="relay respawned")
        assert new != old
        with TopicProbe("/skeleton/relayed", msg.Skeleton) as probe:
            got = probe.wait_for(20, timeout=10)
        assert all(m.publisher == got[0].publisher for m in got)  # all from the respawned relay


def test_ctrl_c_stops_every_process_within_two_seconds(tmp_path):
    launch = write_launch(tmp_path, THREE_NODES)
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        proc.wait_for_output("[listener] received", timeout=30)
        pids = [wait_until(lambda n=n: node_pid(n), 10, message=n) for n in ("talker", "relay", "listener")]
        t0 = time.monotonic()
        proc.popen.send_signal(signal.SIGINT)
        code = proc.wait(timeout=5)
        elapsed = time.monotonic() - t0
    assert code == 0
    assert elapsed < 2.0, f"launch took {elapsed:.2f} s to stop"
    assert all(pid_gone(p) for p in pids)
    assert Directory().records() == []


def test_failing_required_node_ends_the_launch_non_zero(tmp_path):
    launch = write_launch(tmp_path, """
        nodes:
          - {name: talker, node: "tests.runtime.example_nodes:Talker", params: {rate: 100.0}}
          - {name: relay, node: "tests.runtime.example_nodes:Relay", params: {fail_after: 5}, required: true}
    """)
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        code = proc.wait(timeout=30)
    assert code != 0
    assert "required node 'relay' failed" in proc.output


def test_garbage_on_a_subscribed_endpoint_is_counted_and_the_node_keeps_running(tmp_path):
    launch = write_launch(tmp_path, THREE_NODES)
    ctx = zmq.Context.instance()
    rogue = ctx.socket(zmq.XPUB)
    endpoint = f"ipc://{tmp_path}/rogue.sock"
    rogue.bind(endpoint)
    directory = Directory()
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        proc.wait_for_output("[listener] received", timeout=30)
        # announce a publisher of /skeleton, as any (buggy) node would
        directory.write(NodeRecord(name="rogue", pid=os.getpid(), instance="0", node_type="rogue",
                                   endpoints={"reliable": endpoint, "latest": endpoint},
                                   publishes={"/skeleton": {"type": "Skeleton", "latched": False}}))
        rogue.setsockopt(zmq.RCVTIMEO, 10000)
        assert rogue.recv()[0] == 1  # the relay subscribed to us
        rng = np.random.default_rng(1)
        garbage = [[b"/skeleton\0", rng.bytes(int(n))] for n in rng.integers(0, 200, 50)]
        garbage += [[b"/skeleton\0", b"DPUP" + rng.bytes(60), b"x"] for _ in range(50)]
        for frames in garbage:
            rogue.send_multipart(frames)

        def relay_rejects():
            diags = [m for m in diag.received if m.node == "relay"]
            return diags and diags[-1].stats["subscribed"]["/skeleton"].get("rejected", 0) >= 100 and diags[-1]

        with TopicProbe("/diagnostics", msg.Diagnostics) as diag:
            last = wait_until(relay_rejects, 15, message="relay counted 100 rejects")
        assert last.stats["subscribed"]["/skeleton"]["count"] > 0
        with TopicProbe("/skeleton/relayed", msg.Skeleton) as probe:
            probe.wait_for(10, timeout=10)  # still relaying the real talker
        assert node_pid("relay") is not None
    directory.remove("rogue", os.getpid(), "0")
    rogue.close(0)


def test_topic_list_info_and_node_list_describe_the_graph(tmp_path):
    launch = write_launch(tmp_path, THREE_NODES)
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        proc.wait_for_output("[listener] received", timeout=30)
        with spawn(["depthpuppet", "topic", "list", "-v"]) as tl:
            tl.wait()
        assert "/skeleton/relayed  [Skeleton]  publishers: relay  subscribers: listener" in tl.output
        with spawn(["depthpuppet", "topic", "info", "/skeleton"]) as ti:
            ti.wait()
        assert "publishers (1): talker" in ti.output and "positions: float32[N×3]" in ti.output
        with spawn(["depthpuppet", "node", "list"]) as nl:
            nl.wait()
        assert set(nl.output.split()) >= {"talker", "relay", "listener"}
        with spawn(["depthpuppet", "topic", "hz", "/skeleton"]) as hz:
            hz.wait_for_output("average rate", timeout=15)
        rate = float(hz.output.split("average rate: ")[1].split()[0])
        assert 80 < rate < 120  # talker at 100 Hz


def test_repeated_signals_still_stop_a_node_and_the_launcher(tmp_path):
    """A second signal used to arrive while the first was being handled inside Event.set() and
    deadlock the process (a node left behind for good)."""
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker", "-p", "rate=100"]) as node:
        wait_until(lambda: node_pid("talker"), 30, message="talker up")
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGINT, signal.SIGTERM):
            node.popen.send_signal(sig)
        assert node.wait(timeout=5) == 0
    launch = write_launch(tmp_path, THREE_NODES)
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        proc.wait_for_output("[listener] received", timeout=30)
        pids = [wait_until(lambda n=n: node_pid(n), 10, message=n) for n in ("talker", "relay", "listener")]
        for sig in (signal.SIGINT, signal.SIGINT, signal.SIGTERM):
            proc.popen.send_signal(sig)
        assert proc.wait(timeout=5) == 0
    assert all(pid_gone(p) for p in pids)
