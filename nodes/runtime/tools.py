"""Introspection of a running graph: ``topic list|echo|hz|info`` and ``node list``.

``echo`` and ``hz`` are ordinary (anonymous) nodes: they attach to the running graph by topic
name, like any other subscriber, and leave without disturbing it.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

import messages
from messages import read_prefix
from .discovery import Directory
from nodes.errors import UserError
from .node import Node


def topic_list(verbose: bool = False) -> int:
    d = Directory()
    d.records()
    for topic, info in d.topics().items():
        if verbose:
            print(f"{topic}  [{info['type']}{', latched' if info['latched'] else ''}]  "
                  f"publishers: {', '.join(info['publishers']) or '-'}  subscribers: {', '.join(info['subscribers']) or '-'}")
        else:
            print(topic)
    return 0


def topic_info(topic: str) -> int:
    d = Directory()
    d.records()
    info = d.topics().get(topic)
    if info is None:
        raise UserError(f"topic {topic}: no node publishes or subscribes it (see 'depthpuppet topic list')")
    print(f"topic: {topic}\ntype: {info['type']}{' (latched)' if info['latched'] else ''}")
    print(f"publishers ({len(info['publishers'])}): {', '.join(info['publishers']) or '-'}")
    print(f"subscribers ({len(info['subscribers'])}): {', '.join(info['subscribers']) or '-'}")
    cls = messages.TYPES.get(info["type"])
    if cls is not None:
        print(cls.spec.describe())
    return 0


def node_list(verbose: bool = False) -> int:
    for r in Directory().records():
        if verbose:
            print(f"{r.name}  type={r.node_type} pid={r.pid} up={time.time() - r.started:.0f}s "
                  f"pub={','.join(r.publishes) or '-'} sub={','.join(r.subscribes) or '-'}")
        else:
            print(r.name)
    return 0


def format_message(m: messages.Message, full: bool) -> str:
    lines = [f"--- {m.spec.name} seq={m.seq} stamp={m.stamp:.6f} age={(time.time() - m.stamp) * 1e3:.1f}ms"]
    for s in m.spec.scalars:
        v = getattr(m, s.name)
        text = json.dumps(v) if s.kind == "json" else repr(v)
        lines.append(f"{s.name}: {text if full or len(text) < 200 else text[:197] + '...'}")
    for a in m.spec.arrays:
        v = getattr(m, a.name)
        if v is None:
            lines.append(f"{a.name}: None")
        elif full or v.size <= 64:
            with np.printoptions(precision=4, suppress=True, threshold=sys.maxsize if full else 64):
                lines.append(f"{a.name}: {v.dtype}{list(v.shape)}\n{v}")
        else:
            lines.append(f"{a.name}: {v.dtype}{list(v.shape)} min={v.min():.4g} max={v.max():.4g} mean={v.mean():.4g}")
    return "\n".join(lines)


#: how long echo/hz wait for a publisher of their topic before saying there is none
UNKNOWN_TOPIC_AFTER = 3.0


def _warn_if_unpublished(node: Node, topic: str) -> None:
    """A typo (``/poses``) would wait silently forever: after a few seconds without a publisher,
    say so on stderr, with the topics that do have one (and keep waiting: it may still start)."""
    def check() -> None:
        d = Directory()
        d.records()
        topics = {t: i for t, i in d.topics().items() if i["publishers"]}
        if topic not in topics:
            near = [t for t in topics if t.rstrip("s") == topic.rstrip("s") or t.startswith(topic) or topic.startswith(t)]
            hint = f" — did you mean {near[0]}?" if near else ""
            print(f"warning: no node publishes {topic} yet{hint} (topics with publishers: "
                  f"{', '.join(topics) or 'none'}); still waiting", file=sys.stderr, flush=True)
    node.timer(UNKNOWN_TOPIC_AFTER, check, oneshot=True)


class _Echo(Node):
    def __init__(self, topic: str, count: int, full: bool) -> None:
        super().__init__(name=f"_echo_{os.getpid()}", node_type="echo")
        self.topic, self.count, self.full, self.seen = topic, count, full, 0

    def setup(self) -> None:
        self.subscribe(self.topic, None, self.on_message, queue=100)
        _warn_if_unpublished(self, self.topic)

    def on_message(self, m: messages.Message) -> None:
        print(format_message(m, self.full), flush=True)
        self.seen += 1
        if self.count and self.seen >= self.count:
            self.shutdown(0)


class _Hz(Node):
    """Rates from the publishers' send times (``pub_time`` in each header), so that this process
    being delayed on a busy machine — and catching up in a burst — does not distort them."""

    def __init__(self, topic: str, window: int) -> None:
        super().__init__(name=f"_hz_{os.getpid()}", node_type="hz")
        self.topic, self.window = topic, window
        self.times: list[float] = []
        self.last_receipt = 0.0

    def setup(self) -> None:
        # raw: counting needs no decoding, so hz keeps up with any topic
        self.sub = self.subscribe(self.topic, None, self.on_message, queue=1000, raw=True)
        self.timer(1.0, self.report)
        _warn_if_unpublished(self, self.topic)

    def on_message(self, topic: str, frames) -> None:
        self.last_receipt = time.monotonic()
        self.times.append(read_prefix(frames[1])[2])  # (frames were checked when they were counted)
        del self.times[:-self.window]

    def report(self) -> None:
        t = np.sort(np.asarray(self.times))  # several publishers interleave
        if len(t) < 2 or time.monotonic() - self.last_receipt > 2.0:
            print("no new messages", flush=True)
            return
        dt = np.diff(t)
        print(f"average rate: {1.0 / dt.mean():.3f} Hz\n\tmin: {dt.min():.4f}s max: {dt.max():.4f}s "
              f"std dev: {dt.std():.5f}s window: {len(t)} missed: {self.sub.stats.missed}", flush=True)


def topic_echo(topic: str, count: int = 0, full: bool = False) -> int:
    return _Echo(topic, count, full).run()


def topic_hz(topic: str, window: int = 100) -> int:
    return _Hz(topic, window).run()
