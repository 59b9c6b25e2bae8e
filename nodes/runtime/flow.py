"""Flow control for lossless offline runs: a credit window over source frames and a drain check.

ZeroMQ PUB sockets drop messages for a subscriber whose queue is full. A node that must lose
nothing (a bag replay in fast mode) combines three things, of which the first is a publisher
option (``Node.publisher(..., lossless=True)``) and the other two live here:

* :class:`CreditWindow` — end-to-end pacing. Every node propagates the source stamp, so a message
  on the last stage's topic with stamp s acknowledges every source frame stamped ≤ s. At most
  ``window`` source frames (distinct stamps) are in flight; when no acknowledgement comes for
  ``ack_timeout`` seconds (a stage dropped a frame on purpose), the oldest is given up and counted,
  so the producer never hangs.
* :class:`DeliveryMonitor` — the drain at the end. What is still queued in ZeroMQ when a process
  exits is discarded, so before exiting the producer waits until the ``/diagnostics`` of every node
  subscribed to its topics count all it published.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Callable, Iterable

import messages

from .node import DIAGNOSTICS_TOPIC


class CreditWindow:
    """At most ``window`` source frames in flight; acknowledged by stamps (thread-safe)."""

    def __init__(self, window: int, ack_timeout: float) -> None:
        self.window = window
        self.ack_timeout = ack_timeout
        self.timeouts = 0           # frames given up because no acknowledgement came
        self._in_flight: deque[float] = deque()
        self._cond = threading.Condition()
        self._last_ack = time.monotonic()

    def ack(self, stamp: float) -> None:
        """Every frame stamped ≤ ``stamp`` has been consumed."""
        with self._cond:
            while self._in_flight and self._in_flight[0] <= stamp:
                self._in_flight.popleft()
            self._last_ack = time.monotonic()
            self._cond.notify_all()

    def acquire(self, stamp: float, stopping: Callable[[], bool]) -> bool:
        """Block until the frame stamped ``stamp`` may be sent; False when ``stopping()``."""
        with self._cond:
            if self._in_flight and self._in_flight[-1] == stamp:
                return True  # another topic of a frame already in flight
            while len(self._in_flight) >= self.window and not stopping():
                if time.monotonic() - self._last_ack > self.ack_timeout:
                    self._in_flight.popleft()
                    self.timeouts += 1
                    self._last_ack = time.monotonic()
                    continue
                self._cond.wait(0.05)
            self._in_flight.append(stamp)
        return not stopping()

    def drain(self, stopping: Callable[[], bool]) -> None:
        """Block until every frame in flight is acknowledged (or given up after ``ack_timeout``)."""
        with self._cond:
            while self._in_flight and not stopping():
                if time.monotonic() - self._last_ack > self.ack_timeout:
                    self.timeouts += len(self._in_flight)
                    self._in_flight.clear()
                    return
                self._cond.wait(0.05)


class DeliveryMonitor:
    """Which subscribers have not yet counted everything ``publishers`` sent (from /diagnostics).

    ``node`` is the producing :class:`~nodes.runtime.Node`; create the monitor in ``setup``."""

    def __init__(self, node, publishers: Iterable) -> None:
        self._node = node
        self._publishers = {p.topic: p for p in publishers}
        self._stats: dict[str, dict] = {}
        node.subscribe(DIAGNOSTICS_TOPIC, messages.Diagnostics, self._on_diagnostics, queue=100)

    def _on_diagnostics(self, m) -> None:
        self._stats[m.node] = m.stats

    def behind(self) -> list[str]:
        """``name (topic: got of want)`` for each subscriber still behind."""
        out = []
        total = sum(p.seq for p in self._publishers.values())
        for r in self._node.graph_nodes():
            if r.name == self._node.name:
                continue
            for topic in r.subscribes:
                if topic == "*":
                    want = total
                elif topic in self._publishers:
                    want = self._publishers[topic].seq
                else:
                    continue
                got = self._stats.get(r.name, {}).get("subscribed", {}).get(topic, {}).get("count", 0)
                if got < want:
                    out.append(f"{r.name} ({topic}: {got} of {want})")
        return out
