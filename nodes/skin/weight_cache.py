"""A cache of computed bone weights next to the rig, keyed by what they were computed from.

The key is a SHA-256 over the rest mesh (vertices, faces), the bone segments and joint names,
the method and its constants, and ``FORMAT``; any change to one of them misses the cache, so a
stale file is never used. The file is a plain ``.npz`` holding ``key`` and the named arrays
given (e.g. ``indices`` (V,4) int32, ``weights`` (V,4) float32, ``dense`` (V,J) float32, and
the parsed mesh), written atomically.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["weights_key", "load_weights", "save_weights"]

FORMAT = 1


def weights_key(*parts) -> str:
    """Hex digest over arrays (dtype, shape and bytes), bytes, strings and numbers, in order."""
    h = hashlib.sha256(f"depthpuppet-weights-v{FORMAT}".encode())
    for p in parts:
        if isinstance(p, np.ndarray):
            a = np.ascontiguousarray(p)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        elif isinstance(p, (bytes, bytearray)):
            h.update(p)
        else:
            h.update(repr(p).encode())
        h.update(b"\0")
    return h.hexdigest()


def load_weights(path: str | Path, key: str) -> dict | None:
    """The cached arrays if ``path`` exists and was written for ``key``, else None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            return {name: z[name] for name in z.files if name != "key"}
    except (OSError, KeyError, ValueError):
        return None


def save_weights(path: str | Path, key: str, **arrays: np.ndarray) -> Path:
    """Write ``arrays`` under ``key`` atomically (temp file + rename): no reader sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp.npz")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, key=np.array(key), **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path
