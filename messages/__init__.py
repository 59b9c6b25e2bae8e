"""The depthpuppet wire contract: message types (``types``), their encoding (``wire``, ``WIRE.md``)
and the canonical joint set (``joint_sets``)."""

from .spec import Array, Message, MessageError, MessageSpec, Scalar, declare
from .types import *  # noqa: F401,F403  (the declared types and FLAG_* constants)
from .types import TYPES
from .wire import DecodeError, decode, encode, read_prefix, topic_frame

__all__ = ["Array", "Message", "MessageError", "MessageSpec", "Scalar", "declare", "TYPES",
           "DecodeError", "decode", "encode", "read_prefix", "topic_frame"] + list(TYPES)
