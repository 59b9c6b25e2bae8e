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
  which is why :meth:`nodes.openni2.device.Sensor.close` waits a few frame periods in between.
* Initialisation happens once per process, guarded by a lock, from whichever thread needs it first.
"""

from __future__ import annotations

import atexit
import ctypes.util
import os
import sysconfig
import threading
from pathlib import Path
from types import ModuleType

from nodes.runtime.errors import UserError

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
    """The initialised ``openni.openni2`` bindings module (loads OpenNI2 on first use)."""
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
