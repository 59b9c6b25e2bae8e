"""A test publisher: /skeleton and a 13k-vertex /mesh at a fixed rate, plus a latched
/mesh/topology — what the skin stage sends, without needing a rig. Run as a real process:
``depthpuppet run tests.bag.mesh_talker:MeshTalker``."""

from __future__ import annotations

import time

import numpy as np

import messages as msg
from nodes.runtime import Node, Parameter


class MeshTalker(Node):
    """Publishes /skeleton and /mesh (V vertices) at RATE Hz, COUNT times, then exits."""

    parameters = [
        Parameter("rate", float, 30.0, range=(0.1, 1000.0)),
        Parameter("count", int, 300, range=(1, 10**7)),
        Parameter("vertices", int, 13380, range=(3, 10**7)),
        Parameter("wait_for_subscriber", bool, True),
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
        self.timer(1.0 / p.rate, self.tick)

    def tick(self) -> None:
        if self.params.wait_for_subscriber and not (self.mesh.subscriber_count or self.n):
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
