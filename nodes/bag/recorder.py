"""Recording: wire frames in, bag out, with a count of what went missing on the way.

:class:`Recorder` is the part of ``bag record`` that does not need sockets: it stores each
message's frames unchanged (no decode, no re-encode), with the time it was received, and counts
gaps from the publishers' sequence numbers (per topic and publisher). ``close`` writes the counts
into the bag as the ``depthpuppet.recording`` metadata record.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from messages.wire import sequence_gap

from .bagfile import BagWriter, read_header

@dataclass
class TopicCounts:
    received: int = 0
    gaps: int = 0
    bytes: int = 0
    last_seq: dict[int, int] = field(default_factory=dict)


class Recorder:
    """Write received messages to ``path``; ``is_latched(topic)`` tells how to mark a channel."""

    def __init__(self, path: str | Path, *, is_latched: Callable[[str], bool] = lambda t: False,
                 chunk_size: int = 256 * 1024, chunk_seconds: float = 1.0, compression: str = "none") -> None:
        self.writer = BagWriter(path, chunk_size=chunk_size, chunk_seconds=chunk_seconds, compression=compression)
        self.writer.summary = self.summary  # written into the bag also when a write error stops it
        self.is_latched = is_latched
        self.topics: dict[str, TopicCounts] = {}
        self.rejected = 0
        self.started = time.time()

    def on_frames(self, topic: str, frames: Sequence, received: float | None = None) -> None:
        """Store one message: ``frames`` are the wire frames after the topic frame."""
        try:
            header = read_header(frames[0])
        except (ValueError, IndexError):
            self.rejected += 1
            return
        counts = self.topics.get(topic)
        if counts is None:
            counts = self.topics[topic] = TopicCounts()
        last = counts.last_seq.get(header.publisher)
        if last is not None and header.seq != last:
            counts.gaps += sequence_gap(last, header.seq) or 0  # a restart or forgery re-bases
        counts.last_seq[header.publisher] = header.seq
        counts.received += 1
        self.writer.add_frames(topic, frames, time.time() if received is None else received,
                               header=header, latched=self.is_latched(topic))

    @property
    def gaps(self) -> int:
        return sum(c.gaps for c in self.topics.values())

    @property
    def received(self) -> int:
        return sum(c.received for c in self.topics.values())

    def flush(self) -> None:
        self.writer.flush()

    def summary(self) -> dict[str, str]:
        out = {"received": str(self.received), "gaps": str(self.gaps), "rejected": str(self.rejected),
               "started": f"{self.started:.6f}", "stopped": f"{time.time():.6f}"}
        for topic, c in sorted(self.topics.items()):
            out[f"topic{topic}"] = f"received={c.received} gaps={c.gaps} publishers={len(c.last_seq)}"
        return out

    def close(self) -> None:
        self.writer.close(self.summary())
