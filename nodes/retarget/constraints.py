"""Illogical-frame constraints (the paper's open problem §4): hands out of the torso, joint limits.

* **Torso**: an elliptic cylinder around the body axis PELVIS→NECK. Its cross-section has
  semi-axes ``lateral × s`` along the shoulder line and ``depth × s`` front-to-back, with ``s``
  the shoulder half-width of the frame; a hand (between pelvis and neck heights) inside it is
  pushed radially out to its surface. ALGORITHMS.md §1 quotes a circular radius of 1.3 × the
  shoulder half-width, which would also contain hands resting on the belly or hanging by the
  thighs; NiTE joints sit at the skeleton's centre, ~0.1 m inside the body surface, so the
  defaults (0.75, 0.55) ≈ (0.13 m, 0.10 m) for an adult keep exactly the hands that are inside.
* **Legs**: a capsule around each thigh (hip→knee), radius ``thigh × s`` with ``s`` the hip
  half-width; a hand inside it is pushed out radially from the thigh's axis (a hand resting on the
  thigh stays on its surface, not in it). The demo's first frame had the right hand in the thigh.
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
THIGH_RADIUS = 0.6
_THIGHS = ((NITE["L_HIP"], NITE["L_KNEE"]), (NITE["R_HIP"], NITE["R_KNEE"]))


def _torso_coords(P: np.ndarray, points: np.ndarray, lateral: float, depth: float):
    """Per point: (inside mask, axis point, lateral axis, depth axis, x, z, (x/a)² + (z/b)²)."""
    bottom = P[PELVIS]
    axis = P[NITE["NECK"]] - bottom
    length = float(np.sqrt(axis @ axis))
    axis = axis / max(length, 1e-9)
    shoulders = P[NITE["L_SHOULDER"]] - P[NITE["R_SHOULDER"]]
    ex = shoulders - float(shoulders @ axis) * axis
    width = float(np.sqrt(ex @ ex))
    ex = ex / max(width, 1e-9)
    ez = cross(axis, ex)
    rel = points - bottom
    t = rel @ axis
    centre = bottom + t[:, None] * axis
    x = rel @ ex                     # ex, ez ⟂ axis: the same as measuring from the axis point
    z = rel @ ez
    half = 0.5 * width
    a, b = max(lateral * half, 1e-9), max(depth * half, 1e-9)
    rho2 = (x / a) ** 2 + (z / b) ** 2
    inside = (t > TORSO_BOTTOM * length) & (t < length) & (rho2 < 1.0 - 1e-9) & (half > 1e-3)
    return inside, centre, ex, ez, x, z, rho2


def hands_inside_torso(P: np.ndarray, lateral: float = TORSO_LATERAL, depth: float = TORSO_DEPTH) -> np.ndarray:
    """(2,) bool: is the left / right hand inside the torso cylinder of the points ``P`` (16, 3)?"""
    return _torso_coords(P, P[list(HANDS)], lateral, depth)[0]


def _thigh_coords(P: np.ndarray, radius: float):
    """Per hand and thigh (2, 2): inside mask, the closest axis point, the radial offset, the radius."""
    hands = P[list(HANDS)]
    half = 0.5 * float(np.linalg.norm(P[NITE["L_HIP"]] - P[NITE["R_HIP"]]))
    r = radius * half
    a = np.array([P[h] for h, _ in _THIGHS])
    axis = np.array([P[k] for _, k in _THIGHS]) - a
    length2 = np.maximum((axis * axis).sum(axis=1), 1e-12)
    rel = hands[:, None, :] - a[None]
    t = np.clip((rel * axis[None]).sum(axis=2) / length2[None], 0.0, 1.0)
    closest = a[None] + t[..., None] * axis[None]
    radial = hands[:, None, :] - closest
    dist2 = (radial * radial).sum(axis=2)
    inside = (dist2 < r * r) & (half > 1e-3)
    return inside, closest, radial, dist2, r


def hands_inside_body(P: np.ndarray, lateral: float = TORSO_LATERAL, depth: float = TORSO_DEPTH,
                      thigh: float = THIGH_RADIUS) -> np.ndarray:
    """(2,) bool: is the left / right hand inside the torso cylinder or a thigh capsule of ``P``?"""
    return hands_inside_torso(P, lateral, depth) | _thigh_coords(P, thigh)[0].any(axis=1)


_HAND_IDX = np.array(HANDS)
_HIP_IDX = np.array([h for h, _ in _THIGHS])
_KNEE_IDX = np.array([k for _, k in _THIGHS])


def push_hands_out_of_legs(P: np.ndarray, thigh: float = THIGH_RADIUS, margin: float = 1.0
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Copy of ``P`` with hands inside a thigh capsule moved radially onto its surface; (2,) mask."""
    # fast reject (the common case): both hands farther from both thighs' ends than the thighs
    # are long plus the radius
    d = P[_HAND_IDX][:, None, :] - 0.5 * (P[_HIP_IDX] + P[_KNEE_IDX])[None]
    reach = 0.5 * np.sqrt(((P[_KNEE_IDX] - P[_HIP_IDX]) ** 2).sum(axis=1)) + thigh * 0.5 * np.sqrt(
        ((P[NITE["L_HIP"]] - P[NITE["R_HIP"]]) ** 2).sum())
    if ((d * d).sum(axis=2) > reach[None] ** 2).all():
        return P, np.zeros(2, dtype=bool)
    inside, closest, radial, dist2, r = _thigh_coords(P, thigh)
    moved = inside.any(axis=1)
    if not moved.any():
        return P, moved
    out = P.copy()
    for k, j in enumerate(HANDS):
        for leg in np.flatnonzero(inside[k]):
            d = out[j] - closest[k, leg]
            n = float(np.sqrt(d @ d))
            if n < 1e-9:        # on the axis: push sideways, away from the other thigh
                d = P[_THIGHS[leg][0]] - P[_THIGHS[1 - leg][0]]
                n = float(np.sqrt(d @ d))
            out[j] = closest[k, leg] + d * (r * (margin + 1e-6) / max(n, 1e-9))
    return out, moved


def push_hands_out_of_body(P: np.ndarray, lateral: float = TORSO_LATERAL, depth: float = TORSO_DEPTH,
                           thigh: float = THIGH_RADIUS, margin: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Hands pushed out of the torso, then out of the thighs; (2,) mask of hands moved."""
    out, a = push_hands_out_of_torso(P, lateral, depth, margin)
    out, b = push_hands_out_of_legs(out, thigh, margin)
    return out, a | b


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


def limit_table(limits: list) -> tuple:
    """Stack ``(joint, centre axis, half-angle, rest bone dir)`` limits for :func:`apply_joint_limits`."""
    if not limits:
        return (np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))
    return (np.array([lim[0] for lim in limits]), np.array([lim[1] for lim in limits]),
            np.cos(np.array([lim[2] for lim in limits])), np.array([lim[3] for lim in limits]),
            np.array([lim[2] for lim in limits]))


def apply_joint_limits(L: np.ndarray, table: tuple) -> list[int]:
    """Turn local rotations ``L`` (J, 3, 3) back into their cones, in place; returns the joints
    changed. ``table`` from :func:`limit_table`: joints, centre axes in the parent frame, cosines
    of the half-angles, rest bone directions (and the half-angles)."""
    joints, axes, cos_half, rest_dirs = table[:4]
    if len(joints) == 0:
        return []
    v = (L[joints] @ rest_dirs[:, :, None])[..., 0]
    c = (v * axes) @ np.ones(3)
    out = c < cos_half
    if not out.any():
        return []
    changed = []
    half = table[4]
    for k in np.flatnonzero(out):
        j, axis = int(joints[k]), axes[k]
        perp = v[k] - c[k] * axis
        n = float(np.sqrt(perp @ perp))
        perp = perp / n if n > 1e-9 else any_perpendicular(axis[None])[0]
        target = np.cos(half[k]) * axis + np.sin(half[k]) * perp
        L[j] = min_rotation(v[k][None], target[None])[0] @ L[j]
        changed.append(j)
    return changed
