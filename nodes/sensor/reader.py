"""The reader: a sensor node's OpenNI2 (and NiTE2) work, run on the process's OpenNI2 thread.

It opens the source, reads with short timeouts (so a stop request is seen within ~0.1 s), hands
each batch of frames to a callback, notices a silent live device (unplugged) and reopens it every
``retry`` seconds until it is back, and reports the end of a recording. It runs as a
:class:`~nodes.sensor.library.Poller` on the single OpenNI2 thread (see ``library``); the node's
loop thread never blocks on OpenNI2: the callbacks it passes post work with
``Node.call_soon_threadsafe``.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable, Protocol

from nodes.errors import UserError

from . import library
from .device import LIVE_SILENCE

#: A recording that delivers nothing for this long is reported as stalled (s).
FILE_SILENCE = 3.0


class Source(Protocol):
    is_file: bool

    def open(self) -> None: ...
    def read(self, timeout: float) -> list: ...
    def at_end(self) -> bool: ...
    def close(self) -> None: ...


class SensorReader:
    """Runs a :class:`Source` on the OpenNI2 thread until stopped, ended or failed."""

    def __init__(self, source: Source, label: str, on_items: Callable[[list], None],
                 on_end: Callable[[], None], on_fatal: Callable[[UserError], None],
                 log: logging.Logger, silence: float = LIVE_SILENCE, retry: float = 1.0,
                 on_reopen: Callable[[], None] = lambda: None) -> None:
        self.source, self.label = source, label
        self.on_items, self.on_end, self.on_fatal, self.on_reopen = on_items, on_end, on_fatal, on_reopen
        self.log, self.silence, self.retry = log, silence, retry
        self.reconnects = 0
        self._stop = threading.Event()
        self._finished = threading.Event()
        self._started = False
        self._last_frame = 0.0
        self._reconnecting = False
        self._attempts = 0
        self._next_attempt = 0.0

    def start(self, timeout: float = 15.0) -> None:
        """Open the source on the OpenNI2 thread (raising what opening raised), then read it there."""
        try:
            library.call(self.source.open, timeout=timeout)
        except TimeoutError:
            raise UserError(f"{self.label}: OpenNI2 did not open the device within {timeout:.0f} s") from None
        except UserError:
            raise
        except Exception as e:
            raise UserError(f"{self.label}: cannot open: {e}") from None
        self._last_frame = time.monotonic()
        self._started = True
        library.add_poller(self)

    def stop(self, timeout: float = 2.0) -> bool:
        """Ask the reader to close the source and end; True if it ended within ``timeout``."""
        self._stop.set()
        if not self._started or library.on_thread():
            return self._finished.is_set() or not self._started
        return self._finished.wait(timeout)

    @property
    def started(self) -> bool:
        return self._started

    @property
    def alive(self) -> bool:
        return self._started and not self._finished.is_set()

    # ------------------------------------------------------------------ on the OpenNI2 thread
    def step(self, budget: float) -> bool:
        if self._stop.is_set():
            return False
        try:
            return self._reconnect_step(budget) if self._reconnecting else self._read_step(budget)
        except UserError as e:
            self.on_fatal(e)
        except Exception as e:  # a bug or a library failure: report it, never die silently
            self.log.exception("OpenNI2 reader failed")
            self.on_fatal(UserError(f"{self.label}: reading failed: {e}"))
        return False

    def finish(self) -> None:
        try:
            if not self._reconnecting:
                self.source.close()
        finally:
            self._finished.set()

    def _read_step(self, budget: float) -> bool:
        items = self.source.read(budget)
        now = time.monotonic()
        if items:
            self._last_frame = now
            self.on_items(items)
            if self.source.at_end():
                self.on_end()
                return False
            return True
        quiet = now - self._last_frame
        if self.source.is_file:
            if quiet > FILE_SILENCE:
                raise UserError(f"{self.label}: the recording delivered no frame for {FILE_SILENCE:.0f} s")
        elif quiet > self.silence:
            self.log.warning("%s: no frame for %.1f s (unplugged?); reconnecting every %.1f s",
                             self.label, quiet, self.retry)
            self.source.close()
            self._reconnecting, self._attempts, self._next_attempt = True, 0, now
        return True

    def _reconnect_step(self, budget: float) -> bool:
        now = time.monotonic()
        if now < self._next_attempt:
            time.sleep(min(budget, self._next_attempt - now))
            return True
        self._attempts += 1
        try:
            self.source.open()
        except UserError as e:
            if self._attempts == 1:
                self.log.warning("%s: reconnect failed (%s); still trying", self.label, e)
            self._next_attempt = time.monotonic() + self.retry
            return True
        self._reconnecting = False
        self._last_frame = time.monotonic()
        self.reconnects += 1
        self.on_reopen()
        self.log.info("%s: reconnected after %d attempt(s)", self.label, self._attempts)
        return True
