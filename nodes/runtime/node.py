"""The Node base class: parameters, publishers, subscriptions, timers, logging, clean exit.

A node program subclasses :class:`Node`, declares ``parameters`` and implements ``setup`` (and
optionally ``teardown``). Everything runs on one thread, the node's loop: callbacks, timers and
``publish`` calls. Other threads hand work to the loop with :meth:`Node.call_soon_threadsafe`.
"""

from __future__ import annotations

import heapq
import logging
import os
import random
import resource
import signal
import socket
import sys
import threading
import time
import traceback
from types import MappingProxyType, SimpleNamespace
from typing import Any, Callable

import zmq

import messages
from messages import Message

from . import auth, params as _params
from .discovery import Directory, NodeRecord
from nodes.errors import UserError
from .transport import Publisher, Subscription, bind_publisher_sockets

DIAGNOSTICS_TOPIC = "/diagnostics"
_EVENTS, _POLLIN = int(zmq.EVENTS), int(zmq.POLLIN)


class _Timer:
    __slots__ = ("period", "callback", "due", "cancelled", "oneshot")

    def __init__(self, period: float, callback: Callable[[], Any], oneshot: bool = False) -> None:
        self.period, self.callback, self.cancelled, self.oneshot = period, callback, False, oneshot
        self.due = time.monotonic() + period

    def __lt__(self, other: "_Timer") -> bool:
        return self.due < other.due

    def cancel(self) -> None:
        self.cancelled = True


class _NamePrefix(logging.Formatter):
    def __init__(self, name: str) -> None:
        super().__init__(f"[{name}] %(levelname)s %(message)s")


class Node:
    """Base class of every node. Subclasses set ``parameters`` and implement :meth:`setup`."""

    parameters: list[_params.Parameter] = []
    #: discovery scan period (s): how soon a new publisher is noticed
    DISCOVERY_PERIOD = 0.05
    DIAGNOSTICS_PERIOD = 1.0

    def __init__(self, name: str | None = None, params: dict[str, Any] | None = None,
                 remap: dict[str, str] | None = None, node_type: str | None = None) -> None:
        self.node_type = node_type or type(self).__name__
        self.name = name or self.node_type
        self.params: SimpleNamespace = _params.validate(self.parameters, params or {}, f"node '{self.name}'")
        self.remap = dict(remap or {})
        self.log = logging.getLogger(f"depthpuppet.{self.name}.{id(self)}")
        if not self.log.handlers:
            h = logging.StreamHandler(sys.stderr)
            h.setFormatter(_NamePrefix(self.name))
            self.log.addHandler(h)
            self.log.propagate = False
        self.log.setLevel(os.environ.get("DEPTHPUPPET_LOG_LEVEL", "INFO").upper())
        self.diagnostics_extra: dict[str, Any] = {}
        self.exit_code = 0
        self._ctx = zmq.Context.instance()
        self._dir = Directory()
        self._publisher_id = random.getrandbits(63) | 1
        self._instance = f"{self._publisher_id & 0xFFFFFF:06x}"
        self._pub_sockets, self._endpoints = bind_publisher_sockets(self._ctx, self._dir.root, self.name, self._instance)
        self._publishers: dict[str, Publisher] = {}
        self._subs: list[Subscription] = []
        self._timers: list[_Timer] = []
        self._stop = threading.Event()
        self.ready = threading.Event()  # set once setup() has run and discovery was read
        self._signalled = False
        self._started = time.time()
        self._calls: list[tuple[Callable, tuple]] = []
        self._calls_lock = threading.Lock()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        # Every ZeroMQ socket in the poller costs each wake-up a ZMQ_EVENTS system call (several
        # µs here), so only what must be handled at once is in it: the subscriptions, the wake-up
        # pipe, and the XPUB sockets — not only for subscription events: polling them is what
        # makes ZeroMQ process the subscribers' read acknowledgements promptly, without which a
        # "latest" queue (high-water mark 1) drops the next message. The subscriptions'
        # disconnect monitors are looked at on each discovery scan instead.
        self._poller = zmq.Poller()
        for s in self._pub_sockets:
            self._poller.register(s, zmq.POLLIN)
        self._wake_fd = self._wake_r.fileno()
        self._poller.register(self._wake_fd, zmq.POLLIN)
        self._sub_by_socket: dict[zmq.Socket, Subscription] = {}
        self._wildcards = {"reliable": 0, "latest": 0}
        self._monitors: dict[zmq.Socket, Subscription] = {}
        self._reject_log_time: dict[str, float] = {}
        self._record_dirty = True
        self._diag = None

    # ----------------------------------------------------------------- API for node programs
    def setup(self) -> None:
        """Create publishers, subscriptions and timers. Called once, before the loop starts."""

    def teardown(self) -> None:
        """Release resources. Called once when the node stops."""

    def resolve_topic(self, topic: str) -> str:
        return self.remap.get(topic, topic)

    def publisher(self, topic: str, msg_type: type[Message], latched: bool = False,
                  lossless: bool = False) -> Publisher:
        """A publisher of ``topic``. ``lossless=True``: a send to a full subscriber queue waits
        instead of dropping (back-pressure; ZeroMQ's XPUB_NODROP) — for offline runs that must lose
        nothing. It applies to this node's reliable socket, so to every publisher of the node;
        ``queue="latest"`` subscribers (viewers) are on the other socket and never slow it down."""
        topic = self.resolve_topic(topic)
        if lossless:
            self._pub_sockets[0].setsockopt(zmq.XPUB_NODROP, 1)
        if topic in self._publishers:
            raise ValueError(f"{self.name}: topic {topic} already has a publisher in this node")
        pub = Publisher(self._pub_sockets, topic, msg_type, latched, self._publisher_id, self._wildcards,
                        self._on_subscription_event)
        self._publishers[topic] = pub
        self._record_dirty = True
        return pub

    def subscribe(self, topic: str, msg_type: type[Message] | None, callback: Callable,
                  queue: int | str = 10, raw: bool = False) -> Subscription:
        """Call ``callback(message)`` for each message on ``topic`` (``"*"``: every topic, with
        ``raw=True``). ``queue=N`` keeps up to N messages waiting; ``queue="latest"`` delivers
        only the newest. ``raw=True`` calls ``callback(topic, frames)`` with undecoded frames."""
        if topic != "*":
            topic = self.resolve_topic(topic)
        elif not raw:
            raise ValueError("subscribing to every topic ('*') needs raw=True")
        sub = Subscription(self._ctx, topic, msg_type, callback, queue, raw)
        self._subs.append(sub)
        self._sub_by_socket[sub.sock] = sub
        self._poller.register(sub.sock, zmq.POLLIN)
        # ZeroMQ drops a connection that brought an oversized or undecodable frame stream and
        # does not retry it: watch for that and reconnect, so one bad message costs one message
        # (checked at each discovery scan, not polled: a reconnect waits 0.5 s anyway)
        sub.monitor = sub.sock.get_monitor_socket(zmq.EVENT_DISCONNECTED)
        self._monitors[sub.monitor] = sub
        self._record_dirty = True
        return sub

    def timer(self, period: float, callback: Callable[[], Any], oneshot: bool = False) -> _Timer:
        """Call ``callback()`` every ``period`` seconds (once, after ``period``, if ``oneshot``)."""
        if not period > 0:
            raise ValueError("timer period must be > 0")
        t = _Timer(period, callback, oneshot)
        heapq.heappush(self._timers, t)
        return t

    def call_soon_threadsafe(self, fn: Callable, *args: Any) -> None:
        """Run ``fn(*args)`` on the node's loop thread (from any thread)."""
        with self._calls_lock:
            self._calls.append((fn, args))
        try:
            self._wake_w.send(b"\0")
        except (BlockingIOError, OSError):
            pass

    def shutdown(self, exit_code: int | None = None) -> None:
        """Ask the loop to stop (thread-safe), with ``exit_code`` if given."""
        if exit_code is not None:
            self.exit_code = exit_code
        self._stop.set()
        try:
            self._wake_w.send(b"\0")
        except (BlockingIOError, OSError):
            pass

    def _on_signal(self, *_: Any) -> None:
        # no locks in a signal handler: it may interrupt the main thread inside Event.set()
        # (a second signal during shutdown deadlocked there); the loop picks the flag up
        self._signalled = True
        try:
            self._wake_w.send(b"\0")
        except (BlockingIOError, OSError):
            pass

    @property
    def publishers(self) -> MappingProxyType:
        """This node's publishers by topic (read-only)."""
        return MappingProxyType(self._publishers)

    @property
    def wildcard_subscribers(self) -> int:
        """Subscribers to every topic (``"*"``, e.g. ``bag record -a``) connected to this node."""
        return sum(self._wildcards.values())

    def graph_nodes(self) -> list[NodeRecord]:
        """The running nodes of the graph (their names, types, topics), from discovery."""
        return self._dir.records()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set() or self._signalled

    def now(self) -> float:
        return time.time()

    # ----------------------------------------------------------------- the loop
    def run(self) -> int:
        """Set up, loop until shutdown (SIGINT/SIGTERM in the main thread), tear down."""
        in_main = threading.current_thread() is threading.main_thread()
        if in_main:
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, self._on_signal)
        try:
            self._diag = self.publisher(DIAGNOSTICS_TOPIC, messages.Diagnostics)
            self.setup()
            self.timer(self.DIAGNOSTICS_PERIOD, self._publish_diagnostics)
            self._refresh_discovery(force=True)
            self.ready.set()
            self._loop()
        finally:
            try:
                self.teardown()
            finally:
                self._close()
        return self.exit_code

    def _loop(self) -> None:
        next_scan = 0.0
        while not self.stopping:
            now = time.monotonic()
            if now >= next_scan:
                self._refresh_discovery()
                self._check_unpolled_sockets()
                next_scan = now + self.DISCOVERY_PERIOD
            timeout = next_scan - now
            if self._timers:
                timeout = min(timeout, self._timers[0].due - now)
            events = self._poller.poll(max(0.0, timeout) * 1e3)
            for sock, _ in events:
                sub = self._sub_by_socket.get(sock)
                if sub is not None:
                    self._deliver(sub)
                elif sock == self._wake_fd:
                    self._drain_calls()
                else:
                    self._on_subscription_event(sock)
                if self.stopping:
                    return
            self._run_timers()

    def _run_timers(self) -> None:
        now = time.monotonic()
        while self._timers and self._timers[0].due <= now and not self.stopping:
            t = heapq.heappop(self._timers)
            if t.cancelled:
                continue
            self._guard(t.callback)
            if t.oneshot:
                continue
            # keep the phase: a timer that fell behind skips ahead instead of firing in bursts
            t.due += t.period
            if t.due < now:
                t.due = now + t.period
            heapq.heappush(self._timers, t)

    def _drain_calls(self) -> None:
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass
        with self._calls_lock:
            calls, self._calls = self._calls, []
        for fn, args in calls:
            self._guard(fn, *args)

    def _deliver(self, sub: Subscription) -> None:
        for frames in sub.receive():
            if sub.raw:
                if sub._account(frames):
                    topic = bytes(frames[0].buffer)[:-1].decode(errors="replace")
                    self._guard(sub.callback, topic, frames)
                continue
            decoded = sub.decode(frames)
            if decoded is None:
                if sub.last_reject:
                    self._log_reject(sub)
                continue
            self._guard(sub.callback, decoded[1])

    def _check_unpolled_sockets(self) -> None:
        """Disconnects on the subscriptions: what the poller does not watch."""
        for monitor, sub in self._monitors.items():
            if monitor.getsockopt(_EVENTS) & _POLLIN:
                self._on_disconnect(sub)

    def _on_disconnect(self, sub: Subscription) -> None:
        from zmq.utils.monitor import recv_monitor_message  # imports asyncio: ~0.1 s at every node's start
        while sub.monitor.getsockopt(zmq.EVENTS) & zmq.POLLIN:
            event = recv_monitor_message(sub.monitor)
            endpoint = event.get("endpoint", b"")
            endpoint = endpoint.decode() if isinstance(endpoint, bytes) else str(endpoint)
            if endpoint in sub.endpoints:
                sub.stats.disconnects += 1

                def reconnect(ep: str = endpoint) -> None:
                    if ep in sub.endpoints:  # still published (a dead node leaves discovery)
                        try:
                            sub.sock.disconnect(ep)
                        except zmq.ZMQError:
                            pass
                        sub.sock.connect(ep)
                self.timer(0.5, reconnect, oneshot=True)

    def _log_reject(self, sub: Subscription) -> None:
        now = time.monotonic()
        if now - self._reject_log_time.get(sub.topic, -1e9) > 5.0:
            self._reject_log_time[sub.topic] = now
            self.log.warning("%s: rejected a message (%d so far): %s", sub.topic, sub.stats.rejected, sub.last_reject)
        sub.last_reject = ""

    def _on_subscription_event(self, sock: zmq.Socket) -> None:
        policy = "reliable" if sock is self._pub_sockets[0] else "latest"
        while True:
            try:
                event = sock.recv(zmq.NOBLOCK)
            except zmq.Again:
                return
            if not event:
                continue
            topic = event[1:].rstrip(b"\0").decode(errors="replace")
            pub = self._publishers.get(topic)
            if pub is None:
                if topic == "":  # a subscriber to every topic; give it all latched ones
                    if event[0] == 1:
                        self._wildcards[policy] += 1
                        for p in self._publishers.values():
                            if p.latched:
                                p.resend_latched(sock)
                    elif event[0] == 0:
                        self._wildcards[policy] = max(0, self._wildcards[policy] - 1)
                continue
            if event[0] == 1:
                pub.subscribers[policy] += 1
                if pub.latched:
                    pub.resend_latched(sock)
            elif event[0] == 0:
                pub.subscribers[policy] = max(0, pub.subscribers[policy] - 1)

    def _guard(self, fn: Callable, *args: Any) -> None:
        try:
            fn(*args)
        except UserError as e:
            self.log.error("%s", e)
            self.shutdown(2)
        except Exception:
            self.log.error("error in %s:\n%s", getattr(fn, "__qualname__", fn), traceback.format_exc().rstrip())
            self.diagnostics_extra["callback_errors"] = self.diagnostics_extra.get("callback_errors", 0) + 1

    # ----------------------------------------------------------------- discovery and health
    def _refresh_discovery(self, force: bool = False) -> None:
        if self._record_dirty:
            self._record_dirty = False
            self._dir.write(NodeRecord(
                name=self.name, pid=os.getpid(), instance=self._instance, node_type=self.node_type, endpoints=self._endpoints,
                publishes={t: {"type": p.type.spec.name, "latched": p.latched} for t, p in self._publishers.items()},
                subscribes={s.topic: (s.type.spec.name if s.type else "*") for s in self._subs},
                started=self._started, host=os.uname().nodename))
        if not (self._dir.changed() or force):
            return
        records = self._dir.records()
        peers = {p for p in os.environ.get("DEPTHPUPPET_PEERS", "").split(",") if p}
        for sub in self._subs:
            if sub.topic == "*":
                eps = {r.endpoints[sub.policy] for r in records}
            else:
                eps = {r.endpoints[sub.policy] for r in records if sub.topic in r.publishes}
            sub.connect(eps | peers)

    def _publish_diagnostics(self) -> None:
        ru = resource.getrusage(resource.RUSAGE_SELF)
        stats = {
            "published": {t: p.stats.summary() | {"subscribers": p.subscriber_count}
                          for t, p in self._publishers.items() if t != DIAGNOSTICS_TOPIC},
            "subscribed": {s.topic: s.stats.summary() for s in self._subs},
            "cpu_s": round(ru.ru_utime + ru.ru_stime, 3),
            "rss_mb": round(ru.ru_maxrss / 1024, 1),
            **self.diagnostics_extra,
        }
        if auth.refused() is not None:
            stats["curve_refused"] = auth.refused()
        self._diag.publish(messages.Diagnostics(
            node=self.name, pid=os.getpid(), uptime=time.time() - self._started, stats=stats, stamp=time.time()))

    def _close(self) -> None:
        self._dir.remove(self.name, os.getpid(), self._instance)
        for s in self._subs:
            s.sock.disable_monitor()
            s.monitor.close(0)
            s.sock.close(0)
        for s in self._pub_sockets:
            s.close(linger=300)  # let the last messages (a talker's final ones) leave
        for ep in self._endpoints.values():
            if ep.startswith("ipc://"):
                try:
                    os.unlink(ep[len("ipc://"):])
                except OSError:
                    pass
        self._wake_r.close()
        self._wake_w.close()
