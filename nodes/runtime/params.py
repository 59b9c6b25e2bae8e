"""Declared node parameters: type, default, range or choices, description — validated at start.

A node class lists its parameters statically (``parameters = [Parameter(...), ...]``) so that a
launcher can check a launch file against them before starting anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import yaml

from nodes.errors import UserError

_TYPES = (bool, int, float, str, list, dict)
_REQUIRED = object()


@dataclass(frozen=True)
class Parameter:
    name: str
    type: type
    default: Any = _REQUIRED
    description: str = ""
    range: tuple[float, float] | None = None
    choices: tuple | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.type not in _TYPES:
            raise TypeError(f"parameter {self.name}: type must be one of {[t.__name__ for t in _TYPES]}")
        if self.default is not _REQUIRED:
            self.coerce(self.default, where=f"default of parameter '{self.name}'")

    @property
    def required(self) -> bool:
        return self.default is _REQUIRED

    def expected(self) -> str:
        text = self.type.__name__
        if self.choices:
            text += " in {" + ", ".join(map(str, self.choices)) + "}"
        if self.range:
            text += f" in [{self.range[0]}, {self.range[1]}]"
        return text

    def coerce(self, value: Any, where: str) -> Any:
        """Return ``value`` checked against this declaration, or raise a one-line UserError."""
        t = self.type
        ok = False
        if t is bool:
            ok = isinstance(value, bool)
        elif t is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif t is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if ok:
                value = float(value)
                ok = math.isfinite(value)
        elif t is str:
            ok = isinstance(value, str)
        elif t is list:
            if isinstance(value, tuple):
                value = list(value)
            ok = isinstance(value, list)
        elif t is dict:
            ok = isinstance(value, dict)
        if not ok:
            raise UserError(f"{where}: expected {self.expected()}, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise UserError(f"{where}: expected {self.expected()}, got {value!r}")
        if self.range is not None and not (self.range[0] <= value <= self.range[1]):
            raise UserError(f"{where}: expected {self.expected()}, got {value!r}")
        return value

    def parse_text(self, text: str, where: str) -> Any:
        """Parse a command-line value (``key=value``): YAML scalars, except that a ``str``
        parameter takes the text as it is (so ``yes`` or ``1.0`` stay strings)."""
        if self.type is str:
            return self.coerce(text, where)
        try:
            value = yaml.safe_load(text) if text != "" else ""
        except yaml.YAMLError:
            raise UserError(f"{where}: expected {self.expected()}, got {text!r}") from None
        return self.coerce(value, where)


def validate(declared: list[Parameter], given: dict[str, Any], where: str) -> SimpleNamespace:
    """Validate ``given`` against ``declared``; unknown names and missing required ones are errors.

    ``where`` prefixes every message, e.g. ``"launch/demo.yaml:12: node 'skin'"``.
    """
    by_name = {p.name: p for p in declared}
    unknown = [k for k in given if k not in by_name]
    if unknown:
        known = ", ".join(sorted(by_name)) or "none"
        raise UserError(f"{where}: unknown parameter '{unknown[0]}' (known: {known})")
    values = {}
    for p in declared:
        if p.name in given:
            values[p.name] = p.coerce(given[p.name], f"{where}: parameter '{p.name}'")
        elif p.required:
            raise UserError(f"{where}: parameter '{p.name}' is required ({p.expected()})")
        else:
            values[p.name] = p.default
    return SimpleNamespace(**values)


def parse_assignments(declared: list[Parameter], items: list[str], where: str) -> dict[str, Any]:
    """Parse ``key=value`` strings from the command line into typed values."""
    by_name = {p.name: p for p in declared}
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise UserError(f"{where}: '{item}' is not key=value")
        p = by_name.get(key)
        if p is None:
            known = ", ".join(sorted(by_name)) or "none"
            raise UserError(f"{where}: unknown parameter '{key}' (known: {known})")
        out[key] = p.parse_text(text, f"{where}: parameter '{key}'")
    return out
