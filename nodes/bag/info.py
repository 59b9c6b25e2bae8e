"""``bag info``: what a bag holds — topics, types, counts, duration, rates, gaps, whether it was closed.

Gaps are counted from the publishers' sequence numbers stored in each message header (per topic
and publisher: a jump from n to n+k is k-1 missing messages), so they show messages the recorder
never received as well as any lost afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from messages import DecodeError, read_prefix
from messages.wire import sequence_gap

from nodes.errors import UserError

from .bagfile import BagReader


@dataclass
class TopicInfo:
    topic: str
    type_name: str
    latched: bool
    count: int = 0
    first: float = 0.0
    last: float = 0.0
    gaps: int = 0            # missing sequence numbers
    publishers: int = 0

    @property
    def rate_hz(self) -> float:
        return (self.count - 1) / (self.last - self.first) if self.count > 1 and self.last > self.first else 0.0


@dataclass
class BagInfo:
    path: Path
    size: int
    closed: bool
    truncated_at: int | None
    library: str
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def duration(self) -> float:
        ts = [t for t in self.topics.values() if t.count]
        return max(t.last for t in ts) - min(t.first for t in ts) if ts else 0.0

    @property
    def gaps(self) -> int:
        return sum(t.gaps for t in self.topics.values())


def bag_info(path: str | Path, allow_truncated: bool = False) -> BagInfo:
    reader = BagReader(path, allow_truncated=allow_truncated)
    topics: dict[str, TopicInfo] = {}
    last_seq: dict[tuple[str, int], int] = {}
    for number, m in enumerate(reader.messages(), 1):
        ti = topics.get(m.topic)
        if ti is None:
            ti = topics[m.topic] = TopicInfo(m.topic, m.type_name, m.latched, first=m.log_time)
        ti.count += 1
        ti.last = m.log_time
        try:
            seq, _stamp, _pub_time, publisher = read_prefix(m.frames[0])
        except DecodeError as e:
            raise UserError(f"{path}: message {number} (on {m.topic}): unreadable header frame ({e})") from None
        key = (m.topic, publisher)
        prev = last_seq.get(key)
        if prev is None:
            ti.publishers += 1
        elif seq != prev:
            ti.gaps += sequence_gap(prev, seq) or 0  # a restart or a forged number re-bases
        last_seq[key] = seq
    s = reader.scan
    return BagInfo(Path(path), s.file_size, s.closed, s.truncated_at, s.library, topics, s.metadata)


def format_info(info: BagInfo) -> str:
    if info.closed:
        state = "closed"
    elif info.truncated_at is not None:
        state = f"NOT CLOSED: truncated at byte {info.truncated_at} (data before it is readable)"
    else:
        state = "NOT CLOSED (the recorder did not finish: data up to the last complete chunk is readable)"
    lines = [
        f"path:      {info.path}",
        f"size:      {info.size / 1e6:.2f} MB",
        f"state:     {state}",
        f"duration:  {info.duration:.3f} s",
        f"messages:  {info.count}",
        f"gaps:      {info.gaps} missing sequence number(s)",
        "topics:",
    ]
    width = max((len(t) for t in info.topics), default=5)
    for t in sorted(info.topics.values(), key=lambda t: t.topic):
        lines.append(f"  {t.topic:<{width}}  {t.type_name:<13} {t.count:>7} msgs  {t.rate_hz:7.2f} Hz  "
                     f"gaps {t.gaps}{'  latched' if t.latched else ''}")
    for name, data in sorted(info.metadata.items()):
        lines.append(f"{name}:")
        lines.extend(f"  {k}: {v}" for k, v in sorted(data.items()) if v != "")
    return "\n".join(lines)
