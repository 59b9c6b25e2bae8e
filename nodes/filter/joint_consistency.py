"""Consistency between joints: bone lengths, and left/right swaps of limbs.

* **Bone lengths.** A body's bones keep their length; a joint snapped to a wrong place usually
  stretches or shrinks a bone attached to it. :class:`BoneLengths` keeps a running reference length
  per bone (exponential mean over accepted frames) and reports each joint's largest relative
  deviation over its bones.
* **Left/right swaps.** Trackers confuse the two arms or the two legs (symmetric body, occlusion).
  :func:`detect_swaps` compares, for each limb chain and each tail of it (e.g. knee+foot, foot), the
  distance of the measured joints to their predicted positions with the distance of the *mirrored*
  joints to the same predictions; a swap that explains the frame much better than the measurement as
  labelled is reported, and :func:`unswap` corrects it (the measurement is kept, not discarded).
"""

from __future__ import annotations

import numpy as np

from messages.joint_sets import J, NITE15_BONES, NITE15_MIRROR

#: Left-side limb chains of the NiTE 15-joint set, root first; each is tested with its mirror.
NITE15_LIMBS: tuple[tuple[int, ...], ...] = (
    (J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"]),
    (J["L_HIP"], J["L_KNEE"], J["L_FOOT"]),
)


class BoneLengths:
    def __init__(self, bones=NITE15_BONES, n_joints: int = 15, alpha: float = 0.05):
        self.bones = np.asarray(bones, dtype=int)
        self._parent, self._child = self.bones[:, 0].copy(), self.bones[:, 1].copy()
        self.n_joints = n_joints
        self.alpha = alpha
        self.reference: np.ndarray | None = None

    def reset(self) -> None:
        self.reference = None

    def lengths(self, x: np.ndarray) -> np.ndarray:
        d = x[self._child] - x[self._parent]
        return np.sqrt(np.einsum("ij,ij->i", d, d))

    def joint_deviation(self, x: np.ndarray) -> np.ndarray:
        """Per joint: the largest |ℓ − ℓ_ref| / ℓ_ref over its bones (0 before any reference)."""
        dev = np.zeros(self.n_joints)
        if self.reference is None:
            return dev
        rel = np.abs(self.lengths(x) - self.reference) / np.maximum(self.reference, 1e-3)
        np.maximum.at(dev, self.bones[:, 0], rel)
        np.maximum.at(dev, self.bones[:, 1], rel)
        return dev

    def update(self, x: np.ndarray, accepted: np.ndarray) -> None:
        ell = self.lengths(x)
        ok = accepted[self._parent] & accepted[self._child]
        if self.reference is None:
            if ok.all():
                self.reference = ell
            return
        self.reference += np.where(ok, self.alpha * (ell - self.reference), 0.0)


def _tails(chains):
    for chain in chains:
        for start in range(len(chain)):
            yield np.array(chain[start:])


_NITE15_GROUPS = tuple(_tails(NITE15_LIMBS))


def detect_swaps(x: np.ndarray, predicted: np.ndarray, ratio: float = 0.25, min_cost: float = 0.0,
                 mirror=NITE15_MIRROR, groups=_NITE15_GROUPS) -> np.ndarray:
    """Joint indices (left side) of the limb tail whose left/right swap best explains the frame.

    A tail (left joints ``g`` and their mirrors) counts when the summed squared distance of the
    swapped measurement to the prediction is below ``ratio`` × that of the measurement as labelled,
    and the latter exceeds ``min_cost`` (m²). Returns an empty array when no swap is found; at most
    one tail per limb.
    """
    mirror = np.asarray(mirror)
    found = []
    best: dict[int, tuple[float, np.ndarray]] = {}
    for g in groups:
        both = np.r_[g, mirror[g]]
        straight = np.sum((x[both] - predicted[both]) ** 2)
        swapped = np.sum((x[mirror[both]] - predicted[both]) ** 2)
        if straight > min_cost and swapped < ratio * straight:
            gain = straight - swapped
            limb = int(g[-1])
            if limb not in best or gain > best[limb][0]:
                best[limb] = (gain, g)
    for _, g in best.values():
        found.append(g)
    return np.concatenate(found) if found else np.zeros(0, dtype=int)


def unswap(x: np.ndarray, left_joints: np.ndarray, mirror=NITE15_MIRROR) -> np.ndarray:
    """``x`` with the given left joints exchanged with their mirrors (a copy)."""
    out = np.array(x, copy=True)
    if len(left_joints):
        m = np.asarray(mirror)[left_joints]
        out[left_joints], out[m] = x[m], x[left_joints]
    return out


def crossed_limbs(x: np.ndarray, limbs=NITE15_LIMBS, mirror=NITE15_MIRROR) -> np.ndarray:
    """Left joints (limb tails below the root) whose left→right direction opposes their limb roots'.

    With no history to compare with (the first frame of a take), this is the only swap evidence:
    a performer's left knee is normally on the same side of the body as the left hip. Crossed arms
    or legs also trigger it, so it is used only when nothing better is available.
    """
    mirror = np.asarray(mirror)
    out = []
    for chain in limbs:
        root = chain[0]
        side = x[mirror[root]] - x[root]
        tail = np.array(chain[1:])
        if np.all(np.einsum("ij,j->i", x[mirror[tail]] - x[tail], side) < 0):
            out.append(tail)
    return np.concatenate(out) if out else np.zeros(0, dtype=int)
