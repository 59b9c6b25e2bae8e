"""ZeroMQ sockets of a node: publishers, subscriptions with a queue policy, latched topics.

Each node binds two XPUB sockets, one per queue policy, and registers both endpoints:

* ``reliable`` — send high-water mark ``DEPTHPUPPET_SNDHWM`` (default 200 messages per
  subscriber); for subscriptions with ``queue=N`` (a recorder, the next stage of the pipeline),
  which also set their receive high-water mark to N.
* ``latest`` — send high-water mark 1; for ``queue="latest"`` subscriptions (a viewer), which
  drain everything that has arrived and deliver only the newest message. A slow viewer therefore
  sees fresh frames instead of a growing backlog.

A PUB socket never blocks: when one subscriber's queue is full, messages to *that* subscriber are
dropped and it counts them as missed from the sequence numbers; the publisher and the other
subscribers are unaffected.

**Latched topics.** The XPUB sockets run in verbose mode, so the publisher sees every
subscription as it arrives and re-sends the last message of a latched topic at once. The
subscribers that already had it drop the repeat by its (publisher, sequence number).

**Exposure.** Endpoints are ``ipc://`` files in the graph directory (mode 0700) by default, or
``tcp://127.0.0.1:<random>`` when the path would be too long. ``DEPTHPUPPET_TRANSPORT=tcp`` binds
tcp instead, on ``DEPTHPUPPET_BIND`` (default ``127.0.0.1``); binding anything but loopback
requires CURVE keys (``DEPTHPUPPET_CURVE_KEYS``, made by ``depthpuppet keys generate``) unless
``DEPTHPUPPET_INSECURE=1`` says otherwise on purpose. Every receiving socket has a maximum message
size (``DEPTHPUPPET_MAX_MESSAGE_BYTES``, default 256 MiB) so a rogue peer cannot exhaust memory.
"""

from __future__ import annotations

import os
import time
from collections import deque
from pathlib import Path
from typing import Callable

import numpy as np
import zmq

from messages import DecodeError, Message, decode, encode, read_prefix, topic_frame

from nodes.errors import UserError

POLICIES = ("reliable", "latest")
# plain ints: pyzmq's enum constants cost a conversion on every call in the hot path
_EVENTS, _POLLIN, _SNDMORE, _NOBLOCK = int(zmq.EVENTS), int(zmq.POLLIN), int(zmq.SNDMORE), int(zmq.NOBLOCK)


def _env_int(name: str, default: int) -> int:
    try:
        return int(os.environ.get(name, default))
    except ValueError:
        raise UserError(f"environment variable {name}: expected an integer, got {os.environ[name]!r}") from None


def max_message_bytes() -> int:
    return _env_int("DEPTHPUPPET_MAX_MESSAGE_BYTES", 256 << 20)


def read_curve_keys(path: str) -> tuple[bytes, bytes]:
    """``(public, secret)`` Z85 keys from a key file written by ``depthpuppet keys generate``."""
    p = Path(path)
    try:
        lines = dict(line.split(":", 1) for line in p.read_text().splitlines() if ":" in line)
        public, secret = lines["public"].strip().encode(), lines["secret"].strip().encode()
    except (OSError, KeyError, ValueError):
        raise UserError(f"{path}: expected a CURVE key file with 'public:' and 'secret:' lines "
                        "(make one with 'depthpuppet keys generate FILE')") from None
    if len(public) != 40 or len(secret) != 40:
        raise UserError(f"{path}: CURVE keys must be 40 Z85 characters")
    return public, secret


def write_curve_keys(path: str) -> None:
    public, secret = zmq.curve_keypair()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(f"# depthpuppet graph keys: every node of the graph needs this file\n"
                f"public: {public.decode()}\nsecret: {secret.decode()}\n")


def _curve() -> tuple[bytes, bytes] | None:
    path = os.environ.get("DEPTHPUPPET_CURVE_KEYS")
    return read_curve_keys(path) if path else None


def bind_publisher_sockets(ctx: zmq.Context, graph_dir: Path, name: str, instance: str) -> tuple[list[zmq.Socket], dict[str, str]]:
    """Bind the node's two XPUB sockets; return them and their endpoints by policy."""
    transport = os.environ.get("DEPTHPUPPET_TRANSPORT", "ipc")
    if transport not in ("ipc", "tcp"):
        raise UserError(f"DEPTHPUPPET_TRANSPORT: expected ipc or tcp, got {transport!r}")
    host = os.environ.get("DEPTHPUPPET_BIND", "127.0.0.1")
    curve = _curve()
    loopback = host in ("127.0.0.1", "localhost", "::1") or host.startswith("127.")
    if transport == "tcp" and not loopback and curve is None and os.environ.get("DEPTHPUPPET_INSECURE") != "1":
        raise UserError(f"DEPTHPUPPET_BIND={host}: binding beyond loopback needs CURVE keys "
                        "(DEPTHPUPPET_CURVE_KEYS=FILE) or DEPTHPUPPET_INSECURE=1")
    sockets, endpoints = [], {}
    hwm = {"reliable": _env_int("DEPTHPUPPET_SNDHWM", 200), "latest": 1}
    for policy in POLICIES:
        s = ctx.socket(zmq.XPUB)
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.SNDHWM, hwm[policy])
        s.setsockopt(zmq.XPUB_VERBOSER, 1)
        if curve:
            s.curve_server = True
            s.curve_publickey, s.curve_secretkey = curve
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in name.strip("/"))
        path = graph_dir / "ep" / f"{safe[:24]}-{os.getpid()}-{instance}-{policy[0]}.sock"
        if transport == "ipc" and len(str(path)) < 100:
            s.bind(f"ipc://{path}")
        else:
            s.bind(f"tcp://{host if transport == 'tcp' else '127.0.0.1'}:0")
        ep = s.getsockopt_string(zmq.LAST_ENDPOINT)
        if transport == "tcp" and not loopback:
            advertise = os.environ.get("DEPTHPUPPET_ADVERTISE") or os.uname().nodename
            ep = ep.replace(ep.split("//", 1)[1].rsplit(":", 1)[0], advertise, 1)
        sockets.append(s)
        endpoints[policy] = ep
    return sockets, endpoints


class Stats:
    """Counts and a window of recent latencies for one topic at one end."""

    def __init__(self) -> None:
        self.count = 0      # received (including skipped)
        self.missed = 0     # never arrived: gaps in the sequence numbers
        self.skipped = 0    # arrived but superseded by a newer one ("latest" subscriptions)
        self.rejected = 0   # malformed
        self.disconnects = 0  # connections ZeroMQ dropped (e.g. an oversized message)
        self.times: deque[float] = deque(maxlen=300)
        self.latency: deque[float] = deque(maxlen=300)  # receipt - source stamp, seconds
        self.hop: deque[float] = deque(maxlen=300)      # receipt - publish time, seconds

    def rate(self) -> float:
        t = self.times
        if len(t) < 2 or time.monotonic() - t[-1] > 2.0:
            return 0.0
        return (len(t) - 1) / (t[-1] - t[0]) if t[-1] > t[0] else 0.0

    def summary(self) -> dict:
        out = {"count": self.count, "rate_hz": round(self.rate(), 2)}
        if self.latency or self.hop or self.missed or self.rejected:
            out.update(missed=self.missed, rejected=self.rejected)
        if self.skipped:
            out["skipped"] = self.skipped
        if self.disconnects:
            out["disconnects"] = self.disconnects
        for key, values in (("latency_ms", self.latency), ("hop_ms", self.hop)):
            if values:
                a = np.fromiter(values, float) * 1e3
                out[key] = {"median": round(float(np.median(a)), 3), "p99": round(float(np.percentile(a, 99)), 3)}
        return out


class Publisher:
    """Publishes one topic. ``publish`` is called from the node's loop thread only."""

    def __init__(self, sockets: list[zmq.Socket], topic: str, msg_type: type[Message], latched: bool,
                 publisher_id: int, wildcards: dict[str, int], on_events: Callable[[zmq.Socket], None]) -> None:
        self.topic = topic
        self.type = msg_type
        self.latched = latched
        self.seq = 0
        self.stats = Stats()
        self.subscribers = {p: 0 for p in POLICIES}
        self._sockets = list(zip(POLICIES, sockets))
        self._wildcards = wildcards  # per policy: subscribers to every topic (shared by the node)
        self._on_events = on_events
        self._topic_frame = topic_frame(topic)
        self._publisher_id = publisher_id
        self._last: list | None = None

    @property
    def subscriber_count(self) -> int:
        return sum(self.subscribers.values())

    def publish(self, msg: Message) -> int:
        """Send ``msg`` (its arrays without copying — do not modify them afterwards)."""
        if type(msg) is not self.type:
            raise TypeError(f"{self.topic} carries {self.type.spec.name}, not {type(msg).__name__}")
        self.seq += 1
        now = time.time()
        frames = encode(self._topic_frame, msg, self.seq, now, self._publisher_id)
        msg.seq, msg.pub_time, msg.publisher = self.seq, now, self._publisher_id
        for policy, sock in self._sockets:
            if not (self.subscribers[policy] or self._wildcards[policy]):
                # nobody known at this policy: look at subscriptions that arrived since the loop
                # last did (a node may publish many messages from one callback), else skip
                if sock.getsockopt(_EVENTS) & _POLLIN:
                    self._on_events(sock)
                if not (self.subscribers[policy] or self._wildcards[policy]):
                    continue
            send_frames(sock, frames)
        if self.latched:
            self._last = frames
        self.stats.count += 1
        self.stats.times.append(time.monotonic())
        return self.seq

    def resend_latched(self, socket: zmq.Socket) -> None:
        if self._last is not None:
            send_frames(socket, self._last)


#: receive queue of "latest" subscriptions (messages); see Subscription
LATEST_QUEUE = 64

#: below this size a frame is copied: cheaper than tracking a zero-copy buffer
ZERO_COPY_BYTES = 1 << 16


def send_frames(sock: zmq.Socket, frames: list) -> None:
    """Send a multipart message; large frames (arrays) go without copying."""
    last = len(frames) - 1
    for i, f in enumerate(frames):
        big = isinstance(f, np.ndarray) and f.nbytes >= ZERO_COPY_BYTES
        sock.send(f, _SNDMORE if i < last else 0, copy=not big)


class Subscription:
    """One topic (or ``"*"``, every topic) at one queue policy, on its own SUB socket."""

    def __init__(self, ctx: zmq.Context, topic: str, msg_type: type[Message] | None,
                 callback: Callable, queue: int | str, raw: bool) -> None:
        if queue != "latest" and not (isinstance(queue, int) and queue >= 1):
            raise ValueError(f"queue must be a positive int or 'latest', got {queue!r}")
        self.topic = topic
        self.type = msg_type
        self.callback = callback
        self.raw = raw
        self.policy = "latest" if queue == "latest" else "reliable"
        self.stats = Stats()
        self.last_seq: dict = {}  # publisher (or (topic, publisher) for "*") -> last seq
        self.endpoints: set[str] = set()
        self.last_reject = ""
        self.monitor: zmq.Socket | None = None
        self.sock = ctx.socket(zmq.SUB)
        self.sock.setsockopt(zmq.LINGER, 0)
        # "latest": a roomy receive queue lets ZeroMQ's I/O thread pull everything off the wire
        # at once, so the drain in receive() sees it all and delivers the newest; with a queue of
        # 1 the backlog would wait in the kernel's socket buffers and arrive in order, stale
        self.sock.setsockopt(zmq.RCVHWM, LATEST_QUEUE if queue == "latest" else queue)
        self.sock.setsockopt(zmq.MAXMSGSIZE, max_message_bytes())
        curve = _curve()
        if curve:
            self.sock.curve_serverkey = curve[0]
            self.sock.curve_publickey, self.sock.curve_secretkey = zmq.curve_keypair()
        self.sock.setsockopt(zmq.SUBSCRIBE, b"" if topic == "*" else topic_frame(topic))

    def connect(self, endpoints: set[str]) -> None:
        for ep in endpoints - self.endpoints:
            self.sock.connect(ep)
        for ep in self.endpoints - endpoints:
            try:
                self.sock.disconnect(ep)
            except zmq.ZMQError:
                pass
        self.endpoints = set(endpoints)

    def receive(self, max_messages: int = 64) -> list:
        """Read what has arrived (the newest only, for "latest"); return what to deliver."""
        if self.policy == "latest":
            max_messages = 4 * LATEST_QUEUE
        sock = self.sock
        # called when the poller said readable; after the first read ask EVENTS rather than catch
        # zmq.Again (an exception per wake-up costs more than the read)
        try:
            batch = [sock.recv_multipart(_NOBLOCK, copy=False)]
        except zmq.Again:
            return []
        while len(batch) < max_messages and sock.getsockopt(_EVENTS) & _POLLIN:
            batch.append(sock.recv_multipart(copy=False))
        if self.policy == "latest" and len(batch) > 1:
            for frames in batch[:-1]:
                if self._account(frames):
                    self.stats.skipped += 1
            batch = batch[-1:]
        return batch

    def _account(self, frames) -> bool:
        """Count one message; False if it is a repeat (a latched re-send) or unreadable."""
        try:
            seq, stamp, pub_time, publisher = read_prefix(frames[1]) if len(frames) > 1 else read_prefix(b"")
        except DecodeError as e:
            self.reject(str(e))
            return False
        # sequence numbers count per topic: a subscription to every topic keys them by both
        key = publisher if self.topic != "*" else (bytes(frames[0]), publisher)
        last = self.last_seq.get(key)
        if last is not None:
            if seq <= last:
                return False
            self.stats.missed += seq - last - 1
        self.last_seq[key] = seq
        now = time.time()
        st = self.stats
        st.count += 1
        st.times.append(time.monotonic())
        if stamp == stamp:  # not NaN
            st.latency.append(now - stamp)
        st.hop.append(now - pub_time)
        return True

    def reject(self, reason: str) -> None:
        self.stats.rejected += 1
        self.last_reject = reason

    def decode(self, frames) -> tuple[str, Message] | None:
        """Account for and decode one received message; None if it is dropped."""
        if not self._account(frames):
            return None
        try:
            return decode(frames, self.type)
        except DecodeError as e:
            self.stats.count -= 1
            self.reject(str(e))
            return None


