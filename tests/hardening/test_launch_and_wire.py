"""Items 4, 5, 9, 10: bounded launch files, an exit status that says when the graph failed,
sequence numbers that cannot poison diagnostics, CLI mistakes with a useful word."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import messages as msg
from nodes.errors import UserError
from nodes.runtime.discovery import Directory
from nodes.runtime.launch import load_launch
from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn, wait_until

pytestmark = pytest.mark.timeout(180)


def cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nodes.cli", *args], capture_output=True, text=True, timeout=timeout)


def one_line_error(r: subprocess.CompletedProcess, code: int = 2) -> str:
    assert r.returncode == code, (r.returncode, r.stdout[-500:], r.stderr[-2000:])
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr[-2000:]
    return r.stderr.strip()


# ----------------------------------------------------------------------------- item 4: bounded loader
TALKER = "{name: a, node: 'tests.runtime.example_nodes:Talker'}"
HOSTILE = {
    "non_utf8": (b"nodes:\n  - " + TALKER.encode() + b"\n# caf\xe9\n", r"l\.yaml:3: not UTF-8 text \(byte \d+: 0xe9\)"),
    "huge_number": (f"nodes:\n  - {{name: a, node: 'tests.runtime.example_nodes:Talker', params: {{count: {'9' * 5000}}}}}\n".encode(),
                    r"l\.yaml:2: .*a number of 5000 digits \(at most 100\)"),
    "deep_brackets": (b"nodes: " + b"[" * 5000 + b"]" * 5000 + b"\n", r"l\.yaml:1: nested more than 64 levels deep"),
    "deep_braces": (b"nodes:\n" + b"".join(b"  " * i + b"- \n" for i in range(200)), r"nested more than 64 levels deep"),
    "alias_bomb": (("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))
        + "nodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker', params: {topic: *i}}\n").encode(),
        r"more than 200000 values once aliases are expanded"),
    "too_big": (b"nodes: []\n" + b"#" * (1 << 20) + b"\n", r"launch file larger than 1 MiB"),
    "a_folder": (None, r"cannot read launch file \(is a directory\)"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_launch_files_are_one_line_errors_and_never_hang(tmp_path, case):
    data, pattern = HOSTILE[case]
    path = tmp_path / "l.yaml"
    if data is None:
        path.mkdir()
    else:
        path.write_bytes(data)
    t0 = time.monotonic()
    for args in (["launch", str(path), "--check"], ["launch", str(path)]):
        err = one_line_error(cli(*args, timeout=30))
        import re
        assert re.search(pattern, err), err
    assert time.monotonic() - t0 < 30
    assert Directory().records() == []


def test_anchors_of_normal_size_still_work(tmp_path):
    path = tmp_path / "l.yaml"
    path.write_text(textwrap.dedent("""
        common: &common {rate: 50.0}
        nodes:
          - {name: a, node: 'tests.runtime.example_nodes:Talker', params: *common}
          - {name: b, node: 'tests.runtime.example_nodes:Talker', params: {<<: *common, topic: /b}}
    """).replace("common: &common", "args: {}\n_x: &common"))
    # an unknown top-level key is still refused: anchors live in args
    with pytest.raises(UserError, match="unknown key '_x'"):
        load_launch(path)
    path.write_text("args:\n  r: {default: 50.0}\nnodes:\n"
                    "  - &t {name: a, node: 'tests.runtime.example_nodes:Talker', params: {rate: 5.0}}\n"
                    "  - {<<: *t, name: b}\n")
    desc = load_launch(path)
    assert [n.name for n in desc.nodes] == ["a", "b"] and desc.nodes[1].params == {"rate": 5.0}


def test_launch_args_may_follow_check(tmp_path):
    path = tmp_path / "l.yaml"
    path.write_text("args: {rate: 10.0}\nnodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker', params: {rate: $(arg rate)}}\n")
    r = cli("launch", str(path), "--check", "rate:=25")
    assert r.returncode == 0, r.stderr
    assert '"rate": 25.0' in r.stdout
    r = cli("launch", str(path), "--check", "--bogus")  # argparse's usage line and its error
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1] == "depthpuppet: error: unrecognized arguments: --bogus"


# ----------------------------------------------------------------------------- item 5: exit status
STARVED = """
nodes:
  - {name: talker, node: "tests.runtime.example_nodes:Talker", params: {rate: 50.0}}
  - {name: relay, node: "tests.runtime.example_nodes:Relay", params: {input: /skeleton, output: /skeleton/relayed}%s}
  - {name: sink, node: "tests.hardening.helper_nodes:IdleExit", params: {idle: 1.0}, required: true}
"""


def node_pid(directory: Directory, name: str) -> int | None:
    return next((r.pid for r in directory.records() if r.name == name), None)


@pytest.mark.parametrize("respawn", [False, True])
def test_a_killed_stage_that_starves_the_required_node_is_a_failed_launch(tmp_path, respawn):
    path = tmp_path / "l.yaml"
    path.write_text(STARVED % (", respawn: true, respawn_delay: 3.0" if respawn else ""))
    with spawn(["depthpuppet", "launch", str(path)]) as launch:
        launch.wait_for_output("[sink] INFO first message", timeout=60)
        pid = wait_until(lambda: node_pid(Directory(), "relay"), 30)
        os.kill(pid, signal.SIGKILL)
        code = launch.wait(timeout=60)
    out = launch.output
    print(out[-1500:])
    assert "node 'relay' exited with killed by SIGKILL" in out
    assert code == 1, out[-2000:]
    assert "exit status 1: node 'relay' failed (killed by SIGKILL)" in out
    assert "the graph did not run complete" in out


def test_a_clean_run_and_ctrl_c_still_exit_0(tmp_path):
    path = tmp_path / "l.yaml"
    path.write_text(STARVED % "")
    with spawn(["depthpuppet", "launch", str(path)]) as launch:
        launch.wait_for_output("[sink] INFO first message", timeout=60)
        launch.popen.send_signal(signal.SIGINT)
        assert launch.wait(timeout=30) == 0, launch.output[-2000:]


def test_shipped_graphs_respawn_their_pipeline_stages(repo_root):
    # (the /pose check after retarget left the shipped graphs: bench_chain.py)
    for name, stages in (("demo", {"clean", "retarget", "skin"}),
                         ("replay", {"clean", "retarget", "skin"}),
                         ("live", {"sensor", "tracker", "clean", "retarget", "skin", "viewer"})):
        desc = load_launch(repo_root / "launch" / f"{name}.yaml", {"bag": "x.mcap"} if name == "replay" else {})
        assert {n.name for n in desc.nodes if n.respawn} == stages, name


# ----------------------------------------------------------------------------- item 9: forged sequence numbers
def test_a_forged_sequence_number_does_not_poison_missed_counts_or_drop_messages():
    sk = lambda k: msg.Skeleton(positions=np.full((15, 3), k, np.float32), confidence=np.ones(15, np.float32))
    with TopicPublisher("/skeleton", msg.Skeleton) as pub, TopicProbe("/skeleton", msg.Skeleton) as probe:
        pub.wait_for_subscribers(1)
        for k in range(5):
            pub.publish(sk(k))
        pub.node.pub.seq = 2 ** 63 - 2          # the next one carries seq 2**63 - 1: forged
        pub.publish(sk(99))
        pub.node.pub.seq = 5                    # and the real stream goes on from 6
        for k in range(5, 10):
            pub.publish(sk(k))
        pub.node.pub.seq = 20                   # a genuine gap of 3 (seq 21 after 10... 14 missing? no: 11-20 = 10)
        pub.publish(sk(20))
        got = probe.wait_for(12, timeout=20)
    assert [m.seq for m in got] == [1, 2, 3, 4, 5, 2 ** 63 - 1, 6, 7, 8, 9, 10, 21]  # nothing dropped as a "repeat"
    assert probe.stats.missed == 10             # seq 11..20: a real gap, counted
    assert probe.stats.resets == 2              # the leap and the way back, not 9.2e18 missing


def test_recorder_and_bag_info_count_gaps_the_same_robust_way(tmp_path):
    from nodes.bag.bagfile import BagWriter
    from nodes.bag.info import bag_info
    from nodes.bag.recorder import Recorder
    rec = Recorder(tmp_path / "x.mcap")
    for seq in [1, 2, 3, 2 ** 63 - 1, 4, 5, 9]:
        frames = msg.encode("/skeleton", msg.Skeleton(positions=np.zeros((15, 3), np.float32),
                                                      confidence=np.ones(15, np.float32), stamp=1.0), seq, 1.0, 7)[1:]
        rec.on_frames("/skeleton", frames, received=100.0 + seq % 1000)
    assert rec.gaps == 3                         # 6, 7, 8
    rec.close()
    assert bag_info(tmp_path / "x.mcap").gaps == 3


# ----------------------------------------------------------------------------- items 4, 10: CLI words
def test_bag_info_on_a_folder_and_on_a_garbage_header_is_one_line(tmp_path):
    assert "is a folder, expected an MCAP bag file" in one_line_error(cli("bag", "info", str(tmp_path)))
    from nodes.bag.bagfile import BagWriter
    with BagWriter(tmp_path / "g.mcap") as w:
        good = msg.encode("/skeleton", msg.Skeleton(positions=np.zeros((15, 3), np.float32),
                                                    confidence=np.ones(15, np.float32), stamp=1.0), 1, 1.0)[1:]
        from nodes.bag.bagfile import read_header
        w.add_frames("/skeleton", good, 1.0)
        header = bytearray(bytes(good[0]))
        header[0:4] = b"JUNK"                    # the header frame is garbage, the record itself fine
        w.add_frames("/skeleton", [bytes(header), *good[1:]], 2.0, header=read_header(good[0]))
    err = one_line_error(cli("bag", "info", str(tmp_path / "g.mcap")))
    assert "g.mcap: message 2 (on /skeleton): unreadable header frame" in err


def test_echo_and_hz_of_an_unpublished_topic_say_so(tmp_path):
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker", "-p", "topic=/pose"]):
        wait_until(lambda: node_pid(Directory(), "talker"), 30)
        for verb in ("echo", "hz"):
            with spawn(["depthpuppet", "topic", verb, "/poses"]) as tool:
                tool.wait_for_output("warning: no node publishes /poses yet — did you mean /pose?", timeout=30)
                assert tool.popen.poll() is None  # and it keeps waiting, as asked


def test_record_of_an_unpublished_topic_warns(tmp_path):
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker"]):
        with spawn(["depthpuppet", "bag", "record", "-o", str(tmp_path / "t.mcap"), "/skelton"]) as rec:
            rec.wait_for_output("WARNING no node publishes /skelton (yet); topics with publishers:", timeout=30)
            assert "/skeleton" in rec.output.split("topics with publishers:")[1]


def test_sockets_of_a_killed_node_are_removed(isolated_graph):
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker"]) as talker:
        rec = wait_until(lambda: [r for r in Directory().records() if r.name == "talker"], 30)[0]
        socks = [ep[6:] for ep in rec.endpoints.values()]
        assert all(os.path.exists(s) for s in socks)
        talker.popen.kill()
        talker.popen.wait()
    Directory().records()  # any reader cleans up after the dead
    assert not any(os.path.exists(s) for s in socks)
