"""The layout's rules (issue 11), checked on the source tree.

* Only node programs (``node.py``, ``*_node.py``) and command-line modules (``cli.py``) talk to the
  runtime: every other module under ``nodes/`` is plain computation over arrays and files — it
  imports neither ``nodes.runtime`` nor ``zmq``.
* No module outside the runtime touches a private attribute of the runtime: not of another object
  (``pub._sockets``), and not of the Node base it inherits from (``self._stop``).
* Every pipeline step is a folder of ``nodes/`` with its tests in the same-named folder of ``tests/``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NODES = REPO / "nodes"
RUNTIME = NODES / "runtime"


def _modules(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def _talks_to_runtime(path: Path) -> bool:
    return path.name in ("node.py", "cli.py") or path.name.endswith("_node.py")


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for n in ast.walk(tree):
        if isinstance(n, ast.Import):
            out += [(n.lineno, a.name) for a in n.names]
        elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
            out.append((n.lineno, n.module))
    return out


def _private_names(tree: ast.AST, class_name: str | None = None) -> set[str]:
    """``_names`` defined in ``tree`` (attributes set on self, and methods), in ``class_name`` only
    if given."""
    names: set[str] = set()
    scopes = [c for c in ast.walk(tree) if isinstance(c, ast.ClassDef) and c.name == class_name] if class_name else [tree]
    for scope in scopes:
        for n in ast.walk(scope):
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "self" \
                    and isinstance(n.ctx, ast.Store) and n.attr.startswith("_") and not n.attr.startswith("__"):
                names.add(n.attr)
            elif isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.name.startswith("_") \
                    and not n.name.startswith("__"):
                names.add(n.name)
    return names


def _node_private_names() -> set[str]:
    return _private_names(ast.parse((RUNTIME / "node.py").read_text()), "Node")


def _runtime_private_names() -> set[str]:
    names: set[str] = set()
    for path in _modules(RUNTIME):
        names |= _private_names(ast.parse(path.read_text(), str(path)))
    return names


def test_only_nodes_and_clis_import_the_runtime_or_zmq():
    offenders = []
    for path in _modules(NODES):
        if path.is_relative_to(RUNTIME) or _talks_to_runtime(path) or path.parent == NODES and path.name == "cli.py":
            continue
        for line, name in _imports(ast.parse(path.read_text(), str(path))):
            if name == "zmq" or name.startswith("zmq.") or name == "nodes.runtime" or name.startswith("nodes.runtime."):
                offenders.append(f"{path.relative_to(REPO)}:{line} imports {name}")
    assert not offenders, "algorithm modules must not talk to the runtime:\n" + "\n".join(offenders)


def test_no_private_runtime_attribute_is_used_outside_the_runtime():
    node_private, runtime_private = _node_private_names(), _runtime_private_names()
    assert {"_stop", "_pub_sockets", "_publishers", "_wildcards"} <= node_private  # the check sees them
    offenders = []
    for path in _modules(NODES):
        if path.is_relative_to(RUNTIME) or not _talks_to_runtime(path):
            continue
        tree = ast.parse(path.read_text(), str(path))
        for cls in (c for c in ast.walk(tree) if isinstance(c, ast.ClassDef)):
            if not any(isinstance(b, ast.Name) and b.id == "Node" for b in cls.bases):
                continue
            for n in ast.walk(cls):  # a Node subclass: the base's private state is not its own
                if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "self" \
                        and n.attr in node_private:
                    offenders.append(f"{path.relative_to(REPO)}:{n.lineno} self.{n.attr} (the Node base's)")
                elif isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in ("getattr", "setattr") \
                        and len(n.args) >= 2 and isinstance(n.args[1], ast.Constant) and n.args[1].value in node_private:
                    offenders.append(f"{path.relative_to(REPO)}:{n.lineno} {n.func.id}(…, {n.args[1].value!r})")
        for n in ast.walk(tree):  # and no private attribute of a runtime object (a publisher, a subscription)
            if isinstance(n, ast.Attribute) and n.attr in runtime_private and \
                    not (isinstance(n.value, ast.Name) and n.value.id in ("self", "cls")):
                offenders.append(f"{path.relative_to(REPO)}:{n.lineno} .{n.attr} of a runtime object")
    assert not offenders, "use the runtime's public API instead:\n" + "\n".join(offenders)


def test_every_step_folder_has_its_tests_folder():
    steps = sorted(p.name for p in NODES.iterdir() if p.is_dir() and (p / "__init__.py").exists())
    assert {"runtime", "bag", "sensor", "retarget", "filter", "skin", "viewer", "rig"} <= set(steps)
    missing = [s for s in steps if not (REPO / "tests" / s).is_dir()]
    assert not missing, f"steps without a tests/ folder of the same name: {missing}"


@pytest.mark.parametrize("flat", ["filter_node.py", "skin_node.py", "retarget_node.py", "viewer_node.py",
                                  "sensor_openni2_node.py", "replay_node.py", "record_node.py", "bvh.py",
                                  "forward_kinematics.py", "examples.py"])
def test_no_step_module_is_left_flat_in_nodes(flat):
    assert not (NODES / flat).exists()
