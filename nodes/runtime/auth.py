"""Client authentication for CURVE: a ZAP handler with an authorized-keys file.

CURVE alone encrypts, but a CURVE server accepts every client that knows its public key (libzmq
asks a ZAP handler only if one is running). Every process whose node binds CURVE sockets therefore
runs one :class:`Guard` thread (ZAP, RFC 27, on ``inproc://zeromq.zap.01``) that accepts a client
only if its long-term public key is listed in the authorized keys:

* ``DEPTHPUPPET_CURVE_AUTHORIZED=FILE`` — one Z85 public key per line (40 characters, optionally
  followed by a comment, or as ``public: KEY`` so a key file's line can be pasted); lines
  starting with ``#`` are comments. Without it, the one key authorized is the graph key's own (every node holding the
  graph's key file, and only those, may subscribe).
* A client proves it holds the secret of its public key in the CURVE handshake, so a key file
  with the server's public key and a made-up secret gets nowhere.

Refusals are counted (``refused()``: by reason — ``unlisted key`` from ZAP, ``handshake`` for a
client whose handshake failed, e.g. one using a wrong server key) and logged, with the peer's
address, the first few times and then every 100th; a node puts the count in its diagnostics.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
from pathlib import Path

import zmq
from zmq.utils import z85
from zmq.utils.monitor import recv_monitor_message

from nodes.errors import UserError

ZAP_ENDPOINT = "inproc://zeromq.zap.01"
DOMAIN = b"depthpuppet"
_HANDSHAKE_FAILED = (zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL
                     | zmq.EVENT_HANDSHAKE_FAILED_AUTH)

log = logging.getLogger("depthpuppet.auth")
if not log.handlers:
    _h = logging.StreamHandler(sys.stderr)
    _h.setFormatter(logging.Formatter("[auth] %(levelname)s %(message)s"))
    log.addHandler(_h)
    log.propagate = False


def read_authorized_keys(path: str | Path) -> set[bytes]:
    """The Z85 public keys listed in an authorized-keys file (one-line errors naming file:line)."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"{path}: cannot read the authorized keys ({getattr(e, 'strerror', None) or e})") from None
    keys = set()
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):  # (Z85 keys may contain '#': comments are whole lines)
            continue
        if line.startswith("public:"):
            line = line[len("public:"):].strip()
        key = line.split()[0]
        if line.startswith("secret:") or len(key) != 40:
            raise UserError(f"{path}:{number}: expected a 40-character Z85 public key, got {key[:48]!r}")
        try:
            z85.decode(key)
        except (ValueError, KeyError, IndexError):
            raise UserError(f"{path}:{number}: {key!r} is not a Z85 key") from None
        keys.add(key.encode())
    return keys


class Guard:
    """The process's ZAP handler and handshake-failure counter (one per ZeroMQ context)."""

    def __init__(self, ctx: zmq.Context, authorized: set[bytes]) -> None:
        self.ctx = ctx
        self.authorized = set(authorized)
        self.counts: dict[str, int] = {}
        self._lock = threading.Lock()
        self._zap = ctx.socket(zmq.REP)
        self._zap.setsockopt(zmq.LINGER, 0)
        self._zap.bind(ZAP_ENDPOINT)  # before any CURVE server binds: libzmq then always asks
        self._pending: list[zmq.Socket] = []  # monitor sockets handed over to the thread
        self._wake_w = ctx.socket(zmq.PAIR)
        self._wake_r = ctx.socket(zmq.PAIR)
        ep = f"inproc://depthpuppet-auth-wake-{id(self)}"
        self._wake_r.bind(ep)
        self._wake_w.connect(ep)
        self._thread = threading.Thread(target=self._run, name="depthpuppet-zap", daemon=True)
        self._thread.start()

    def watch(self, server: zmq.Socket) -> None:
        """Count the handshakes that fail on ``server`` (a CURVE server socket of this process)."""
        monitor = server.get_monitor_socket(_HANDSHAKE_FAILED)
        with self._lock:
            self._pending.append(monitor)
            self._wake_w.send(b"")

    def refused(self) -> int:
        with self._lock:
            return sum(self.counts.values())

    def _count(self, reason: str, peer: str, detail: str) -> None:
        with self._lock:
            self.counts[reason] = self.counts.get(reason, 0) + 1
            n, of_reason = sum(self.counts.values()), self.counts[reason]
        if of_reason <= 3 or of_reason % 100 == 0:  # the first few of each kind, then a reminder
            log.warning("refused a CURVE client%s: %s (%d refused so far)", f" from {peer}" if peer else "", detail, n)

    def _run(self) -> None:
        poller = zmq.Poller()
        poller.register(self._zap, zmq.POLLIN)
        poller.register(self._wake_r, zmq.POLLIN)
        monitors: set[zmq.Socket] = set()
        while True:
            try:
                events = dict(poller.poll())
            except zmq.ZMQError:  # the context is being terminated
                return
            if self._wake_r in events:
                self._wake_r.recv()
                with self._lock:
                    pending, self._pending = self._pending, []
                for m in pending:
                    monitors.add(m)
                    poller.register(m, zmq.POLLIN)
            if self._zap in events:
                request = self._zap.recv_multipart()
                try:
                    self._answer(request)
                except Exception as e:  # a REP socket must answer, or every later handshake hangs
                    log.error("ZAP handler: %s: %s", type(e).__name__, e)
                    self._zap.send_multipart([b"1.0", request[1] if len(request) > 1 else b"", b"500",
                                              b"internal error", b"", b""])
            for m in [m for m in monitors if m in events]:
                try:
                    event = recv_monitor_message(m)
                except zmq.ZMQError:
                    poller.unregister(m)
                    monitors.discard(m)
                    continue
                if event["event"] == zmq.EVENT_MONITOR_STOPPED:
                    poller.unregister(m)
                    monitors.discard(m)
                    m.close(0)
                elif event["event"] != zmq.EVENT_HANDSHAKE_FAILED_AUTH:  # ZAP refusals are counted below
                    self._count("handshake", "", f"handshake failed on {event.get('endpoint', b'').decode(errors='replace')} "
                                                 f"(wrong server key or not CURVE; error {event.get('value')})")

    def _answer(self, request: list[bytes]) -> None:
        # RFC 27: version, request id, domain, address, identity, mechanism, credentials…
        if len(request) < 6:
            return self._zap.send_multipart([b"1.0", b"", b"500", b"malformed request", b"", b""])
        version, request_id, _domain, address, _identity, mechanism = request[:6]
        peer = address.decode(errors="replace")
        key = z85.encode(request[6]) if mechanism == b"CURVE" and len(request) > 6 and len(request[6]) == 32 else b""
        if key and key in self.authorized:
            return self._zap.send_multipart([version, request_id, b"200", b"OK", key, b""])
        what = f"key {key.decode()[:10]}… is not in the authorized keys" if key else f"mechanism {mechanism.decode(errors='replace')}"
        self._count("unlisted key" if key else "mechanism", peer, what)
        self._zap.send_multipart([version, request_id, b"400", b"not authorized", b"", b""])


_guard: Guard | None = None
_guard_lock = threading.Lock()


def guard(ctx: zmq.Context, graph_public_key: bytes) -> Guard:
    """The process's :class:`Guard` (started on first use) with the keys of
    ``DEPTHPUPPET_CURVE_AUTHORIZED``, or the graph's own public key."""
    global _guard
    with _guard_lock:
        if _guard is None:
            path = os.environ.get("DEPTHPUPPET_CURVE_AUTHORIZED")
            keys = read_authorized_keys(path) if path else {graph_public_key}
            _guard = Guard(ctx, keys)
        return _guard


def refused() -> int | None:
    """Clients refused by this process so far; None when no CURVE server runs here."""
    return _guard.refused() if _guard is not None else None
