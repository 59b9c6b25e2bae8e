"""Joint rotations of a rig from sensor joint positions (paper §2.1), drift-free and twist-aware.

Pure functions and small stateful objects over numpy arrays; ``nodes.retarget.node`` is the
thin node around :class:`Retargeter`.
"""

from .retargeter import METHODS, RetargetResult, Retargeter, retarget_sequence

__all__ = ["METHODS", "RetargetResult", "Retargeter", "retarget_sequence"]
