"""Initialisation and recovery by detection: place the body on the blob and test limb hypotheses.

The detection half of "registration + detection" (Wei, Zhang & Chai, SIGGRAPH Asia 2012 §5,
and the re-initialisation of Ganapathi et al. 2012): the torso is placed from the blob (feet on
the floor plane under the blob's centroid, height from the top of the blob's central column,
facing the camera), then every limb is tried in a fixed set of configurations (upper and lower
segment directions in the torso's frame) and the one that best explains the points and the
silhouette is kept. The tracker runs this on every limb at (re-)initialisation, and on single
limbs whose points the tracked fit stopped explaining (fast motion beyond ICP's reach).
"""

from __future__ import annotations

import numpy as np

from messages.joint_sets import J
from nodes.tracker.articulated_fit import SilhouetteField, _project, model_residuals
from nodes.tracker.body_model import BodyModel, place
from nodes.tracker.segmentation import Floor, Segment

_S2 = np.sqrt(0.5)
# limb hypotheses in the torso frame (x = performer's right, y = up, z = performer's back):
# (upper segment direction, lower segment direction); x is mirrored for the left side
_ARM = [((0, -1, 0), (0, -1, 0)), ((0.5, -0.87, 0), (0.5, -0.87, 0)), ((1, 0, 0), (1, 0, 0)),
        ((0.5, 0.87, 0), (0.5, 0.87, 0)), ((0.1, 1, 0), (0.1, 1, 0)), ((0, 0, -1), (0, 0, -1)),
        ((0, -_S2, -_S2), (0, -_S2, -_S2)), ((0, _S2, -_S2), (0, _S2, -_S2)),
        ((0, -1, 0), (0, 0, -1)), ((0, -1, 0), (-_S2, 0, -_S2)), ((1, 0, 0), (0, 1, 0)),
        ((1, 0, 0), (0, 0, -1)), ((0.3, -0.95, 0), (-0.7, 0.7, -0.2)), ((0, 0, -1), (0, 1, 0)),
        ((_S2, -_S2, 0), (-_S2, 0, -_S2)), ((1, 0, 0), (0, -1, 0)), ((0, 0, -1), (-1, 0, 0))]
_LEG = [((0, -1, 0), (0, -1, 0)), ((0.3, -0.95, 0), (0.3, -0.95, 0)), ((0, -_S2, -_S2), (0, -1, 0)),
        ((0, 0, -1), (0, -1, 0)), ((0, -_S2, -_S2), (0, -_S2, -_S2)), ((0, -0.95, 0.3), (0, -0.95, 0.3)),
        ((0, -1, 0), (0, -_S2, _S2)), ((_S2, -_S2, 0), (_S2, -_S2, 0)), ((0, 0, -1), (0, 0, -1)),
        ((-0.3, -0.95, 0), (-0.3, -0.95, 0))]
_LIMBS = {"L_ARM": (J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"], _ARM, -1.0),
          "R_ARM": (J["R_SHOULDER"], J["R_ELBOW"], J["R_HAND"], _ARM, 1.0),
          "L_LEG": (J["L_HIP"], J["L_KNEE"], J["L_FOOT"], _LEG, -1.0),
          "R_LEG": (J["R_HIP"], J["R_KNEE"], J["R_FOOT"], _LEG, 1.0)}
LIMBS = tuple(_LIMBS)


def torso_frame(X: np.ndarray) -> np.ndarray:
    """3×3 rows (right, up, back) of the torso of joints ``X``."""
    right = X[J["R_SHOULDER"]] - X[J["L_SHOULDER"]] + X[J["R_HIP"]] - X[J["L_HIP"]]
    hips = 0.5 * (X[J["L_HIP"]] + X[J["R_HIP"]])
    up = X[J["NECK"]] - hips
    up /= max(np.linalg.norm(up), 1e-9)
    right -= (right @ up) * up
    right /= max(np.linalg.norm(right), 1e-9)
    back = np.cross(right, up)
    return np.stack([right, up, back])


def score(X: np.ndarray, seg: Segment, body: BodyModel, field: SilhouetteField) -> float:
    """Share of points within 4 cm of the model minus the share of model samples off the silhouette."""
    e, _ = model_residuals(X, seg.points, body)
    explained = float((np.abs(e) < 0.04).mean())
    A, B = X[body.cap_a], X[body.cap_b]
    ts = np.linspace(0, 1, 4)
    Xs = (A[:, None, :] + ts[None, :, None] * (B - A)[:, None, :]).reshape(-1, 3)
    u, v = _project(Xs, seg.intrinsics)
    ui, vi = np.round(u).astype(int), np.round(v).astype(int)
    inb = (ui >= 0) & (ui < field.w) & (vi >= 0) & (vi < field.h)
    inside = np.zeros(len(Xs), bool)
    inside[inb] = seg.mask[vi[inb], ui[inb]]
    off = np.zeros(len(Xs), bool)
    off[inb] = seg.free[vi[inb], ui[inb]]
    # in front of the observed surface by > 10 cm = in free space too
    zo = np.zeros(len(Xs))
    zo[inb] = seg.z[vi[inb], ui[inb]]
    ahead = inside & (zo > 0) & (Xs[:, 2] < zo - 0.10)
    bad = off | ahead
    return explained - float(bad.sum() / max(inb.sum(), 1))


def limb_hypotheses(X: np.ndarray, body: BodyModel, limb: str) -> list[np.ndarray]:
    """Copies of ``X`` with ``limb`` placed in each configuration of its hypothesis set."""
    root, mid, end, hyps, side = _LIMBS[limb]
    R = torso_frame(X)
    l1 = np.linalg.norm(body.rest[root] - body.rest[mid])
    l2 = np.linalg.norm(body.rest[mid] - body.rest[end])
    out = []
    for d1, d2 in hyps:
        a = np.array(d1, float) * (side, 1, 1)
        b = np.array(d2, float) * (side, 1, 1)
        a /= np.linalg.norm(a)
        b /= np.linalg.norm(b)
        Y = X.copy()
        Y[mid] = X[root] + l1 * (a @ R)
        Y[end] = Y[mid] + l2 * (b @ R)
        out.append(Y)
    return out


def best_limbs(X: np.ndarray, seg: Segment, body: BodyModel, field: SilhouetteField,
               limbs=LIMBS) -> tuple[np.ndarray, float]:
    """``X`` with each of ``limbs`` set to its best-scoring hypothesis (the current one included)."""
    X = X.copy()
    best_score = score(X, seg, body, field)
    for limb in limbs:
        for Y in limb_hypotheses(X, body, limb):
            s = score(Y, seg, body, field)
            if s > best_score:
                best_score, X = s, Y
    return X, best_score


def estimate_height(seg: Segment, floor: Floor | None, default: float = 1.75) -> float:
    """Body height: the top of the blob above the floor (99.5th percentile of the points' heights,
    so a few stray pixels do not count); ``default`` without a floor (the body may be cut by the
    image). Arms raised above the head make it too tall: initialise on ordinary poses."""
    if floor is None:
        return default
    # the crown is usually lost to dropouts (hair, grazing angle): the top seen is ~95 % of the height
    return float(np.percentile(floor.distance(seg.points), 99.5)) / 0.95


def initial_pose(seg: Segment, floor: Floor | None, body: BodyModel, yaw: float = 0.0) -> np.ndarray:
    """The rest pose standing on the floor under the blob, facing the camera (no floor: the head
    at the top of the blob, upright in the image)."""
    if floor is not None:
        up = floor.normal
        origin = seg.centroid - floor.distance(seg.centroid[None])[0] * up
    else:
        up = np.array([0.0, 1.0, 0.0])
        top = seg.points[np.argmax(seg.points[:, 1])]
        origin = np.array([seg.centroid[0], top[1] - body.height, seg.centroid[2]])
    X = place(body.rest, origin, yaw, up)
    # the visible surface is the front: the joints lie about a torso half-depth behind it
    shift = np.median(seg.points[:, 2]) + 0.08 * body.height / 1.75 - X[J["TORSO"], 2]
    X[:, 2] += shift
    return X
