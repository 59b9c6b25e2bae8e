"""Discovery by topic name: a per-user directory of node records, no broker, no network traffic.

Every node process writes one JSON record ``<graph dir>/nodes/<name>.<pid>.json`` saying which
endpoints it binds and which topics it publishes and subscribes. A subscriber looks up the
endpoints of every node that publishes its topic and connects its SUB socket to each of them
directly — messages never pass through a forwarder. Processes that attach later (``topic echo``,
a recorder) just read the directory; nothing already running is restarted or told.

* The directory is ``$DEPTHPUPPET_GRAPH_DIR`` if set, else
  ``$XDG_RUNTIME_DIR/depthpuppet/<domain>`` (or ``/tmp/depthpuppet-<uid>/<domain>``), where the
  domain is ``$DEPTHPUPPET_DOMAIN`` (default ``default``) — separate graphs on one machine, like
  ``ROS_DOMAIN_ID``. It is created with mode 0700: other users can neither read it nor connect to
  the ``ipc://`` endpoints inside it.
* **Checked like ``~/.ssh``.** Every folder of the path that depthpuppet creates (the base, the
  domain, ``nodes/``, ``ep/``) must be a real folder owned by the user and writable by no one
  else; one created by another user, a symlink, or a group/world-writable one is refused with a
  one-line error (another user could otherwise read the graph, inject messages or delete a
  node's record). A folder of the user's own that others can only read is tightened to 0700.
* A domain is 1–64 letters, digits, ``.``, ``_`` or ``-``; endpoint paths that would pass the
  socket-path limit go to a short per-user folder instead, never silently to tcp.
* Records are written atomically (write a temporary file, rename). Readers notice changes from
  the directory's modification time, so a scan costs one ``stat`` when nothing changed.
* A record whose process is gone (crashed, SIGKILLed) is ignored and removed by the next reader.
* Across hosts: a node started with ``DEPTHPUPPET_PEERS=tcp://host:port,…`` also connects every
  subscription to those endpoints (see :mod:`nodes.runtime.transport` for binding on tcp and CURVE).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from nodes.errors import UserError

_DOMAIN = re.compile(r"[A-Za-z0-9_.-]{1,64}")
#: longest ipc:// path (sun_path holds 108 bytes with the terminating NUL)
MAX_IPC_PATH = 107


def private_dir(path: Path, follow: bool = False) -> Path:
    """Create ``path`` (mode 0700) or check the existing one: a folder (not a symlink, unless
    ``follow``) owned by this user and writable by no one else. Refuses anything else."""
    try:
        path.mkdir(mode=0o700)
    except FileExistsError:
        pass
    except OSError as e:
        raise UserError(f"{path}: cannot create the graph folder ({e.strerror})") from None
    st = os.stat(path) if follow else os.lstat(path)
    why = None
    if not stat.S_ISDIR(st.st_mode):
        why = "a symlink" if stat.S_ISLNK(st.st_mode) else "not a folder"
    elif st.st_uid != os.getuid():
        why = f"owned by uid {st.st_uid}, not by you (uid {os.getuid()})"
    elif st.st_mode & 0o022:
        why = f"mode {stat.S_IMODE(st.st_mode):04o}: others may write into it"
    if why:
        raise UserError(f"{path}: refusing to use this graph folder: {why} (another user could read "
                        "the graph or inject into it); remove it, or set DEPTHPUPPET_GRAPH_DIR to a folder of your own")
    if stat.S_IMODE(st.st_mode) & 0o077:
        os.chmod(path, 0o700)  # ours and not writable by others: close it to readers too
    return path


def _base() -> Path:
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    return Path(runtime) / "depthpuppet" if runtime else Path(tempfile.gettempdir()) / f"depthpuppet-{os.getuid()}"


def graph_dir() -> Path:
    env = os.environ.get("DEPTHPUPPET_GRAPH_DIR")
    if env:
        d = Path(env)
        if not d.parent.exists():  # a folder of the user's choosing: create its parents, private too
            try:
                d.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
            except OSError as e:
                raise UserError(f"{d}: cannot create the graph folder ({e.strerror})") from None
        d = private_dir(d, follow=True)
    else:
        domain = os.environ.get("DEPTHPUPPET_DOMAIN") or "default"
        if not _DOMAIN.fullmatch(domain) or domain in (".", ".."):
            raise UserError(f"DEPTHPUPPET_DOMAIN={domain[:80]!r}: expected 1-64 letters, digits, '.', '_' or '-'")
        d = private_dir(private_dir(_base()) / domain)
    private_dir(d / "nodes")
    private_dir(d / "ep")
    return d


def endpoint_dir(graph: Path, longest_name: int = 40) -> Path:
    """Where a node binds its ``ipc://`` sockets: ``<graph>/ep``, or, when paths there would pass
    the socket-path limit, a short per-user folder named for the graph (never tcp in silence)."""
    ep = graph / "ep"
    if len(str(ep)) + 1 + longest_name <= MAX_IPC_PATH:
        return ep
    short = private_dir(Path(tempfile.gettempdir()) / f"depthpuppet-{os.getuid()}")
    d = private_dir(short / f"ep-{hashlib.sha256(str(graph.resolve()).encode()).hexdigest()[:12]}")
    if len(str(d)) + 1 + longest_name > MAX_IPC_PATH:
        raise UserError(f"{d}: ipc socket paths would be longer than {MAX_IPC_PATH} bytes; "
                        "set TMPDIR to a shorter folder, or DEPTHPUPPET_TRANSPORT=tcp")
    return d


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@dataclass
class NodeRecord:
    name: str
    pid: int
    instance: str                             # tells apart nodes of one name in one process
    node_type: str
    endpoints: dict[str, str]                 # policy ("reliable" | "latest") -> endpoint
    publishes: dict[str, dict] = field(default_factory=dict)   # topic -> {"type", "latched"}
    subscribes: dict[str, str] = field(default_factory=dict)   # topic -> type name or "*"
    started: float = 0.0
    host: str = ""

    def to_json(self) -> dict:
        return self.__dict__.copy()

    @classmethod
    def from_json(cls, d: dict) -> "NodeRecord":
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


class Directory:
    """Reads and writes the node records of one graph directory."""

    def __init__(self, root: Path | None = None) -> None:
        self.root = root or graph_dir()
        self.nodes_dir = self.root / "nodes"
        self._mtime = -1
        self._records: list[NodeRecord] = []

    def record_path(self, name: str, pid: int, instance: str) -> Path:
        return self.nodes_dir / f"{name.strip('/').replace('/', '_')}.{pid}.{instance}.json"

    def write(self, rec: NodeRecord) -> None:
        path = self.record_path(rec.name, rec.pid, rec.instance)
        fd, tmp = tempfile.mkstemp(dir=self.nodes_dir, prefix=".tmp-")
        with os.fdopen(fd, "w") as f:
            json.dump(rec.to_json(), f)
        os.replace(tmp, path)

    def remove(self, name: str, pid: int, instance: str) -> None:
        try:
            self.record_path(name, pid, instance).unlink()
        except FileNotFoundError:
            pass

    def changed(self) -> bool:
        try:
            m = os.stat(self.nodes_dir).st_mtime_ns
        except FileNotFoundError:
            return False
        if m != self._mtime:
            self._mtime = m
            return True
        return False

    def records(self, refresh: bool = True) -> list[NodeRecord]:
        """Records of live nodes; stale ones (process gone) are deleted on the way."""
        if refresh or self._mtime < 0:
            out = []
            for p in self.nodes_dir.glob("*.json"):
                try:
                    rec = NodeRecord.from_json(json.loads(p.read_text()))
                except (OSError, ValueError, TypeError):
                    continue
                if not pid_alive(rec.pid):
                    # its sockets too: a SIGKILLed node cannot unlink its ipc files itself
                    for ep in list(rec.endpoints.values()) if isinstance(rec.endpoints, dict) else []:
                        sock = Path(ep[len("ipc://"):]) if isinstance(ep, str) and ep.startswith("ipc://") else None
                        if sock and sock.suffix == ".sock" and (sock.parent.name == "ep" or sock.parent.name.startswith("ep-")):
                            try:
                                sock.unlink()
                            except OSError:
                                pass
                    try:
                        p.unlink()
                    except OSError:
                        pass
                    continue
                out.append(rec)
            self._records = sorted(out, key=lambda r: (r.name, r.pid))
        return self._records


    def topics(self) -> dict[str, dict]:
        """topic -> {"type", "latched", "publishers": [...], "subscribers": [...]}"""
        out: dict[str, dict] = {}
        for r in self._records:
            for t, info in r.publishes.items():
                e = out.setdefault(t, {"type": info["type"], "latched": info.get("latched", False),
                                       "publishers": [], "subscribers": []})
                e["publishers"].append(r.name)
        for r in self._records:
            for t, type_name in r.subscribes.items():
                if t == "*":
                    continue
                e = out.setdefault(t, {"type": type_name, "latched": False, "publishers": [], "subscribers": []})
                e["subscribers"].append(r.name)
        return dict(sorted(out.items()))
