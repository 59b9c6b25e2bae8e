"""Motion for the depth simulator: a clip turned into the body's joint rotations at the camera rate.

Sources (:func:`load_motion`):

* a **BVH** file (``shared/data/mocap``): :func:`nodes.bag.bvh.bvh_positions_nite15` gives the
  15 NiTE joint positions (performer facing the sensor, +y up), which the project's retarget
  (:class:`nodes.retarget.Retargeter`, with the clip's floor given) turns into the rig's Pose —
  so any body performs any clip with its own proportions;
* an **MCAP bag** with ``/pose`` (``messages.Pose``) of the same rig as the body: used as it is;
  otherwise ``/skeleton/truth`` or ``/skeleton`` (NiTE-15 positions, e.g. from ``bag import``
  or a recording), retargeted like a BVH.

Frames are taken at ``rate`` Hz (the source frame nearest to each k/rate s). The result is a
:class:`Motion`: stamps from 0, local rotations (T, J, 4) w x y z, root translations (T, 3), in
the character frame (see :mod:`nodes.rig.forward_kinematics`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from messages.joint_sets import J as NITE
from nodes.errors import UserError
from nodes.paths import resolve
from nodes.retarget import Retargeter

#: Ankle joint height above the floor assumed when the floor is taken from a clip's ankles (m).
ANKLE_HEIGHT_M = 0.08


@dataclass
class Motion:
    stamps: np.ndarray            # (T,) s from the first frame
    rotations: np.ndarray         # (T, J, 4) float64 w x y z
    root_translation: np.ndarray  # (T, 3) float64, character frame
    source: str
    source_frames: int
    kind: str                     # bvh | pose | skeleton

    def __len__(self) -> int:
        return len(self.stamps)


def resample_indices(stamps: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the frames nearest to 0, 1/rate, 2/rate, … within ``stamps`` (relative, sorted)."""
    t = np.asarray(stamps, dtype=np.float64) - stamps[0]
    if len(t) == 1:
        return np.zeros(1, dtype=np.int64)
    targets = np.arange(0.0, t[-1] + 0.5 / rate, 1.0 / rate)
    i = np.clip(np.searchsorted(t, targets), 1, len(t) - 1)
    i -= (targets - t[i - 1]) < (t[i] - targets)
    return i


def positions_to_motion(positions: np.ndarray, stamps: np.ndarray, rig, source: str, kind: str,
                        source_frames: int, confidence: np.ndarray | None = None) -> Motion:
    """Retarget (T, 15, 3) NiTE positions (+y up, performer facing −z) onto ``rig``."""
    P = np.asarray(positions, dtype=np.float64)
    feet = P[:, [NITE["L_FOOT"], NITE["R_FOOT"]], 1]
    good = np.isfinite(feet).all(axis=1) & (np.abs(P).sum(axis=(1, 2)) > 0)
    if not good.any():
        raise UserError(f"{source}: no frame with usable joint positions")
    floor = float(np.percentile(feet[good].min(axis=1), 2)) - ANKLE_HEIGHT_M
    rt = Retargeter(rig, floor_height=floor, ankle_height=ANKLE_HEIGHT_M)
    T = len(P)
    rot = np.empty((T, rig.n_joints, 4))
    tr = np.empty((T, 3))
    for t in range(T):
        r = rt.step(P[t], None if confidence is None else confidence[t], float(stamps[t]))
        rot[t], tr[t] = r.rotations, r.root_translation
    return Motion(np.asarray(stamps, dtype=np.float64) - stamps[0], rot, tr, source, source_frames, kind)


def load_motion(source: str | Path, rig, rate: float = 30.0) -> Motion:
    """The :class:`Motion` of a BVH file or MCAP bag for ``rig`` (see the module docstring)."""
    if not (np.isfinite(rate) and 0 < rate <= 1000):
        raise UserError(f"rate: expected 0 < rate <= 1000 Hz, got {rate!r}")
    path = resolve(source, "clip")
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        from nodes.bag.bvh import bvh_positions_nite15, read_bvh
        clip = read_bvh(path)
        pos = bvh_positions_nite15(clip)
        stamps = np.arange(len(pos)) * clip.frame_time
        if len(pos) == 0:
            raise UserError(f"{path}: MOTION: no frames")
        idx = resample_indices(stamps, rate)
        return positions_to_motion(pos[idx], stamps[idx], rig, str(path), "bvh", clip.n_frames)
    if suffix == ".mcap":
        return _bag_motion(path, rig, rate)
    raise UserError(f"{path}: clip: expected a .bvh file or an .mcap bag with /pose or /skeleton")


def _bag_motion(path: Path, rig, rate: float) -> Motion:
    from nodes.bag.bagfile import BagReader
    reader = BagReader(path, allow_truncated=True)
    poses, skeletons = [], {"/skeleton/truth": [], "/skeleton": []}
    other_rigs = set()
    for m in reader.messages(["/pose", "/skeleton/truth", "/skeleton"]):
        try:
            d = m.decode()
        except Exception:   # a malformed message in a bag is skipped, as the nodes do
            continue
        if m.topic == "/pose":
            if d.rig == rig.name and d.rotations.shape == (rig.n_joints, 4):
                poses.append((d.stamp, np.array(d.rotations, dtype=np.float64), np.array(d.root_translation, dtype=np.float64)))
            else:
                other_rigs.add(d.rig)
        elif d.positions.shape == (15, 3):
            skeletons[m.topic].append((d.stamp, np.array(d.positions, dtype=np.float64), np.array(d.confidence)))
    if poses:
        poses.sort(key=lambda p: p[0])
        stamps = np.array([p[0] for p in poses])
        idx = resample_indices(stamps, rate)
        return Motion(stamps[idx] - stamps[idx[0]], np.stack([poses[i][1] for i in idx]),
                      np.stack([poses[i][2] for i in idx]), str(path), len(poses), "pose")
    for topic in ("/skeleton/truth", "/skeleton"):
        frames = sorted(skeletons[topic], key=lambda f: f[0])
        if frames:
            stamps = np.array([f[0] for f in frames])
            idx = resample_indices(stamps, rate)
            return positions_to_motion(np.stack([frames[i][1] for i in idx]), stamps[idx], rig, str(path),
                                       "skeleton", len(frames), np.stack([frames[i][2] for i in idx]))
    rigs = f" (its /pose is for rig {', '.join(sorted(other_rigs))}, not {rig.name})" if other_rigs else ""
    raise UserError(f"{path}: expected /pose messages of rig {rig.name!r} or /skeleton(/truth) messages{rigs}")
