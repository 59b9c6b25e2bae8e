"""The reader thread: every OpenNI2 (and NiTE2) call of a sensor node happens here.

It opens the source, reads with short timeouts (so a stop request is seen within ~0.1 s), hands
each batch of frames to a callback, notices a silent live device (unplugged) and reopens it every
``retry`` seconds until it is back, and reports the end of a recording. The node's loop thread
never blocks on OpenNI2: the callbacks it passes post work with ``Node.call_soon_threadsafe``.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable, Protocol

from nodes.runtime.errors import UserError

from .device import LIVE_SILENCE

#: A recording that delivers nothing for this long is reported as stalled (s).
FILE_SILENCE = 3.0
POLL = 0.1


class Source(Protocol):
    is_file: bool

    def open(self) -> None: ...
    def read(self, timeout: float) -> list: ...
    def at_end(self) -> bool: ...
    def close(self) -> None: ...


class SensorReader:
    """Runs a :class:`Source` on its own daemon thread."""

    def __init__(self, source: Source, label: str, on_items: Callable[[list], None],
                 on_end: Callable[[], None], on_fatal: Callable[[UserError], None],
                 log: logging.Logger, silence: float = LIVE_SILENCE, retry: float = 1.0,
                 on_reopen: Callable[[], None] = lambda: None) -> None:
        self.source, self.label = source, label
        self.on_reopen = on_reopen
        self.on_items, self.on_end, self.on_fatal, self.log = on_items, on_end, on_fatal, log
        self.silence, self.retry = silence, retry
        self.reconnects = 0
        self._stop = threading.Event()
        self._opened = threading.Event()
        self._open_error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"openni2-reader:{label}", daemon=True)

    def start(self, timeout: float = 15.0) -> None:
        """Start the thread and wait for the source to open; raise what opening raised."""
        self._thread.start()
        if not self._opened.wait(timeout):
            self._stop.set()
            raise UserError(f"{self.label}: OpenNI2 did not open the device within {timeout:.0f} s")
        if self._open_error is not None:
            raise self._open_error

    def stop(self, timeout: float = 2.0) -> bool:
        """Ask the thread to close the source and end; True if it ended within ``timeout``."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        return not self._thread.is_alive()

    @property
    def started(self) -> bool:
        return self._thread.ident is not None

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def _run(self) -> None:
        try:
            self.source.open()
        except BaseException as e:  # handed to start(), which raises it in the caller's thread
            self._open_error = e if isinstance(e, UserError) else UserError(f"{self.label}: cannot open: {e}")
            self._opened.set()
            return
        self._opened.set()
        try:
            self._read_loop()
        except UserError as e:
            self.on_fatal(e)
        except Exception as e:  # a bug or a library failure: report it, never die silently
            self.log.exception("reader thread failed")
            self.on_fatal(UserError(f"{self.label}: reading failed: {e}"))
        finally:
            self.source.close()

    def _read_loop(self) -> None:
        last_frame = time.monotonic()
        while not self._stop.is_set():
            items = self.source.read(POLL)
            now = time.monotonic()
            if items:
                last_frame = now
                self.on_items(items)
                if self.source.at_end():
                    self.on_end()
                    return
                continue
            quiet = now - last_frame
            if self.source.is_file:
                if quiet > FILE_SILENCE:
                    raise UserError(f"{self.label}: the recording delivered no frame for {FILE_SILENCE:.0f} s")
            elif quiet > self.silence:
                self.log.warning("%s: no frame for %.1f s (unplugged?); reconnecting every %.1f s",
                                 self.label, quiet, self.retry)
                if not self._reconnect():
                    return
                last_frame = time.monotonic()

    def _reconnect(self) -> bool:
        self.source.close()
        attempt = 0
        while not self._stop.wait(self.retry if attempt else 0.0):
            attempt += 1
            try:
                self.source.open()
            except UserError as e:
                if attempt == 1:
                    self.log.warning("%s: reconnect failed (%s); still trying", self.label, e)
                continue
            self.reconnects += 1
            self.on_reopen()
            self.log.info("%s: reconnected after %d attempt(s)", self.label, attempt)
            return True
        return False
