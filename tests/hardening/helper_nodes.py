"""Nodes for the adversarial tests (run as real processes)."""

from __future__ import annotations

import time

import messages as msg
from nodes.runtime import Node, Parameter


class IdleExit(Node):
    """Like the demo's viewer: listens to TOPIC and exits (status 0) IDLE seconds after the last message."""

    parameters = [Parameter("topic", str, "/skeleton/relayed"), Parameter("idle", float, 1.0, range=(0.1, 60.0))]

    def setup(self) -> None:
        self.last = None
        self.subscribe(self.params.topic, msg.Skeleton, self.on, queue=100)
        self.timer(0.1, self.check)

    def on(self, m: msg.Skeleton) -> None:
        if self.last is None:
            self.log.info("first message")
        self.last = time.monotonic()

    def check(self) -> None:
        if self.last is not None and time.monotonic() - self.last > self.params.idle:
            self.log.info("no message for %.1f s: exiting", self.params.idle)
            self.shutdown(0)
