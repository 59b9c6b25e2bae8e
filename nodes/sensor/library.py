"""Finding and loading the OpenNI2 runtime (``libOpenNI2``) for the PyPI ``openni`` bindings.

The bindings (``openni`` 2.3.0, ctypes over the OpenNI2 C API) look only for an unversioned
``libOpenNI2.so`` in ``OPENNI2_REDIST64``, ``.``, ``/lib``, ``/usr/lib``, ``/usr/local/lib``.
Debian and Ubuntu ship ``libOpenNI2.so.0`` in the multiarch folder (``/usr/lib/x86_64-linux-gnu``)
and the unversioned name only with ``libopenni2-dev``, so the default ``initialize()`` fails there.
This module searches the places a standard install uses, loads the library itself and hands it to
the bindings. OpenNI2 then finds its drivers on its own: Debian's build reads
``/etc/openni2/OpenNI.ini`` and looks in ``OpenNI2/Drivers`` next to the library; the vendor SDK's
``Redist`` folder has both next to the library.

Two deliberate departures from the bindings' defaults:

* ``oniShutdown`` is never called. OpenNI2 2.2's Dummy driver does not join its frame thread when a
  stream stops, so unloading the drivers right after a stream stopped crashes the process
  (SIGSEGV inside the unloaded driver; reproducible with the bindings' own ``atexit`` handler:
  start and stop a Dummy stream, exit, segfault). The operating system releases everything at exit.
  The same thread outlives a stream destroyed right after ``stop`` and later crashes the process,
  which is why :meth:`nodes.sensor.device.Sensor.close` waits a few frame periods in between.
* Every OpenNI2 call of the process runs on **one long-lived thread** (:func:`call`, :func:`add_poller`).
  OpenNI2 keeps per-thread error buffers and, when a thread it has not seen calls in, purges the
  buffers of threads that ended by probing them with ``pthread_kill(thread, 0)`` — undefined
  behaviour on a finished thread, and a segmentation fault once its stack is unmapped
  (reproduced: readers on short-lived threads, then a call from the main thread). One thread that
  never ends avoids the purge entirely. It is a daemon thread, so it never delays process exit.
"""

from __future__ import annotations

import atexit
import ctypes.util
import logging
import os
import queue
import sysconfig
import threading
from concurrent.futures import Future
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Protocol

from nodes.errors import UserError

LIBRARY_NAMES = ("libOpenNI2.so.0", "libOpenNI2.so")
#: An explicit library file (overrides every search); for unusual installs.
LIBRARY_ENV = "DEPTHPUPPET_OPENNI2_LIBRARY"
INSTALL_HINT = "install it with: sudo apt install libopenni2-0 (Debian/Ubuntu)"

_lock = threading.Lock()
_loaded: Path | None = None


class OpenNIUnavailable(UserError):
    """The OpenNI2 runtime or the ``openni`` bindings cannot be loaded."""


def search_dirs() -> list[Path]:
    """Folders that may hold ``libOpenNI2``, in the order they are tried."""
    dirs = [os.environ.get(v) for v in ("OPENNI2_REDIST64", "OPENNI2_REDIST")]
    multiarch = sysconfig.get_config_var("MULTIARCH") or ""
    for prefix in ("/usr/lib", "/usr/local/lib", "/lib"):
        if multiarch:
            dirs.append(f"{prefix}/{multiarch}")
        dirs.append(prefix)
    dirs.append("/usr/lib64")
    seen, out = set(), []
    for d in dirs:
        if d and d not in seen:
            seen.add(d)
            out.append(Path(d))
    return out


def find_library(dirs: list[Path] | None = None, explicit: str | None = None) -> Path:
    """The OpenNI2 library file to load, or :class:`OpenNIUnavailable` naming where it looked."""
    if explicit is None:
        explicit = os.environ.get(LIBRARY_ENV) or None
    if explicit:
        p = Path(explicit)
        if p.is_file():
            return p
        raise OpenNIUnavailable(f"{LIBRARY_ENV}={explicit}: no such file (expected the path of libOpenNI2.so.0)")
    use_loader_cache = dirs is None
    dirs = search_dirs() if dirs is None else dirs
    for d in dirs:
        for name in LIBRARY_NAMES:
            if (d / name).is_file():
                return d / name
    # Last resort: the dynamic loader's cache (ldconfig), e.g. a prefix listed in ld.so.conf.
    found = ctypes.util.find_library("OpenNI2") if use_loader_cache else None
    if found:
        return Path(found)
    raise OpenNIUnavailable(
        f"OpenNI2 runtime not found (looked for {' or '.join(LIBRARY_NAMES)} in "
        f"{', '.join(str(d) for d in dirs) or 'no folders'}); {INSTALL_HINT}")


def openni2() -> ModuleType:
    """The initialised ``openni.openni2`` bindings module (loads OpenNI2 on first use). Call it, and
    everything it returns, on the OpenNI2 thread only (see :func:`call`)."""
    require_thread()
    return _initialise()


def _initialise() -> ModuleType:
    global _loaded
    try:
        from openni import _openni2 as c_api
        from openni import openni2 as bindings
    except ImportError as e:  # pragma: no cover - the dependency is declared
        raise OpenNIUnavailable(f"the Python OpenNI2 bindings are missing ({e}); pip install openni==2.3.0") from None
    with _lock:
        if bindings.is_initialized():
            return bindings
        if _loaded is None:
            path = find_library()
            try:
                c_api.load_dll(str(path))
            except OSError as e:
                raise OpenNIUnavailable(f"{path}: cannot load the OpenNI2 runtime: {e}; {INSTALL_HINT}") from None
            _loaded = path
            atexit.unregister(bindings.unload)  # see the module docstring: never oniShutdown
        # The bindings skip their own search when told the library is already loaded.
        bindings.loaded_dll_directory = str(_loaded.parent)
        try:
            bindings.initialize()
        except Exception as e:
            raise OpenNIUnavailable(f"{_loaded}: OpenNI2 failed to initialise: {e}") from None
        return bindings


def loaded_library() -> Path | None:
    """The library file in use, once :func:`openni2` has loaded it."""
    return _loaded


# ----------------------------------------------------------------------------- the OpenNI2 thread
POLL = 0.1
_log = logging.getLogger("depthpuppet.openni2")


class Poller(Protocol):
    """Work that lives on the OpenNI2 thread: ``step`` is called over and over (each call should
    return within about ``budget`` seconds); ``step`` returning False, or raising, ends it."""

    def step(self, budget: float) -> bool: ...
    def finish(self) -> None: ...


class _OpenNIThread:
    def __init__(self) -> None:
        self.calls: queue.SimpleQueue = queue.SimpleQueue()
        self.pollers: list[Poller] = []
        self.thread = threading.Thread(target=self._main, name="openni2", daemon=True)
        self.thread.start()

    def _run_call(self, item) -> None:
        fn, args, kwargs, fut = item
        if not fut.set_running_or_notify_cancel():
            return
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as e:
            fut.set_exception(e)

    def _main(self) -> None:
        while True:
            if not self.pollers:
                self._run_call(self.calls.get())
            while True:
                try:
                    self._run_call(self.calls.get_nowait())
                except queue.Empty:
                    break
            budget = POLL / max(1, len(self.pollers))
            for p in list(self.pollers):
                try:
                    keep = p.step(budget)
                except BaseException:  # a poller must not take the thread down with it
                    _log.exception("OpenNI2 poller failed")
                    keep = False
                if not keep:
                    self.pollers.remove(p)
                    try:
                        p.finish()
                    except BaseException:
                        _log.exception("OpenNI2 poller failed to finish")


_thread_lock = threading.Lock()
_worker: _OpenNIThread | None = None


def _the_thread() -> _OpenNIThread:
    global _worker
    with _thread_lock:
        if _worker is None:
            _worker = _OpenNIThread()
        return _worker


def on_thread() -> bool:
    """Whether the caller is the OpenNI2 thread."""
    return _worker is not None and threading.current_thread() is _worker.thread


def require_thread() -> None:
    if not on_thread():
        raise RuntimeError("OpenNI2 called outside the OpenNI2 thread; use nodes.sensor.library.call")


def call(fn: Callable[..., Any], *args: Any, timeout: float | None = None, **kwargs: Any) -> Any:
    """Run ``fn(*args, **kwargs)`` on the OpenNI2 thread and return its result (or raise its
    exception). Called from the OpenNI2 thread itself, it just calls ``fn``."""
    if on_thread():
        return fn(*args, **kwargs)
    fut: Future = Future()
    _the_thread().calls.put((fn, args, kwargs, fut))
    return fut.result(timeout)


def add_poller(poller: Poller) -> None:
    """Start calling ``poller.step`` on the OpenNI2 thread (thread-safe)."""
    call(_the_thread().pollers.append, poller)
