"""Nodes for the bag tests, run as real processes (``depthpuppet run tests.bag.helper_nodes:MeshTalker``).

``MeshTalker`` sends what the skin stage sends (a 13k-vertex /mesh, a latched /mesh/topology)
plus /skeleton, without needing a rig; ``SlowRelay`` is a consumer slower than the replay.
"""

from __future__ import annotations

import time

import numpy as np

import messages as msg
from nodes.runtime import Node, Parameter
from nodes.runtime.discovery import Directory


class MeshTalker(Node):
    """Publishes /skeleton and /mesh (V vertices) at RATE Hz, COUNT times, then exits."""

    parameters = [
        Parameter("rate", float, 30.0, range=(0.1, 1000.0)),
        Parameter("count", int, 300, range=(1, 10**7)),
        Parameter("vertices", int, 13380, range=(3, 10**7)),
        Parameter("subscribers", int, 1, range=(0, 100), description="wait for this many on /skeleton"),
        Parameter("wait_recorder", str, "", description="also wait for this node (a '*' subscriber) to be up"),
    ]

    def setup(self) -> None:
        p = self.params
        self.skel = self.publisher("/skeleton", msg.Skeleton)
        self.mesh = self.publisher("/mesh", msg.MeshVertices)
        self.topo = self.publisher("/mesh/topology", msg.MeshTopology, latched=True)
        rng = np.random.default_rng(0)
        self.rest = rng.standard_normal((p.vertices, 3)).astype(np.float32)
        self.topo.publish(msg.MeshTopology(rig="test", faces=np.arange(99, dtype=np.int32).reshape(33, 3),
                                           rest_vertices=self.rest, stamp=time.time()))
        self.n = 0
        self._directory = Directory()
        self._seen: float | None = None
        self.timer(1.0 / p.rate, self.tick)

    def tick(self) -> None:
        if not self.n and (self.skel.subscriber_count < self.params.subscribers or not self._recorder_ready()):
            return
        self.n += 1
        stamp = time.time()
        k = np.float32(self.n * 1e-3)
        self.skel.publish(msg.Skeleton(positions=np.full((15, 3), k, np.float32),
                                       confidence=np.ones(15, np.float32), stamp=stamp))
        self.mesh.publish(msg.MeshVertices(vertices=self.rest + k, stamp=stamp))
        if self.n >= self.params.count:
            self.log.info("published %d frames, done", self.n)
            self.shutdown(0)


    def _recorder_ready(self) -> bool:
        """A '*' subscriber is not counted per topic: give it time to connect once it is listed."""
        if not self.params.wait_recorder:
            return True
        if sum(getattr(self, "_wildcards", {}).values()):
            return True
        if self._seen is None:
            if any(r.name == self.params.wait_recorder for r in self._directory.records()):
                self._seen = time.monotonic()
            return False
        return time.monotonic() - self._seen > 0.5


class SlowRelay(Node):
    """Re-publishes /skeleton on OUTPUT, taking DELAY seconds per message (a slow pipeline stage)."""

    parameters = [
        Parameter("input", str, "/skeleton"),
        Parameter("output", str, "/skeleton/done"),
        Parameter("delay", float, 0.003, range=(0.0, 1.0)),
        Parameter("queue", int, 2, range=(1, 10000)),
    ]

    def setup(self) -> None:
        self.pub = self.publisher(self.params.output, msg.Skeleton)
        self.subscribe(self.params.input, msg.Skeleton, self.on_skeleton, queue=self.params.queue)

    def on_skeleton(self, m: msg.Skeleton) -> None:
        time.sleep(self.params.delay)  # the work of a slow stage
        self.pub.publish(msg.Skeleton(positions=m.positions, confidence=m.confidence, stamp=m.stamp))
