"""Playback order and timing as a plain iterator, and the replay node on a bag with /diagnostics."""

from __future__ import annotations

import numpy as np
import pytest

import messages as msg
from nodes.bag.bagfile import BagWriter
from nodes.bag.player import play_items
from nodes.bag.replay_node import ReplayNode
from nodes.errors import UserError
from nodes.runtime.testing import TopicProbe, spin_node, wait_until


def make_bag(path, n=30):
    with BagWriter(path) as bag:
        bag.add("/rig", msg.Rig(name="r", joint_names=["a"], parents=[-1], rest_positions=np.zeros((1, 3)),
                                stamp=10.0), log_time=10.0, latched=True)
        for i in range(n):
            t = 10.0 + i / 10
            bag.add("/skeleton", msg.Skeleton(positions=np.full((15, 3), i), confidence=np.ones(15), stamp=t),
                    log_time=t)
            bag.add("/diagnostics", msg.Diagnostics(node="x", pid=1, uptime=0.0, stats={}, stamp=t), log_time=t + 0.01)
    return path


def test_offsets_start_topics_and_latched_state(tmp_path):
    bag = make_bag(tmp_path / "b.mcap")
    items = list(play_items(bag, topics=["/skeleton", "/rig"], start=1.0))
    # the rig was before the start: it is still played first, at offset 0
    assert items[0].topic == "/rig" and items[0].offset == 0.0 and items[0].latched
    sk = [it for it in items if it.topic == "/skeleton"]
    assert [int(it.message.positions[0, 0]) for it in sk] == list(range(10, 30))
    np.testing.assert_allclose([it.offset for it in sk], np.arange(20) / 10, atol=1e-6)
    assert all(it.topic != "/diagnostics" for it in items)


def test_loop_shifts_stamps_forward(tmp_path):
    bag = make_bag(tmp_path / "b.mcap", n=5)
    items = []
    for it in play_items(bag, topics=["/skeleton"], loop=True):
        items.append(it)
        if len(items) == 15:
            break
    stamps = [it.message.stamp for it in items]
    assert np.all(np.diff(stamps) > 0)                     # time never goes back
    np.testing.assert_allclose(np.diff(stamps), 0.1, atol=1e-6)
    assert [it.repeat for it in items] == [0] * 5 + [1] * 5 + [2] * 5
    assert np.all(np.diff([it.offset for it in items]) > 0)


def test_replay_node_skips_diagnostics_and_rejects_unknown_topics(tmp_path):
    bag = make_bag(tmp_path / "b.mcap", n=20)
    with TopicProbe("/skeleton", msg.Skeleton) as probe:
        with spin_node(ReplayNode, bag=str(bag), rate=4.0, wait_for=["/skeleton"], progress=False) as node:
            got = probe.wait_for(20, timeout=20)
            wait_until(lambda: node.stopping, 10, message="replay exits at the end of the bag")
    assert [int(m.positions[0, 0]) for m in got] == list(range(20))
    assert "/diagnostics" not in node.pubs
    with pytest.raises(UserError, match="not in the bag"):
        with spin_node(ReplayNode, bag=str(bag), topics=["/nope"]):
            pass
