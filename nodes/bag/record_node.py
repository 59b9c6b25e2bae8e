"""The ``record`` node: write topics of the running graph to an MCAP bag (``bag record`` runs it).

Messages are stored as their raw wire frames with the receive time (see :mod:`nodes.bag.bagfile`);
gaps in the publishers' sequence numbers are counted and reported at the end and in the bag.
SIGINT/SIGTERM finalise the file; after a SIGKILL it is readable up to the last chunk, which is
closed every ``chunk_size`` bytes or ``chunk_seconds`` seconds, whichever comes first.
"""

from __future__ import annotations

import time

from nodes.bag.recorder import Recorder
from nodes.runtime import Node, Parameter


def default_output() -> str:
    return time.strftime("take-%Y%m%d-%H%M%S.mcap")


class RecordNode(Node):
    """Record topics to an MCAP bag (all topics, or the listed ones)."""

    parameters = [
        Parameter("output", str, "", description="bag file to write (default take-DATE-TIME.mcap)"),
        Parameter("topics", list, [], description="topics to record; empty = every topic"),
        Parameter("exclude", list, [], description="topics not to record (with topics empty)"),
        Parameter("queue", int, 1000, range=(1, 1_000_000), description="receive queue per subscription (messages)"),
        Parameter("chunk_size", int, 256 * 1024, range=(1024, 1 << 30), description="MCAP chunk size (bytes)"),
        Parameter("chunk_seconds", float, 1.0, range=(0.0, 3600.0),
                  description="close a chunk at least this often (s), so a crash loses less; 0 = size only"),
        Parameter("compression", str, "none", choices=("none", "zstd", "lz4"), description="chunk compression"),
    ]

    def setup(self) -> None:
        p = self.params
        self.output = p.output or default_output()
        self._latched: dict[str, bool] = {}
        self.recorder = Recorder(self.output, is_latched=self._is_latched, chunk_size=p.chunk_size,
                                 chunk_seconds=p.chunk_seconds, compression=p.compression)
        self._exclude = set(p.exclude)
        if p.topics:
            for topic in p.topics:
                self.subscribe(topic, None, self.on_frames, queue=p.queue, raw=True)
        else:
            self.subscribe("*", None, self.on_frames, queue=p.queue, raw=True)
        if p.chunk_seconds:
            self.timer(p.chunk_seconds, self.recorder.flush)
        self.timer(1.0, self._update_diagnostics)
        self.log.info("recording %s to %s", ", ".join(p.topics) or "every topic", self.output)

    def _is_latched(self, topic: str) -> bool:
        latched = self._latched.get(topic)
        if latched is None:
            latched = any(r.publishes.get(topic, {}).get("latched", False)
                          for r in self.graph_nodes() if topic in r.publishes)
            self._latched[topic] = latched
        return latched

    def on_frames(self, topic: str, frames: list) -> None:
        if topic in self._exclude:
            return
        self.recorder.on_frames(topic, frames[1:])

    def _update_diagnostics(self) -> None:
        self.diagnostics_extra.update(recorded=self.recorder.received, gaps=self.recorder.gaps,
                                      output=self.output)

    def teardown(self) -> None:
        if not hasattr(self, "recorder"):
            return
        self.recorder.close()
        r = self.recorder
        self.log.info("wrote %s: %d messages on %d topics, %d gap(s)%s", self.output, r.received, len(r.topics),
                      r.gaps, "".join(f"; {t}: {c.gaps} missing" for t, c in sorted(r.topics.items()) if c.gaps))
