"""The ``replay`` node: play a bag into the graph in place of the sensor (``bag play`` runs it).

It publishes every recorded topic under its own name and type (latched topics latched, so late
joiners get them), with the recorded timing divided by ``rate``; ``start``, ``topics`` and
``loop`` as in :mod:`nodes.bag.player`. At the end of the bag it exits (status 0) unless
``exit_at_end`` is false. A progress bar goes to the terminal (stderr) when it is one.

**Fast mode** (``fast: true``) is for offline processing: as fast as the graph consumes, without
loss. ZeroMQ PUB sockets drop messages for a subscriber whose queue is full, so speed alone would
lose data; two mechanisms prevent it:

1. *Back-pressure to direct subscribers.* Before playing, the node waits until the topics in
   ``wait_for`` have subscribers (default ``/skeleton`` if the bag has it, else every topic;
   ``wait_timeout`` bounds the wait). Then its reliable socket is switched to ZeroMQ's
   ``XPUB_NODROP``: a send to a full subscriber queue *waits* instead of dropping, so the replay
   runs exactly at the pace of its slowest direct subscriber (a recorder, the retarget node).
   Subscribers with ``queue="latest"`` (viewers) are on the other socket and still get only the
   newest frame — they never slow it down.
2. *End-to-end pacing* (``pace_on: TOPIC``) for a pipeline, where a middle node could still drop
   towards the next one: every node propagates the source stamp, so a message on ``TOPIC`` (the
   last stage's output, e.g. ``/mesh`` or ``/pose``) with stamp s acknowledges every source frame
   stamped ≤ s. At most ``window`` source frames (distinct stamps) are in flight; if no
   acknowledgement comes for ``ack_timeout`` seconds (the pipeline dropped a frame on purpose,
   e.g. a filter that rejects it without output), the oldest is given up and counted in the
   ``ack_timeouts`` diagnostic, so a replay never hangs.

Stamps are kept as recorded (``restamp: true`` shifts them so that playback starts "now", which
makes end-to-end latency diagnostics read as for a live sensor).
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque

import zmq

import messages as msg
from nodes.bag.info import bag_info
from nodes.bag.player import PlayItem, play_items, played_span
from nodes.runtime import Node, Parameter
from nodes.runtime.discovery import Directory
from nodes.runtime.paths import resolve

#: how long a subscriber to every topic ("*", e.g. ``bag record -a``) must have been listed in
#: the discovery directory before it counts as connected (it connects on its next scan).
WILDCARD_SETTLE_S = 0.3


class ReplayNode(Node):
    """Play an MCAP bag into the graph: the sensor's topics with the recorded timing."""

    parameters = [
        Parameter("bag", str, description="bag file (.mcap) to play"),
        Parameter("rate", float, 1.0, range=(1e-3, 1e3), description="speed factor (2.0 = twice as fast)"),
        Parameter("loop", bool, False, description="play again from the start at the end"),
        Parameter("start", float, 0.0, range=(0.0, 1e9), description="skip the first START seconds"),
        Parameter("topics", list, [], description="topics to play; empty = all"),
        Parameter("fast", bool, False, description="as fast as the graph consumes, without loss"),
        Parameter("pace_on", str, "", description="fast mode: topic whose stamps acknowledge consumed frames"),
        Parameter("window", int, 4, range=(1, 10000), description="fast mode with pace_on: frames in flight"),
        Parameter("ack_timeout", float, 2.0, range=(0.01, 3600.0), description="fast mode: give up on an ack after (s)"),
        Parameter("wait_for", list, [], description="topics that need a subscriber before playing starts"),
        Parameter("wait_timeout", float, 10.0, range=(0.0, 3600.0), description="start anyway after (s)"),
        Parameter("restamp", bool, False, description="shift stamps so that playback starts now"),
        Parameter("exit_at_end", bool, True, description="exit when the bag is done"),
        Parameter("progress", bool, True, description="progress bar on stderr when it is a terminal"),
        Parameter("allow_truncated", bool, False, description="play a damaged bag up to the damage"),
    ]

    def setup(self) -> None:
        p = self.params
        self.path = resolve(p.bag, "bag")
        self.info = bag_info(self.path, allow_truncated=p.allow_truncated)
        unknown = [t for t in p.topics if t not in self.info.topics]
        if unknown:
            from nodes.runtime.errors import UserError
            raise UserError(f"{p.bag}: topic {unknown[0]!r} is not in the bag (it has {', '.join(self.info.topics)})")
        played = [t for t in self.info.topics if not p.topics or t in p.topics]
        self.pubs = {t: self.publisher(t, msg.TYPES[self.info.topics[t].type_name], latched=self.info.topics[t].latched)
                     for t in played}
        if p.wait_for:
            self.wait_topics = [self.resolve_topic(t) for t in p.wait_for]
        elif p.fast:
            self.wait_topics = ["/skeleton"] if "/skeleton" in self.pubs else list(self.pubs)
        else:
            self.wait_topics = []
        self._directory = Directory()
        self._wildcard_seen: dict[str, float] = {}
        self._ready = threading.Event()
        self._pending = threading.Semaphore(256)      # items handed to the loop, not yet published
        self._in_flight: deque[float] = deque()       # fast mode with pace_on: unacknowledged stamps
        self._credit = threading.Condition()
        self._last_ack = time.monotonic()
        self.published = 0
        self.ack_timeouts = 0
        self._stamp_shift = 0.0
        if p.fast:
            # back-pressure instead of drops on the reliable socket (see the module docstring)
            self._pub_sockets[0].setsockopt(zmq.XPUB_NODROP, 1)
        if p.pace_on:
            self.subscribe(p.pace_on, None, self._on_ack, queue=1000)
        self._wait_started = time.monotonic()
        self._wait_timer = self.timer(0.01, self._check_ready)
        self._thread = threading.Thread(target=self._play, name="replay-reader", daemon=True)
        self._thread.start()
        first, last, n = played_span(self.info, p.topics, p.start)
        self.log.info("playing %s: %d messages, %.1f s, on %s%s", self.path, n, last - first, ", ".join(self.pubs),
                      " (fast)" if p.fast else f" at rate {p.rate:g}")

    # ----------------------------------------------------------------- loop thread
    def _subscribed(self, topic: str) -> bool:
        pub = self.pubs.get(topic)
        if pub is not None and pub.subscriber_count > 0:
            return True
        now = time.monotonic()
        for r in self._directory.records():
            if r.subscribes.get("*") is not None and r.name != self.name:
                seen = self._wildcard_seen.setdefault(r.instance, now)
                if now - seen >= WILDCARD_SETTLE_S:
                    return True
        return False

    def _check_ready(self) -> None:
        if self._ready.is_set():
            return
        waited = time.monotonic() - self._wait_started
        missing = [t for t in self.wait_topics if not self._subscribed(t)]
        if missing and (self.params.wait_timeout == 0 or waited < self.params.wait_timeout):
            return
        if missing:
            self.log.warning("no subscriber on %s after %.1f s; playing anyway", ", ".join(missing), waited)
        self._wait_timer.cancel()
        self._ready.set()

    def _publish(self, item: PlayItem) -> None:
        self._pending.release()
        self.pubs[item.topic].publish(item.message)
        self.published += 1
        self.diagnostics_extra["replayed"] = self.published

    def _on_ack(self, m: msg.Message) -> None:
        with self._credit:
            while self._in_flight and self._in_flight[0] <= m.stamp:
                self._in_flight.popleft()
            self._last_ack = time.monotonic()
            self._credit.notify_all()

    def _finished(self) -> None:
        self.log.info("end of bag: %d messages published", self.published)
        if self.params.exit_at_end:
            self.shutdown(0)

    # ----------------------------------------------------------------- reader thread
    def _wait_for_credit(self, stamp: float) -> bool:
        """Fast mode with pace_on: block until fewer than ``window`` frames are unacknowledged."""
        with self._credit:
            if self._in_flight and self._in_flight[-1] == stamp:
                return True  # another topic of a frame already in flight
            while len(self._in_flight) >= self.params.window and not self.stopping:
                if time.monotonic() - self._last_ack > self.params.ack_timeout:
                    self._in_flight.popleft()
                    self.ack_timeouts += 1
                    self._last_ack = time.monotonic()
                    self.diagnostics_extra["ack_timeouts"] = self.ack_timeouts
                    continue
                self._credit.wait(0.05)
            self._in_flight.append(stamp)
        return not self.stopping

    def _play(self) -> None:
        p = self.params
        while not self._ready.wait(0.05):
            if self.stopping:
                return
        bar = None
        try:
            first, last, n = played_span(self.info, p.topics, p.start)
            if p.progress and sys.stderr.isatty():
                from tqdm import tqdm
                bar = tqdm(total=round(last - first, 1), unit="s", desc=self.path.name, leave=False,
                           bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]")
            t_wall0 = time.monotonic()
            shown = 0.0
            for item in play_items(self.path, topics=p.topics or None, start=p.start, loop=p.loop,
                                   allow_truncated=p.allow_truncated, info=self.info):
                if self.stopping:
                    return
                if p.restamp:
                    if not self._stamp_shift and item.message.stamp == item.message.stamp:
                        self._stamp_shift = time.time() - item.message.stamp
                    item.message.stamp += self._stamp_shift
                if p.fast:
                    if p.pace_on and not item.latched and not self._wait_for_credit(item.message.stamp):
                        return
                else:
                    delay = t_wall0 + item.offset / p.rate - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
                        if self.stopping:
                            return
                while not self._pending.acquire(timeout=0.1):
                    if self.stopping:
                        return
                self.call_soon_threadsafe(self._publish, item)
                if bar is not None:
                    pos = item.offset - item.repeat * (last - first)
                    if pos - shown >= 0.1 or pos < shown:
                        bar.n = min(max(pos, 0.0), bar.total)
                        bar.refresh()
                        shown = pos
            # everything handed over: wait until the loop has published it
            for _ in range(256):
                while not self._pending.acquire(timeout=0.1):
                    if self.stopping:
                        return
            self.call_soon_threadsafe(self._finished)
        except Exception as e:  # a damaged bag discovered mid-play: report it on the loop
            from nodes.runtime.errors import UserError
            err = e if isinstance(e, UserError) else UserError(f"{self.path}: {type(e).__name__}: {e}")
            self.call_soon_threadsafe(self._raise, err)
        finally:
            if bar is not None:
                bar.close()

    def _raise(self, err: Exception) -> None:
        raise err

    def teardown(self) -> None:
        self._stop.set()
