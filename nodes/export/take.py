"""A take's poses from a bag: its recorded ``/pose``, or its ``/skeleton`` through the graph's chain.

``/pose`` (the filtered poses the skin node draws) is used as recorded when the bag has it;
otherwise ``/skeleton`` goes through :func:`nodes.export.chain.run_chain` with the settings the
caller gives (the demo graph's, see ``nodes/export/cli.py``). Timing is the messages' own stamps
(the sensor frame each pose descends from). Frames whose stamp does not increase (a duplicate,
or a looping replay going back) are left out and counted: a BVH and a glTF clip have one time axis.

Everything a user can get wrong is a :class:`~nodes.errors.UserError` naming the bag: no /pose
nor /skeleton, poses of another rig or joint count than the one chosen.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

import messages as msg
from nodes.bag.bagfile import BagReader
from nodes.errors import UserError

from .chain import run_chain

__all__ = ["Take", "check_pose", "read_take", "frame_period"]


@dataclass
class Take:
    stamps: np.ndarray            # (T,) float64 seconds, strictly increasing
    rotations: np.ndarray         # (T, J, 4) float32 local w, x, y, z
    root_translations: np.ndarray  # (T, 3) float32 metres
    joint_flags: np.ndarray       # (T, J) uint8
    flags: np.ndarray             # (T,) int64
    source: str                   # "/pose" or "/skeleton"
    skipped: int = 0              # frames left out: stamp not after the previous one

    @property
    def n_frames(self) -> int:
        return len(self.stamps)

    @property
    def frame_time(self) -> float:
        return frame_period(self.stamps)


def frame_period(stamps: np.ndarray, default: float = 1.0 / 30.0) -> float:
    """The take's period: the median step between stamps (gaps and jitter do not move it)."""
    d = np.diff(np.asarray(stamps, dtype=np.float64))
    d = d[d > 0]
    return float(np.median(d)) if len(d) else default


def check_pose(rig, m: msg.Pose, where: str) -> None:
    """UserError unless ``m`` is a pose of ``rig`` (its name and joint count)."""
    if m.rig != rig.name or m.rotations.shape != (rig.n_joints, 4):
        raise UserError(f"{where}: /pose is for rig '{m.rig}' with {len(m.rotations)} joints; the rig "
                        f"{rig.path} is '{rig.name}' with {rig.n_joints} joints (choose the bag's rig with --rig)")


SOURCES = ("auto", "pose", "skeleton")


def read_take(path: str | Path, rig, *, clean=None, retarget=None, filter=None, source: str = "auto",
              progress: Callable[[str, int, int | None], None] | None = None) -> Take:
    """Read the poses of ``path`` for ``rig`` (see the module doc). ``clean``/``retarget``/
    ``filter`` are the node parameters for the /skeleton chain (``filter``: a /pose filter after
    retarget, None when the graph has none); ``source`` "pose" or "skeleton"
    insists on one topic ("auto": /pose when there is one); ``progress(stage, done, total)`` is
    called now and then (stage "read": messages so far; "chain": skeletons processed)."""
    if source not in SOURCES:
        raise ValueError(f"source: expected one of {SOURCES}, got {source!r}")
    reader = BagReader(path)
    poses: list[msg.Pose] = []
    skeletons: list[msg.Skeleton] = []
    n = 0
    topics = {"auto": ["/pose", "/skeleton"], "pose": ["/pose"], "skeleton": ["/skeleton"]}[source]
    for bm in reader.messages(topics):
        if bm.topic == "/pose" and bm.type_name == "Pose":
            m = bm.decode()
            if not poses:
                check_pose(rig, m, str(path))
            poses.append(m)
        elif bm.topic == "/skeleton" and bm.type_name == "Skeleton" and not poses:
            skeletons.append(bm.decode())
        n += 1
        if progress is not None and n % 64 == 0:
            progress("read", n, None)
    if progress is not None:
        progress("read", n, None)
    if poses:
        bad = next((m for m in poses if m.rig != rig.name or m.rotations.shape != (rig.n_joints, 4)), None)
        if bad is not None:
            check_pose(rig, bad, str(path))
        frames = [(m.stamp, m.rotations, m.root_translation, m.joint_flags, m.flags) for m in poses]
        source = "/pose"
    elif skeletons:
        if clean is None or retarget is None:
            raise ValueError("a /skeleton bag needs the clean and retarget parameters (and filter's, if any)")
        def fed():
            for k, m in enumerate(skeletons, 1):
                yield m
                if progress is not None and (k % 64 == 0 or k == len(skeletons)):
                    progress("chain", k, len(skeletons))
        frames = [(f.stamp, f.rotations, f.root_translation, f.joint_flags, f.flags)
                  for f in run_chain(fed(), rig, clean, retarget, filter)]
        source = "/skeleton"
        if not frames:
            raise UserError(f"{path}: /skeleton: none of {len(skeletons)} skeletons is a usable "
                            f"NiTE-15 skeleton (nothing to export)")
    else:
        found = sorted({c.topic for c in reader.channels.values()})
        wanted = " or ".join(topics)
        raise UserError(f"{path}: expected a {wanted} topic to export, the bag has "
                        f"{', '.join(found) if found else 'no topics'}")
    return _take(frames, source)


def _take(frames: list[tuple], source: str) -> Take:
    keep, last = [], -np.inf
    for f in frames:
        if np.isfinite(f[0]) and f[0] > last and np.isfinite(f[1]).all() and np.isfinite(f[2]).all():
            keep.append(f)
            last = f[0]
    stamps = np.array([f[0] for f in keep], dtype=np.float64)
    return Take(stamps=stamps,
                rotations=np.array([f[1] for f in keep], dtype=np.float32),
                root_translations=np.array([f[2] for f in keep], dtype=np.float32),
                joint_flags=np.array([f[3] for f in keep], dtype=np.uint8),
                flags=np.array([f[4] for f in keep], dtype=np.int64),
                source=source, skipped=len(frames) - len(keep))
