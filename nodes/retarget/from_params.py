"""The :class:`Retargeter` a retarget node runs, built from its parameters — one place for that
mapping, shared by the node, the offline export chain and the benchmarks."""

from __future__ import annotations

import math

import numpy as np

from nodes.errors import UserError

from .retargeter import Retargeter


def retargeter_from_params(p, rig, where: str = "retarget") -> Retargeter:
    """The :class:`Retargeter` a node with parameters ``p`` runs (benchmarks build the same one)."""
    up = p.camera_up
    if up == []:
        up = None
    elif (len(up) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in up)
            or not 0 < float(np.linalg.norm(up)) < math.inf):
        raise UserError(f"{where}: parameter 'camera_up': expected 3 numbers, not all zero, got {up!r}")
    floor = None
    if p.floor_height != "auto":
        try:
            floor = float(p.floor_height)
        except ValueError:
            floor = math.nan
        if not math.isfinite(floor):
            raise UserError(f"{where}: parameter 'floor_height': expected auto or metres, got {p.floor_height!r}")
    return Retargeter(
        rig, p.method, camera_up=None if up is None else [float(v) for v in up], contact_fix=p.contact_fix,
        hand_constraint=p.hand_constraint, joint_limits=p.joint_limits, min_confidence=p.min_confidence,
        low_confidence=p.low_confidence, floor_height=floor)
