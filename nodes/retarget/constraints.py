"""Illogical-frame constraints (the paper's open problem §4): hands out of the torso, joint limits.

* **Torso**: an elliptic cylinder around the body axis PELVIS→NECK. Its cross-section has
  semi-axes ``lateral × s`` along the shoulder line and ``depth × s`` front-to-back, with ``s``
  the shoulder half-width of the frame; a hand (between pelvis and neck heights) inside it is
  pushed radially out to its surface. ALGORITHMS.md §1 quotes a circular radius of 1.3 × the
  shoulder half-width, which would also contain hands resting on the belly or hanging by the
  thighs; NiTE joints sit at the skeleton's centre, ~0.1 m inside the body surface, so the
  defaults (0.75, 0.55) ≈ (0.13 m, 0.10 m) for an adult keep exactly the hands that are inside.
* **Joint limits**: a cone per joint (elbow, knee, neck) around a centre direction in the parent
  frame; a bone outside it is turned back onto the cone by the minimal rotation.
"""

from __future__ import annotations

import numpy as np

from messages.joint_sets import J as NITE

from .plan import PELVIS
from .rotations import any_perpendicular, cross, min_rotation

HANDS = (NITE["L_HAND"], NITE["R_HAND"])
TORSO_LATERAL, TORSO_DEPTH, TORSO_BOTTOM = 0.75, 0.55, 0.25


def _torso_coords(P: np.ndarray, points: np.ndarray, lateral: float, depth: float):
    """Per point: (inside mask, axis point, lateral axis, depth axis, x, z, semi-axes a, b)."""
    top, bottom = P[NITE["NECK"]], P[PELVIS]
    axis_v = top - bottom
    length = np.linalg.norm(axis_v)
    axis = axis_v / max(length, 1e-9)
    shoulders = P[NITE["L_SHOULDER"]] - P[NITE["R_SHOULDER"]]
    ex = shoulders - (shoulders @ axis) * axis
    half = 0.5 * np.linalg.norm(ex)
    ex = ex / max(2 * half, 1e-9)
    ez = cross(axis, ex)
    rel = points - bottom
    t = rel @ axis
    centre = bottom + t[:, None] * axis
    x = (points - centre) @ ex
    z = (points - centre) @ ez
    a, b = lateral * half, depth * half
    rho2 = (x / max(a, 1e-9)) ** 2 + (z / max(b, 1e-9)) ** 2
    inside = (t > TORSO_BOTTOM * length) & (t < length) & (rho2 < 1.0 - 1e-9) & (half > 1e-3)
    return inside, centre, ex, ez, x, z, rho2


def hands_inside_torso(P: np.ndarray, lateral: float = TORSO_LATERAL, depth: float = TORSO_DEPTH) -> np.ndarray:
    """(2,) bool: is the left / right hand inside the torso cylinder of the points ``P`` (16, 3)?"""
    return _torso_coords(P, P[list(HANDS)], lateral, depth)[0]


def push_hands_out_of_torso(P: np.ndarray, lateral: float = TORSO_LATERAL, depth: float = TORSO_DEPTH,
                            margin: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Copy of ``P`` with hands inside the torso moved radially onto its surface (times
    ``margin``); (2,) moved mask."""
    hands = P[list(HANDS)]
    inside, centre, ex, ez, x, z, rho2 = _torso_coords(P, hands, lateral, depth)
    if not inside.any():
        return P, inside
    out = P.copy()
    scale = 1.0 / np.sqrt(np.maximum(rho2, 1e-12))
    # A hand exactly on the axis has no radial direction: push it forward (out of the chest).
    on_axis = rho2 < 1e-12
    x = np.where(on_axis, 0.0, x)
    z = np.where(on_axis, depth, z)
    scale = np.where(on_axis, 1.0, scale) * (margin + 1e-6)
    moved = centre + (scale * x)[:, None] * ex + (scale * z)[:, None] * ez
    for k, j in enumerate(HANDS):
        if inside[k]:
            out[j] = moved[k]
    return out, inside


def apply_joint_limits(L: np.ndarray, limits: list) -> list[int]:
    """Turn local rotations ``L`` (J, 3, 3) back into their cones, in place; returns the joints
    changed. ``limits``: (joint, centre axis in the parent frame, half-angle rad, rest bone dir)."""
    changed = []
    for j, axis, half, rest_dir in limits:
        v = L[j] @ rest_dir
        c = float(v @ axis)
        if c >= np.cos(half):
            continue
        perp = v - c * axis
        n = np.linalg.norm(perp)
        perp = perp / n if n > 1e-9 else any_perpendicular(axis[None])[0]
        target = np.cos(half) * axis + np.sin(half) * perp
        L[j] = min_rotation(v[None], target[None])[0] @ L[j]
        changed.append(j)
    return changed
