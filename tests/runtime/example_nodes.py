"""Example nodes of the runtime itself: talker → relay → listener (``launch/example.yaml``).

They are as small as a node should be, and the runtime's integration tests use them.
"""

from __future__ import annotations

import time

import numpy as np

import messages as msg
from messages.joint_sets import NITE15_JOINTS
from nodes.runtime import Node, Parameter


class Talker(Node):
    """Publishes a synthetic 15-joint skeleton (a standing figure waving) at a fixed rate."""

    parameters = [
        Parameter("topic", str, "/skeleton", description="topic to publish on"),
        Parameter("rate", float, 30.0, range=(0.1, 10000.0), description="messages per second"),
        Parameter("count", int, 0, range=(0, 10**9), description="stop after this many (0: never)"),
        Parameter("latched", bool, False, description="latch the topic (late joiners get the last one)"),
    ]

    def setup(self) -> None:
        self.pub = self.publisher(self.params.topic, msg.Skeleton, latched=self.params.latched)
        self.timer(1.0 / self.params.rate, self.tick)
        rest = np.zeros((15, 3), np.float32)
        rest[:, 1] = np.linspace(1.7, 0.1, 15)
        rest[:, 2] = 2.5
        self.rest = rest

    def tick(self) -> None:
        n = self.pub.seq + 1
        positions = self.rest.copy()
        positions[NITE15_JOINTS.index("R_HAND")] += [0.1 * np.sin(n / 10.0), 0.2, 0.0]
        self.pub.publish(msg.Skeleton(positions=positions, confidence=np.ones(15, np.float32),
                                      user_id=1, stamp=time.time()))
        if self.params.count and n >= self.params.count:
            self.log.info("published %d messages, done", n)
            self.shutdown(0)


class Relay(Node):
    """Re-publishes every Skeleton from one topic on another, keeping its source stamp."""

    parameters = [
        Parameter("input", str, "/skeleton", description="topic to read"),
        Parameter("output", str, "/skeleton/relayed", description="topic to write"),
        Parameter("fail_after", int, 0, range=(0, 10**9),
                  description="exit with status 3 after this many messages (0: never); for tests"),
    ]

    def setup(self) -> None:
        self.pub = self.publisher(self.params.output, msg.Skeleton)
        self.subscribe(self.params.input, msg.Skeleton, self.on_skeleton, queue=100)
        self.seen = 0

    def on_skeleton(self, m: msg.Skeleton) -> None:
        self.pub.publish(msg.Skeleton(joint_set=m.joint_set, user_id=m.user_id, positions=m.positions,
                                      confidence=m.confidence, stamp=m.stamp))
        self.seen += 1
        if self.params.fail_after and self.seen >= self.params.fail_after:
            self.log.error("failing on purpose after %d messages", self.seen)
            self.shutdown(3)


class Listener(Node):
    """Logs what arrives on a topic: its sequence numbers and the end-to-end latency."""

    parameters = [
        Parameter("topic", str, "/skeleton/relayed", description="topic to read"),
        Parameter("every", int, 30, range=(1, 10**6), description="log one line per this many messages"),
    ]

    def setup(self) -> None:
        self.sub = self.subscribe(self.params.topic, msg.Skeleton, self.on_skeleton, queue=100)

    def on_skeleton(self, m: msg.Skeleton) -> None:
        st = self.sub.stats
        if st.count % self.params.every == 0 or st.count == 1:
            print(f"received seq={m.seq} latency={(time.time() - m.stamp) * 1e3:.2f}ms "
                  f"count={st.count} missed={st.missed}", flush=True)
