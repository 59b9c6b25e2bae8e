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
* Records are written atomically (write a temporary file, rename). Readers notice changes from
  the directory's modification time, so a scan costs one ``stat`` when nothing changed.
* A record whose process is gone (crashed, SIGKILLed) is ignored and removed by the next reader.
* Across hosts: a node started with ``DEPTHPUPPET_PEERS=tcp://host:port,…`` also connects every
  subscription to those endpoints (see :mod:`nodes.runtime.transport` for binding on tcp and CURVE).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path


def graph_dir() -> Path:
    env = os.environ.get("DEPTHPUPPET_GRAPH_DIR")
    if env:
        d = Path(env)
    else:
        domain = os.environ.get("DEPTHPUPPET_DOMAIN", "default")
        runtime = os.environ.get("XDG_RUNTIME_DIR")
        base = Path(runtime) / "depthpuppet" if runtime else Path(tempfile.gettempdir()) / f"depthpuppet-{os.getuid()}"
        d = base / domain
    (d / "nodes").mkdir(parents=True, exist_ok=True, mode=0o700)
    (d / "ep").mkdir(exist_ok=True, mode=0o700)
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
