"""Declarative message types: fields with a kind or dtype and a shape, and a version.

A message type is declared once (see :mod:`messages.types`) as a list of fields:

* :class:`Scalar` — a small value carried in the JSON part of the header
  (``str``, ``int``, ``float``, ``bool``, ``str_list`` or ``json``);
* :class:`Array` — an n-dimensional array with a fixed dtype and a shape whose entries are
  either fixed sizes (``3``) or symbolic names (``"N"``). A symbolic name must take the same
  value in every array of one message (``positions`` N×3 and ``confidence`` N).

Declaring a type produces a class; instances are plain attribute bags with the common header
fields ``stamp`` (seconds since the Unix epoch of the sensor frame the message descends from),
``seq`` and ``pub_time`` (both set by the publisher). Arrays are converted to their declared
dtype on construction (no copy when they already have it) and must be C-contiguous on the wire.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

SCALAR_KINDS = ("str", "int", "float", "bool", "str_list", "json")


class MessageError(ValueError):
    """A message does not match its declaration (raised on construction and on decode)."""


@dataclass(frozen=True)
class Scalar:
    name: str
    kind: str
    default: Any = None  # None means required
    doc: str = ""

    def __post_init__(self) -> None:
        if self.kind not in SCALAR_KINDS:
            raise ValueError(f"scalar {self.name}: kind {self.kind!r} not in {SCALAR_KINDS}")

    def check(self, value: Any) -> Any:
        """Return ``value`` as this field's kind or raise :class:`MessageError`."""
        k = self.kind
        if k == "str" and isinstance(value, str):
            return value
        if k == "int" and isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            return int(value)
        if k == "float" and isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
            return float(value)
        if k == "bool" and isinstance(value, (bool, np.bool_)):
            return bool(value)
        if k == "str_list" and isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
            return list(value)
        if k == "json":
            return value
        raise MessageError(f"field {self.name!r}: expected {k}, got {type(value).__name__}")


@dataclass(frozen=True)
class Array:
    name: str
    dtype: str  # numpy dtype name, e.g. "float32"; always little-endian on the wire
    shape: tuple[int | str, ...]
    optional: bool = False
    doc: str = ""

    @property
    def wire_dtype(self) -> np.dtype:
        return np.dtype(self.dtype).newbyteorder("<")

    def shape_text(self) -> str:
        return "×".join(str(d) for d in self.shape) or "scalar"


@dataclass(frozen=True)
class MessageSpec:
    name: str
    version: int
    fields: tuple[Scalar | Array, ...]
    doc: str = ""
    scalars: tuple[Scalar, ...] = field(init=False)
    arrays: tuple[Array, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "scalars", tuple(f for f in self.fields if isinstance(f, Scalar)))
        object.__setattr__(self, "arrays", tuple(f for f in self.fields if isinstance(f, Array)))
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate field names")
        reserved = {"stamp", "seq", "pub_time", "publisher"} & set(names)
        if reserved:
            raise ValueError(f"{self.name}: field names {sorted(reserved)} are reserved for the header")

    def check_arrays(self, arrays: dict[str, np.ndarray | None]) -> dict[str, int]:
        """Check ranks, fixed sizes and the consistency of symbolic sizes; return the bindings."""
        bound: dict[str, int] = {}
        for a in self.arrays:
            value = arrays.get(a.name)
            if value is None:
                if a.optional:
                    continue
                raise MessageError(f"{self.name}.{a.name}: required array missing")
            if value.ndim != len(a.shape):
                raise MessageError(
                    f"{self.name}.{a.name}: expected shape {a.shape_text()}, got {'×'.join(map(str, value.shape))}")
            for want, got in zip(a.shape, value.shape):
                if isinstance(want, int):
                    if got != want:
                        raise MessageError(
                            f"{self.name}.{a.name}: expected shape {a.shape_text()}, got {'×'.join(map(str, value.shape))}")
                elif bound.setdefault(want, got) != got:
                    raise MessageError(
                        f"{self.name}.{a.name}: {want} is {got} here but {bound[want]} in another array")
        return bound

    def describe(self) -> str:
        """A human-readable schema (also stored in bags)."""
        lines = [f"{self.name} v{self.version}: {self.doc}".rstrip(": ")]
        for f in self.fields:
            if isinstance(f, Scalar):
                lines.append(f"  {f.name}: {f.kind}{'' if f.default is None else f' = {f.default!r}'}  {f.doc}".rstrip())
            else:
                opt = " (optional)" if f.optional else ""
                lines.append(f"  {f.name}: {f.dtype}[{f.shape_text()}]{opt}  {f.doc}".rstrip())
        return "\n".join(lines)

    def schema(self) -> dict:
        """A machine-readable schema (JSON-serialisable), stored with each bag channel."""
        return {
            "name": self.name,
            "version": self.version,
            "doc": self.doc,
            "header": {"stamp": "float64", "seq": "uint64", "pub_time": "float64", "publisher": "uint64"},
            "scalars": [{"name": s.name, "kind": s.kind, "doc": s.doc} for s in self.scalars],
            "arrays": [{"name": a.name, "dtype": a.dtype, "shape": list(a.shape),
                        "optional": a.optional, "doc": a.doc} for a in self.arrays],
        }


class Message:
    """Base of every declared message class. Subclasses are made by :func:`declare`."""

    spec: ClassVar[MessageSpec]
    __slots__ = ("stamp", "seq", "pub_time", "publisher", "__dict__")

    def __init__(self, *, stamp: float = math.nan, seq: int = 0, pub_time: float = math.nan,
                 publisher: int = 0, **values: Any) -> None:
        spec = self.spec
        self.stamp = float(stamp)
        self.seq = int(seq)
        self.pub_time = float(pub_time)
        self.publisher = int(publisher)
        unknown = set(values) - {f.name for f in spec.fields}
        if unknown:
            raise MessageError(f"{spec.name}: unknown fields {sorted(unknown)}")
        for s in spec.scalars:
            if s.name in values:
                setattr(self, s.name, s.check(values[s.name]))
            elif s.default is not None:
                setattr(self, s.name, s.default() if callable(s.default) else s.default)
            else:
                raise MessageError(f"{spec.name}: required field {s.name!r} missing")
        arrays = {}
        for a in spec.arrays:
            v = values.get(a.name)
            if v is not None:
                v = np.ascontiguousarray(v, dtype=a.dtype)
            arrays[a.name] = v
            setattr(self, a.name, v)
        spec.check_arrays(arrays)

    @classmethod
    def _from_wire(cls, stamp: float, seq: int, pub_time: float, publisher: int,
                   scalars: dict, arrays: dict) -> "Message":
        """Build an instance from already-validated parts, without re-checking or copying."""
        m = cls.__new__(cls)
        m.stamp, m.seq, m.pub_time, m.publisher = stamp, seq, pub_time, publisher
        d = m.__dict__
        d.update(scalars)
        for a in cls.spec.arrays:
            d[a.name] = arrays.get(a.name)
        return m

    def __repr__(self) -> str:
        parts = [f"seq={self.seq}", f"stamp={self.stamp:.6f}"]
        for s in self.spec.scalars:
            text = repr(getattr(self, s.name))
            parts.append(f"{s.name}={text if len(text) < 60 else text[:57] + '...'}")
        for a in self.spec.arrays:
            v = getattr(self, a.name)
            parts.append(f"{a.name}={'None' if v is None else f'{v.dtype}{list(v.shape)}'}")
        return f"{self.spec.name}({', '.join(parts)})"


def declare(name: str, version: int, fields: list[Scalar | Array], doc: str = "") -> type[Message]:
    """Declare a message type and return its class."""
    spec = MessageSpec(name, version, tuple(fields), doc)
    return type(name, (Message,), {"spec": spec, "__doc__": spec.describe(), "__slots__": ()})
