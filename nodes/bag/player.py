"""Playback order and timing of a bag, as a plain iterator (the ``replay`` node publishes it).

:func:`play_items` yields each message to publish with its offset in *bag time* from the start of
playback (divide by the rate for wall time):

* messages are played in file order, which for a recording is receive order; the offset is the
  message's ``log_time`` (receive time, or the stamp for an imported take) minus that of the first
  played message;
* ``start`` skips the first ``start`` seconds; the last message of every *latched* topic before
  that point is still played first (offset 0), so late state (a mesh topology, a rig) is there;
* ``topics`` restricts playback to those topics;
* ``loop`` plays the bag again and again; in repeat k the stamps are shifted by k × (played span +
  one mean message interval), so downstream filters see time move forward instead of jumping back.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import messages as msg

from .bagfile import BagReader
from .info import BagInfo, bag_info


@dataclass
class PlayItem:
    topic: str
    message: msg.Message
    offset: float      # bag-time seconds from the start of playback
    latched: bool
    repeat: int        # 0 for the first pass


def played_span(info: BagInfo, topics: list[str] | None, start: float) -> tuple[float, float, int]:
    """(first log_time played, last log_time played, number of messages) — for progress bars."""
    ts = [t for name, t in info.topics.items() if (not topics or name in topics) and t.count]
    if not ts:
        return 0.0, 0.0, 0
    t0 = min(t.first for t in info.topics.values() if t.count) + start
    first = max(t0, min(t.first for t in ts))
    return first, max(t.last for t in ts), sum(t.count for t in ts)


def play_items(path: str | Path, *, topics: list[str] | None = None, start: float = 0.0, loop: bool = False,
               allow_truncated: bool = False, info: BagInfo | None = None) -> Iterator[PlayItem]:
    info = info or bag_info(path, allow_truncated=allow_truncated)
    wanted = set(topics) if topics else None
    if not info.topics:
        return
    bag_start = min(t.first for t in info.topics.values() if t.count) + start
    first, last, n = played_span(info, topics, start)
    interval = (last - first) / (n - 1) if n > 1 else 0.0
    repeat = 0
    while True:
        reader = BagReader(path, allow_truncated=allow_truncated)
        held: dict[str, msg.Message] = {}
        origin = None
        shift = repeat * (last - first + interval)
        for m in reader.messages(wanted):
            if m.log_time < bag_start:
                if m.latched and repeat == 0:
                    held[m.topic] = m
                continue
            if origin is None:
                origin = m.log_time
                for bm in held.values():
                    yield PlayItem(bm.topic, bm.decode(), 0.0, True, repeat)
                held.clear()
            message = m.decode()
            if shift:
                message.stamp += shift
            yield PlayItem(m.topic, message, shift + m.log_time - origin, m.latched, repeat)
        for bm in held.values():  # nothing after start: still give the latched state
            yield PlayItem(bm.topic, bm.decode(), 0.0, True, repeat)
        if not loop or origin is None:
            return
        repeat += 1
