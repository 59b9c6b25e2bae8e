"""YAML launch files: parse and validate everything first, then run each node as its own process.

Format (all keys but ``nodes`` optional)::

    args:                              # overridable on the command line: name:=value
      rig: rigs/makehuman/rig.yaml     # a default
      bag: {default: "", description: "bag to play"}
      out: {description: "required: no default"}
    nodes:
      - name: source                   # unique in the whole launch (includes too)
        node: replay                   # a registered node type, or module:Class
        params: {bag: $(arg bag), rate: 1.0}
        remap: {/skeleton: /skeleton/raw}
        respawn: false                 # restart when it exits (backoff 0.5 s doubling to 8 s)
        required: false                # when it exits, stop the launch (non-zero if it failed)
    include:
      - launch/logging.yaml            # relative to the including file, or to the repo root
      - {file: launch/other.yaml, args: {rig: $(arg rig)}}

Substitutions in strings: ``$(arg NAME)``, ``$(env NAME)`` / ``$(env NAME default)``, and
``$(dirname)`` (the folder of the file being read). An included file's args take, in order, the
include's ``args``, the including file's arg of the same name, then their own default.

Any mistake — YAML syntax, unknown node type, unknown or ill-typed parameter, missing arg,
duplicate node name, include cycle — raises one :class:`UserError` naming file and line, and
nothing is started. The loader's input is bounded, so that no file can hang it or exhaust memory:
at most :data:`MAX_FILE_BYTES` of UTF-8 text, :data:`MAX_DEPTH` levels of nesting, integers of
:data:`MAX_DIGITS` digits and :data:`MAX_NODES` YAML nodes after expanding aliases (an alias
bomb — "billion laughs" — is refused before it is built).

**Exit status** of a launch: 0 when the graph ran complete to its end (Ctrl-C, or a required node
finished); 1 when a required node failed, or when a node failed during the run and was not back
up for :data:`Launcher.RECOVERED_AFTER` seconds when the launch ended — a graph that starved (the
viewer idle-exits because the retarget died) is not a success.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from . import params as _params
from nodes.errors import UserError
from nodes.paths import REPO_ROOT
from .registry import load_node_class

#: Each node is a process on a machine with few cores: BLAS/OpenMP thread pools per node only
#: fight each other (LBS went from 0.2 ms to 8 ms p95 with OpenBLAS's default threads on 2 cores).
#: A value already in the environment wins.
THREAD_LIMITS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

NODE_KEYS = {"name", "node", "params", "remap", "respawn", "required", "respawn_delay"}
FILE_KEYS = {"args", "nodes", "include"}
_SUBST = re.compile(r"\$\((arg|env|dirname)(?:\s+([^)\s]+))?(?:\s+([^)]*))?\)")


class Substituted(str):
    """A string produced by a substitution: typed by the parameter it is given to."""


class _LineDict(dict):
    line = 0
    key_lines: dict


class _Loader(yaml.SafeLoader):
    pass


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    d = _LineDict()
    d.line = node.start_mark.line + 1
    d.key_lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        d[key] = loader.construct_object(value_node, deep=True)
        d.key_lines[key] = key_node.start_mark.line + 1
    return d


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


@dataclass
class NodeSpec:
    name: str
    node_type: str
    params: dict[str, Any]
    remap: dict[str, str]
    respawn: bool = False
    required: bool = False
    respawn_delay: float = 0.5
    where: str = ""


@dataclass
class LaunchDescription:
    nodes: list[NodeSpec] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)


MAX_FILE_BYTES = 1 << 20
MAX_DEPTH = 64
MAX_DIGITS = 100
MAX_NODES = 200_000


def _construct_int(loader, node):
    digits = sum(c.isdigit() for c in node.value)
    if digits > MAX_DIGITS:
        raise yaml.constructor.ConstructorError(None, None, f"a number of {digits} digits (at most {MAX_DIGITS})",
                                                node.start_mark)
    return yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def _check_bounds(text: str, path: Path) -> None:
    """Walk the YAML events (no recursion, no objects built): refuse deep nesting and alias
    expansion beyond the bounds before the composer (recursive) or the substitution sees them."""
    depth, total = 0, 0
    sizes: dict[str, int] = {}
    open_anchors: list[tuple[str | None, int]] = []
    for event in yaml.parse(text, Loader=_Loader):
        if isinstance(event, (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            total += 1
            if isinstance(event, yaml.ScalarEvent):
                if event.anchor:
                    sizes[event.anchor] = 1
            else:
                depth += 1
                open_anchors.append((event.anchor, total))
                if depth > MAX_DEPTH:
                    raise UserError(f"{path}:{event.start_mark.line + 1}: nested more than {MAX_DEPTH} levels deep")
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1
            anchor, start = open_anchors.pop()
            if anchor:
                sizes[anchor] = total - start + 1
        elif isinstance(event, yaml.AliasEvent):
            total += sizes.get(event.anchor, 1)
        if total > MAX_NODES:
            raise UserError(f"{path}:{event.start_mark.line + 1}: more than {MAX_NODES} values once aliases "
                            "are expanded (an alias bomb?)")


def _read_yaml(path: Path) -> Any:
    try:
        if path.is_dir():
            raise IsADirectoryError(21, "is a directory")
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise UserError(f"{path}: cannot read launch file ({e.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise UserError(f"{path}: launch file larger than {MAX_FILE_BYTES >> 20} MiB")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise UserError(f"{path}:{line}: not UTF-8 text (byte {e.start}: 0x{data[e.start]:02x})") from None
    try:
        _check_bounds(text, path)
        return yaml.load(text, Loader=_Loader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = f":{mark.line + 1}" if mark else ""
        raise UserError(f"{path}{line}: YAML syntax error: {e.problem or e.context}") from None
    except yaml.YAMLError as e:
        raise UserError(f"{path}: YAML error: {e}") from None
    except (ValueError, RecursionError, MemoryError) as e:  # a constructor's limits, past the checks above
        raise UserError(f"{path}: cannot read launch file: {type(e).__name__}: {str(e)[:200]}") from None


def _substitute(value: Any, args: dict[str, str], path: Path, line: int) -> Any:
    if isinstance(value, dict):
        out = _LineDict({k: _substitute(v, args, path, getattr(value, "key_lines", {}).get(k, line))
                         for k, v in value.items()})
        out.line, out.key_lines = getattr(value, "line", line), getattr(value, "key_lines", {})
        return out
    if isinstance(value, list):
        return [_substitute(v, args, path, line) for v in value]
    if not isinstance(value, str) or "$(" not in value:
        return value

    def one(m: re.Match) -> str:
        kind, name, default = m.group(1), m.group(2), m.group(3)
        if kind == "arg":
            if name not in args:
                raise UserError(f"{path}:{line}: $(arg {name}): no such arg (declared: {', '.join(args) or 'none'})")
            return str(args[name])
        if kind == "env":
            if name in os.environ:
                return os.environ[name]
            if default is not None:
                return default
            raise UserError(f"{path}:{line}: $(env {name}): environment variable not set")
        return str(path.parent)

    result = _SUBST.sub(one, value)
    if "$(" in result and _SUBST.search(value) is None:
        raise UserError(f"{path}:{line}: unknown substitution in {value!r} (use $(arg X), $(env X), $(dirname))")
    return Substituted(result)


def _resolve_include(ref: str, including: Path, line: int = 1) -> Path:
    bases = (including.parent, REPO_ROOT, Path.cwd())
    for base in bases:
        p = (base / ref).resolve()
        if p.exists():
            return p
    raise UserError(f"{including}:{line}: included launch file '{ref}' not found (looked in "
                    + ", ".join(dict.fromkeys(str(b.resolve()) for b in bases)) + ")")


def load_launch(path: str | Path, overrides: dict[str, str] | None = None) -> LaunchDescription:
    """Parse, substitute and validate a launch file and its includes (nothing is started)."""
    desc = LaunchDescription()
    seen: dict[str, str] = {}
    p = Path(path)
    if not p.exists() and not p.is_absolute() and (REPO_ROOT / p).exists():
        p = REPO_ROOT / p  # `depthpuppet launch launch/demo.yaml` from any folder
    _load(p.resolve() if p.exists() else p, dict(overrides or {}), desc, seen, stack=[], top=True)
    return desc


def _load(path: Path, given: dict[str, str], desc: LaunchDescription, seen: dict[str, str],
          stack: list[Path], top: bool) -> None:
    if path in stack:
        chain = " -> ".join(str(p) for p in [*stack, path])
        raise UserError(f"{stack[-1]}: include cycle: {chain}")
    if not path.exists():
        raise UserError(f"{path}: launch file not found")
    doc = _read_yaml(path)
    if doc is None:
        doc = _LineDict()
    if not isinstance(doc, dict):
        raise UserError(f"{path}:1: expected a mapping with 'nodes' (and optionally 'args', 'include')")
    unknown = set(doc) - FILE_KEYS
    if unknown:
        k = sorted(unknown)[0]
        raise UserError(f"{path}:{doc.key_lines.get(k, 1)}: unknown key '{k}' (expected: args, nodes, include)")
    desc.files.append(path)

    declared = doc.get("args") or {}
    if not isinstance(declared, dict):
        raise UserError(f"{path}:{doc.key_lines.get('args', 1)}: 'args' must be a mapping of name: default")
    if top:
        extra = set(given) - set(declared)
        if extra:
            raise UserError(f"{path}: unknown arg '{sorted(extra)[0]}' (declared: {', '.join(declared) or 'none'})")
    args: dict[str, str] = {}
    for name, spec in declared.items():
        line = declared.key_lines.get(name, 1)
        default = spec.get("default") if isinstance(spec, dict) else spec
        if name in given:
            args[name] = given[name]
        elif default is not None:
            args[name] = default if isinstance(default, str) else json.dumps(default) if isinstance(default, (list, dict)) else str(default).lower() if isinstance(default, bool) else str(default)
        else:
            raise UserError(f"{path}:{line}: arg '{name}' has no default and was not given (add {name}:=VALUE)")

    nodes = doc.get("nodes") or []
    if not isinstance(nodes, list):
        raise UserError(f"{path}:{doc.key_lines.get('nodes', 1)}: 'nodes' must be a list")
    for entry in nodes:
        line = getattr(entry, "line", doc.key_lines.get("nodes", 1))
        if not isinstance(entry, dict):
            raise UserError(f"{path}:{line}: each node must be a mapping with 'name' and 'node'")
        entry = _substitute(entry, args, path, line)
        desc.nodes.append(_node_spec(entry, path, line, seen))

    includes = doc.get("include") or []
    if not isinstance(includes, list):
        raise UserError(f"{path}:{doc.key_lines.get('include', 1)}: 'include' must be a list")
    for inc in includes:
        line = getattr(inc, "line", doc.key_lines.get("include", 1))
        inc = _substitute(inc, args, path, line)
        if isinstance(inc, str):
            ref, inc_args = inc, {}
        elif isinstance(inc, dict) and isinstance(inc.get("file"), str) and set(inc) <= {"file", "args"}:
            ref, inc_args = inc["file"], inc.get("args") or {}
        else:
            raise UserError(f"{path}:{line}: an include is a path or {{file: PATH, args: {{...}}}}")
        child_given = {**args, **{k: str(v) for k, v in inc_args.items()}}
        _load(_resolve_include(ref, path, line), child_given, desc, seen, [*stack, path], top=False)


def _node_spec(entry: dict, path: Path, line: int, seen: dict[str, str]) -> NodeSpec:
    unknown = set(entry) - NODE_KEYS
    if unknown:
        k = sorted(unknown)[0]
        raise UserError(f"{path}:{entry.key_lines.get(k, line)}: unknown node key '{k}' (expected: {', '.join(sorted(NODE_KEYS))})")
    name, node_type = entry.get("name"), entry.get("node")
    if not isinstance(name, str) or not name:
        raise UserError(f"{path}:{line}: node needs a 'name' (a string)")
    if not isinstance(node_type, str) or not node_type:
        raise UserError(f"{path}:{line}: node '{name}' needs a 'node' type")
    where = f"{path}:{line}"
    if name in seen:
        raise UserError(f"{where}: duplicate node name '{name}' (first at {seen[name]})")
    seen[name] = where
    cls = load_node_class(node_type, where=where)
    raw = entry.get("params") or {}
    if not isinstance(raw, dict):
        raise UserError(f"{where}: node '{name}': 'params' must be a mapping")
    by_name = {p.name: p for p in cls.parameters}
    typed = {}
    for k, v in raw.items():
        p = by_name.get(k)
        pline = raw.key_lines.get(k, line) if hasattr(raw, "key_lines") else line
        if p is not None and isinstance(v, Substituted):
            v = p.parse_text(str(v), f"{path}:{pline}: node '{name}': parameter '{k}'")
        typed[k] = v
    first_line = min(raw.key_lines.values()) if getattr(raw, "key_lines", None) else line
    _params.validate(cls.parameters, typed, f"{path}:{first_line}: node '{name}'")
    remap = entry.get("remap") or {}
    if not (isinstance(remap, dict) and all(isinstance(k, str) and isinstance(v, str) for k, v in remap.items())):
        raise UserError(f"{where}: node '{name}': 'remap' must map topic names to topic names")
    flags = {}
    for key in ("respawn", "required"):
        v = entry.get(key, False)
        if isinstance(v, Substituted):
            v = {"true": True, "false": False}.get(v.lower(), v)
        if not isinstance(v, bool):
            raise UserError(f"{where}: node '{name}': '{key}' must be true or false, got {v!r}")
        flags[key] = v
    delay = entry.get("respawn_delay", 0.5)
    if not isinstance(delay, (int, float)) or isinstance(delay, bool) or delay < 0:
        raise UserError(f"{where}: node '{name}': 'respawn_delay' must be a number of seconds >= 0")
    return NodeSpec(name, node_type, typed, dict(remap), flags["respawn"], flags["required"], float(delay), where)


# --------------------------------------------------------------------------- running

def _child_setup() -> None:
    os.setsid()  # own process group: the launcher decides when children stop
    try:  # die with the launcher even if it is SIGKILLed (Linux)
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class _Proc:
    def __init__(self, spec: NodeSpec) -> None:
        self.spec = spec
        self.popen: subprocess.Popen | None = None
        self.reader: threading.Thread | None = None
        self.restarts = 0
        self.next_start = 0.0
        self.started_at = 0.0
        self.done = False
        self.failure = ""          # the last failure during the run ("killed by SIGKILL", "status 3")


class Launcher:
    """Starts the nodes of a :class:`LaunchDescription` and supervises them."""

    STOP_GRACE = 1.5  # seconds between SIGINT and SIGKILL; all stopped within 2 s
    #: a node that failed counts as recovered once its respawn has run this long
    RECOVERED_AFTER = 10.0

    def __init__(self, desc: LaunchDescription, out=None) -> None:
        self.desc = desc
        self.out = out or sys.stdout
        self.procs = [_Proc(s) for s in desc.nodes]
        self.width = max([len(s.name) for s in desc.nodes] + [4])
        self._stop_requested = False
        self._lock = threading.Lock()
        self.exit_code = 0

    def say(self, name: str, line: str) -> None:
        with self._lock:
            self.out.write(f"[{name:<{self.width}}] {line}\n")
            self.out.flush()

    def _start(self, p: _Proc) -> None:
        s = p.spec
        cmd = [sys.executable, "-m", "nodes.cli", "run", s.node_type, "--name", s.name,
               "--params-json", json.dumps(s.params)]
        for a, b in s.remap.items():
            cmd += ["--remap", f"{a}:={b}"]
        env = {**THREAD_LIMITS, **os.environ, "PYTHONUNBUFFERED": "1"}
        p.popen = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   env=env, preexec_fn=_child_setup, bufsize=1, text=True, errors="replace")
        p.started_at = time.monotonic()
        p.reader = threading.Thread(target=self._pump, args=(p.spec.name, p.popen), daemon=True)
        p.reader.start()

    def _pump(self, name: str, popen: subprocess.Popen) -> None:
        for line in popen.stdout:
            self.say(name, line.rstrip("\n"))

    def request_stop(self, *_: Any) -> None:
        # a plain flag: a signal handler must not take the lock an Event.wait() may be holding
        self._stop_requested = True

    def run(self) -> int:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self.request_stop)
            signal.signal(signal.SIGTERM, self.request_stop)
        for p in self.procs:
            self._start(p)
        self.say("launch", f"started {len(self.procs)} nodes from {self.desc.files[0]}")
        try:
            while not self._stop_requested:
                if self._supervise():
                    break
                time.sleep(0.05)
        finally:
            self._stop_all()
        self._judge_failures()
        return self.exit_code

    def _judge_failures(self) -> None:
        """Non-zero when a node failed during the run and the graph was not whole again at the end."""
        now = time.monotonic()
        broken = [p for p in self.procs if p.failure and not (
            p.popen is not None and p.spec.respawn and now - p.started_at >= self.RECOVERED_AFTER)]
        if broken and self.exit_code == 0:
            self.exit_code = 1
            self.say("launch", "exit status 1: " + "; ".join(
                f"node '{p.spec.name}' failed ({p.failure})" + (" and was not back up" if p.spec.respawn else "")
                for p in broken) + " — the graph did not run complete")

    def _supervise(self) -> bool:
        """One round of supervision; True when the launch should end."""
        now = time.monotonic()
        for p in self.procs:
            if p.done:
                continue
            if p.popen is None:
                if now >= p.next_start:
                    self._start(p)
                continue
            code = p.popen.poll()
            if code is None:
                continue
            p.reader.join(timeout=1.0)
            s = p.spec
            how = f"killed by {signal.Signals(-code).name}" if code < 0 and -code in signal.valid_signals() \
                else f"status {code}"
            self.say("launch", f"node '{s.name}' exited with {how}")
            if code != 0 and not self._stop_requested:
                p.failure = how
            if s.required:
                self.exit_code = 0 if code == 0 else 1
                self.say("launch", f"required node '{s.name}' {'finished' if code == 0 else 'failed'}: stopping")
                return True
            if s.respawn:
                ran = now - p.started_at
                p.restarts = 0 if ran > 10.0 else p.restarts + 1
                delay = min(8.0, s.respawn_delay * 2 ** p.restarts)
                self.say("launch", f"respawning '{s.name}' in {delay:.1f} s")
                p.popen, p.next_start = None, now + delay
            else:
                p.done = True
        return all(p.done for p in self.procs)

    def _stop_all(self) -> None:
        running = [p for p in self.procs if p.popen is not None and p.popen.poll() is None]
        for p in running:
            try:
                os.killpg(p.popen.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + self.STOP_GRACE
        for p in running:
            try:
                p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for p in self.procs:
            if p.popen is None:
                continue
            try:
                os.killpg(p.popen.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            if p.popen.poll() is None:
                self.say("launch", f"node '{p.spec.name}' did not stop in {self.STOP_GRACE} s: killed")
                p.popen.wait()
            if p.reader:
                p.reader.join(timeout=0.5)
