"""Node types by name: the ``depthpuppet.nodes`` entry points (pyproject), or ``module:Class``."""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from nodes.errors import UserError

GROUP = "depthpuppet.nodes"


def node_types() -> dict[str, str]:
    """Registered node type name -> ``module:Class``."""
    return {ep.name: ep.value for ep in entry_points(group=GROUP)}


def load_node_class(node_type: str, where: str = ""):
    """The Node subclass for a registered name or a ``module:Class`` path."""
    from .node import Node

    prefix = f"{where}: " if where else ""
    target = node_types().get(node_type, node_type if ":" in node_type else None)
    if target is None:
        known = ", ".join(sorted(node_types()))
        raise UserError(f"{prefix}unknown node type '{node_type}' (known: {known}; or module:Class)")
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        if e.name and module_name.startswith(e.name):
            raise UserError(f"{prefix}node type '{node_type}': module {module_name} not found") from None
        raise
    cls = getattr(module, class_name, None)
    if not (isinstance(cls, type) and issubclass(cls, Node)):
        raise UserError(f"{prefix}node type '{node_type}': {target} is not a Node class")
    return cls
