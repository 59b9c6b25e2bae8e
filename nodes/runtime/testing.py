"""Helpers for tests: run nodes in threads or processes, observe topics, wait on conditions.

Nothing here fakes the transport: every helper uses real nodes and real ZeroMQ sockets.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
import time
from typing import Any, Callable, Iterator

from messages import Message

from .node import Node


def wait_until(condition: Callable[[], Any], timeout: float = 10.0, interval: float = 0.01,
               message: str = "condition") -> Any:
    """Poll ``condition`` until it returns something truthy; raise TimeoutError after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"{message} not met within {timeout} s")
        time.sleep(interval)


@contextlib.contextmanager
def spin_node(node_or_class: Node | type[Node], **params: Any) -> Iterator[Node]:
    """Run a node's loop in a background thread for the duration of the ``with`` block."""
    node = node_or_class(params=params) if isinstance(node_or_class, type) else node_or_class
    errors: list[BaseException] = []

    def target() -> None:
        try:
            node.run()
        except BaseException as e:  # surfaced in the test thread below
            errors.append(e)

    thread = threading.Thread(target=target, name=f"node-{node.name}", daemon=True)
    thread.start()
    try:
        wait_until(lambda: node.ready.is_set() or errors or not thread.is_alive(), 30, message=f"{node.name} set up")
        if errors:
            raise errors.pop()
        yield node
    finally:
        node.shutdown()
        thread.join(timeout=10.0)
        if thread.is_alive():
            raise RuntimeError(f"node {node.name} did not stop within 10 s")
    if errors:
        raise errors[0]


class _ProbeNode(Node):
    def __init__(self, topic: str, msg_type: type[Message] | None, queue: int | str, raw: bool) -> None:
        super().__init__(name=f"_probe{topic.replace('/', '_')}", node_type="probe")
        self.topic, self.msg_type, self.queue, self.raw = topic, msg_type, queue, raw
        self.received: list = []
        self.cond = threading.Condition()

    def setup(self) -> None:
        self.sub = self.subscribe(self.topic, self.msg_type, self._on, queue=self.queue, raw=self.raw)

    def _on(self, *item: Any) -> None:
        with self.cond:
            self.received.append(item[0] if len(item) == 1 else item)
            self.cond.notify_all()


class TopicProbe:
    """Subscribes to a topic from a background thread and collects what arrives.

    >>> with TopicProbe("/pose", messages.Pose) as probe:
    ...     msgs = probe.wait_for(10, timeout=5.0)
    """

    def __init__(self, topic: str, msg_type: type[Message] | None = None, queue: int | str = 1000,
                 raw: bool = False) -> None:
        self.node = _ProbeNode(topic, msg_type, queue, raw)
        self._cm = spin_node(self.node)

    def __enter__(self) -> "TopicProbe":
        self._cm.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._cm.__exit__(*exc)

    @property
    def received(self) -> list:
        with self.node.cond:
            return list(self.node.received)

    @property
    def stats(self):
        return self.node.sub.stats

    def connected(self) -> bool:
        return bool(self.node.sub.endpoints)

    def wait_connected(self, publishers: int = 1, timeout: float = 10.0) -> None:
        """Wait until the probe has found ``publishers`` publishers of its topic (a publisher that
        starts later is found by discovery within ~50 ms; this waits for that)."""
        wait_until(lambda: len(self.node.sub.endpoints) >= publishers, timeout,
                   message=f"{self.node.topic}: {publishers} publisher(s) found")

    def wait_for(self, n: int, timeout: float = 10.0) -> list:
        deadline = time.monotonic() + timeout
        with self.node.cond:
            while len(self.node.received) < n:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"{self.node.topic}: {len(self.node.received)} of {n} messages "
                                       f"within {timeout} s")
                self.node.cond.wait(left)
            return list(self.node.received)


class _PublisherNode(Node):
    def __init__(self, topic: str, msg_type: type[Message], latched: bool) -> None:
        super().__init__(name=f"_pub{topic.replace('/', '_')}", node_type="test_publisher")
        self.topic, self.msg_type, self.latched = topic, msg_type, latched

    def setup(self) -> None:
        self.pub = self.publisher(self.topic, self.msg_type, latched=self.latched)


class TopicPublisher:
    """Publishes on a topic from a background node; ``publish`` may be called from any thread."""

    def __init__(self, topic: str, msg_type: type[Message], latched: bool = False) -> None:
        self.node = _PublisherNode(topic, msg_type, latched)
        self._cm = spin_node(self.node)

    def __enter__(self) -> "TopicPublisher":
        self._cm.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._cm.__exit__(*exc)

    def publish(self, msg: Message) -> None:
        done = threading.Event()
        self.node.call_soon_threadsafe(lambda: (self.node.pub.publish(msg), done.set()))
        if not done.wait(5.0):
            raise TimeoutError("publish did not run")

    def subscriber_count(self) -> int:
        return self.node.pub.subscriber_count

    def wait_for_subscribers(self, n: int = 1, timeout: float = 10.0) -> None:
        wait_until(lambda: self.node.pub.subscriber_count >= n, timeout, message=f"{n} subscriber(s)")


class Spawned:
    """A real child process with its output captured line by line."""

    def __init__(self, cmd: list[str], env: dict | None = None) -> None:
        self.cmd = cmd
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self.popen = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      text=True, bufsize=1, env=dict(os.environ, PYTHONUNBUFFERED="1", **(env or {})))
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()

    def _pump(self) -> None:
        for line in self.popen.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    @property
    def output(self) -> str:
        with self._lock:
            return "\n".join(self.lines)

    def wait_for_output(self, text: str, timeout: float = 15.0) -> str:
        return wait_until(lambda: text in self.output and self.output, timeout,
                          message=f"{text!r} in output of {' '.join(self.cmd)}")

    def wait(self, timeout: float = 15.0) -> int:
        code = self.popen.wait(timeout)
        self._reader.join(2.0)
        return code

    def kill(self) -> None:
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait()


@contextlib.contextmanager
def spawn(args: list[str], env: dict | None = None) -> Iterator[Spawned]:
    """Start ``depthpuppet ARGS…`` (or any command if ``args[0]`` is a path) as a real process;
    kill it when the block ends."""
    cmd = [sys.executable, "-m", "nodes.cli", *args[1:]] if args and args[0] == "depthpuppet" else args
    p = Spawned(cmd, env)
    try:
        yield p
    finally:
        p.kill()


