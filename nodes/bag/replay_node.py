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
3. *Drain at the end.* What is still queued in ZeroMQ when a process exits is discarded, so at
   the end of the bag the node waits (up to ``drain_timeout``) until the ``/diagnostics`` of
   every node subscribed to its topics count all it published (for a ``*`` subscriber, at least
   as many messages as it published in total).

Stamps are kept as recorded (``restamp: true`` shifts them so that playback starts "now", which
makes end-to-end latency diagnostics read as for a live sensor).
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque

import messages as msg
from nodes.bag.info import bag_info
from nodes.bag.player import PlayItem, play_items, played_span
from nodes.runtime import DIAGNOSTICS_TOPIC, CreditWindow, DeliveryMonitor, Node, Parameter
from nodes.errors import UserError
from nodes.paths import resolve

#: decoded messages the reader thread keeps ready ahead of the loop
READ_AHEAD = 64
#: once the nodes of ``wait_nodes`` are listed, time for them to connect (4 discovery periods)
NODE_SETTLE_S = 0.2
#: the first message is scheduled this long after it is read
START_DELAY_S = 0.05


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
        Parameter("window", int, 16, range=(1, 10000),
                  description="fast mode with pace_on: frames in flight; more than the pipeline holds back (filter lag)"),
        Parameter("ack_timeout", float, 2.0, range=(0.01, 3600.0), description="fast mode: give up on an ack after (s)"),
        Parameter("drain_timeout", float, 10.0, range=(0.0, 3600.0),
                  description="fast mode: at the end, wait up to this long for subscribers to catch up (s)"),
        Parameter("wait_for", list, [], description="topics that need a subscriber before playing starts"),
        Parameter("wait_nodes", list, [], description="nodes (by name) that must be running before playing starts"),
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
            raise UserError(f"{p.bag}: topic {unknown[0]!r} is not in the bag (it has {', '.join(self.info.topics)})")
        # /diagnostics (when a bag was recorded with it) is this node's own health topic: not replayed
        played = [t for t in self.info.topics if (not p.topics or t in p.topics) and t != DIAGNOSTICS_TOPIC]
        # fast: back-pressure instead of drops on the reliable socket (see the module docstring)
        self.pubs = {t: self.publisher(t, msg.TYPES[self.info.topics[t].type_name], latched=self.info.topics[t].latched,
                                       lossless=p.fast)
                     for t in played}
        if p.wait_for:
            self.wait_topics = [self.resolve_topic(t) for t in p.wait_for]
        elif p.fast:
            self.wait_topics = ["/skeleton"] if "/skeleton" in self.pubs else list(self.pubs)
        else:
            self.wait_topics = []
        self.published = 0
        self.ack_timeouts = 0
        self._ready = threading.Event()
        self._queue: deque[PlayItem | None] = deque()   # read ahead by the thread, published by the loop
        self._slots = threading.Semaphore(READ_AHEAD)
        self._timer = None                               # the one-shot timer of the next publish
        self._t_wall0: float | None = None              # monotonic time of bag offset 0
        self._restamp_shift: float | None = None
        self._credit = CreditWindow(p.window, p.ack_timeout) if p.fast and p.pace_on else None
        if not p.fast:
            # the reader thread must not hold the GIL for the default 5 ms when a message is due
            sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        if self._credit is not None:
            self.subscribe(p.pace_on, None, self._on_ack, queue=1000)
        self._nodes_seen: float | None = None
        self._delivery = DeliveryMonitor(self, self.pubs.values()) if p.fast else None
        self._wait_started = time.monotonic()
        self._wait_timer = self.timer(0.01, self._check_ready)
        self._thread = threading.Thread(target=self._read, name="replay-reader", daemon=True)
        self._thread.start()
        first, last, n = played_span(self.info, list(self.pubs), p.start)
        self._span = last - first
        self._bar = None
        if p.progress and sys.stderr.isatty():
            from tqdm import tqdm
            self._bar = tqdm(total=round(self._span, 1), unit="s", desc=self.path.name, leave=False,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]")
        self.log.info("playing %s: %d messages, %.1f s, on %s%s", self.path, n, self._span, ", ".join(self.pubs),
                      " (fast)" if p.fast else f" at rate {p.rate:g}")

    # ----------------------------------------------------------------- loop thread
    def _subscribed(self, topic: str) -> bool:
        pub = self.pubs.get(topic)
        if pub is not None and pub.subscriber_count > 0:
            return True
        # subscribers to every topic ("*", e.g. bag record -a) are counted by the runtime per node
        return self.wildcard_subscribers > 0

    def _missing_nodes(self) -> list[str]:
        """Nodes of ``wait_nodes`` not running yet. Once all are listed, they get
        NODE_SETTLE_S (several discovery periods) to connect to each other."""
        if not self.params.wait_nodes:
            return []
        running = {r.name for r in self.graph_nodes()}
        missing = [f"node {n}" for n in self.params.wait_nodes if n not in running]
        if missing:
            self._nodes_seen = None
            return missing
        if self._nodes_seen is None:
            self._nodes_seen = time.monotonic()
        return [] if time.monotonic() - self._nodes_seen >= NODE_SETTLE_S else ["(connecting)"]

    def _check_ready(self) -> None:
        if self._ready.is_set():
            return
        waited = time.monotonic() - self._wait_started
        missing = [t for t in self.wait_topics if not self._subscribed(t)] + self._missing_nodes()
        if missing and (self.params.wait_timeout == 0 or waited < self.params.wait_timeout):
            return
        if missing:
            self.log.warning("no subscriber on %s after %.1f s; playing anyway", ", ".join(missing), waited)
        self._wait_timer.cancel()
        self._ready.set()

    def _pump(self) -> None:
        """Publish every queued item that is due; arm a one-shot timer for the next one.

        Timing is kept on the loop thread (its poll wakes at the timer's due time), so a message
        goes out without waiting for a second thread to be scheduled."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        p = self.params
        while self._queue and not self.stopping:
            item = self._queue[0]
            if item is None:
                self._queue.popleft()
                self._finished()
                return
            now = time.monotonic()
            if not p.fast:
                if self._t_wall0 is None:
                    # every message, the first too, goes out from the same timer path, so its
                    # wake-up latency is common to all and cancels out of the intervals
                    self._t_wall0 = now + START_DELAY_S - item.offset / p.rate
                    self._epoch0 = time.time() + (self._t_wall0 - now)
                due = self._t_wall0 + item.offset / p.rate
                if due > now:
                    self._timer = self.timer(due - now, self._pump)
                    return
            self._queue.popleft()
            self._slots.release()
            if p.restamp and not p.fast and item.message.stamp == item.message.stamp:
                # one shift for the whole take, fixed when the first message is due (not when it
                # was read): stamps then say when a live sensor would have stamped each frame,
                # and messages recorded together (a skeleton and its label) keep one stamp
                if self._restamp_shift is None:
                    self._restamp_shift = self._epoch0 + item.offset / p.rate - item.message.stamp
                item.message.stamp += self._restamp_shift
            self.pubs[item.topic].publish(item.message)
            self.published += 1
            if self._bar is not None:
                pos = min(max(item.offset - item.repeat * self._span, 0.0), self._bar.total)
                if abs(pos - self._bar.n) >= 0.1 or pos == self._bar.total:
                    self._bar.n = pos
                    self._bar.refresh()
        self.diagnostics_extra["replayed"] = self.published
        if self._credit is not None:
            self.diagnostics_extra["ack_timeouts"] = self.ack_timeouts = self._credit.timeouts

    def _on_ack(self, m: msg.Message) -> None:
        self._credit.ack(m.stamp)
        self.diagnostics_extra["ack_timeouts"] = self.ack_timeouts = self._credit.timeouts

    def _finished(self) -> None:
        if self.params.fast and self.params.drain_timeout > 0:
            self._drain_started = time.monotonic()
            self._drain_timer = self.timer(0.05, self._check_drained)
            return
        self._end()

    def _check_drained(self) -> None:
        behind = self._delivery.behind()
        waited = time.monotonic() - self._drain_started
        if behind and waited < self.params.drain_timeout:
            return
        if behind:
            self.log.warning("after %.1f s, not everything was delivered: %s", waited, ", ".join(behind))
        self._drain_timer.cancel()
        self._end()

    def _end(self) -> None:
        self.log.info("end of bag: %d messages published", self.published)
        if self.params.exit_at_end:
            self.shutdown(0)

    def _raise(self, err: Exception) -> None:
        raise err

    # ----------------------------------------------------------------- reader thread
    def _hand_over(self, item: PlayItem | None) -> bool:
        while not self._slots.acquire(timeout=0.1):
            if self.stopping:
                return False
        self._queue.append(item)
        self.call_soon_threadsafe(self._pump)
        return True

    def _read(self) -> None:
        p = self.params
        while not self._ready.wait(0.05):
            if self.stopping:
                return
        shift = None
        try:
            for item in play_items(self.path, topics=p.topics or list(self.pubs), start=p.start, loop=p.loop,
                                   allow_truncated=p.allow_truncated, info=self.info):
                if self.stopping:
                    return
                if p.restamp and p.fast:  # (in real time, _pump stamps each message when it is due)
                    if shift is None and item.message.stamp == item.message.stamp:
                        shift = time.time() - item.message.stamp
                    item.message.stamp += shift or 0.0
                if (self._credit is not None and not item.latched
                        and not self._credit.acquire(item.message.stamp, lambda: self.stopping)):
                    return
                if not self._hand_over(item):
                    return
            if self._credit is not None:   # the last frames must be acknowledged too
                self._credit.drain(lambda: self.stopping)
                self.ack_timeouts = self._credit.timeouts
            self._hand_over(None)
        except Exception as e:  # a damaged bag discovered mid-play: report it on the loop
            err = e if isinstance(e, UserError) else UserError(f"{self.path}: {type(e).__name__}: {e}")
            self.call_soon_threadsafe(self._raise, err)

    def teardown(self) -> None:
        self.shutdown()  # the reader thread watches `stopping`
        if getattr(self, "_bar", None) is not None:
            self._bar.close()
