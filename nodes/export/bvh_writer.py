"""Biovision BVH writer for a rig and its poses, written incrementally (a crash keeps the frames).

Implements the BVH format as read by Blender, MotionBuilder and the CMU converters (Meredith &
Maddock, "Motion Capture File Formats Explained", 2001) and by :mod:`nodes.bag.bvh`:

* **Hierarchy**: the rig's joints, depth first. ``OFFSET`` of a joint = its rest head minus its
  parent's; the root's is 0 0 0 and its position channels are absolute (readers differ on
  whether a root OFFSET adds to them — Blender's does not, CMU's files use 0 — so 0 means the
  same to all); every
  leaf gets an ``End Site`` at its bone's tail (Blender draws the last bones from it).
  Whitespace in joint names becomes ``_`` (a BVH name is one token).
* **Channels**: the root has ``Xposition Yposition Zposition Zrotation Yrotation Xrotation``,
  every other joint ``Zrotation Yrotation Xrotation``: Euler angles in **degrees**, applied
  intrinsically in that order, ``R = Rz · Ry · Rx`` — the joint's local rotation relative to the
  rest pose (the rig's rest frames are aligned with the character frame, see
  :mod:`nodes.rig.forward_kinematics`, so a Pose's local quaternion *is* the BVH rotation).
  Angles are unwrapped frame to frame (the equivalent triple nearest the previous frame's), so
  curves in an animation tool have no 360° jumps.
* **Root position** = rest head of the root + the Pose's ``root_translation``.
* **Units**: ``m`` (default; Blender's importer at scale 1 gives a life-size character) or ``cm``
  (what MotionBuilder/Maya users usually expect); axes are the character frame (+y up).
  Writes 6 decimals: 1e-6° and 1e-6 units, far below the 0.01° the round trip must keep.
* **Frame time** (``Frame Time:``) = seconds per frame, the take's period.

Incremental writing: the header is written with a fixed-width ``Frames:`` field; each frame is
one line, written and flushed, after which the count in the header is rewritten in place. After
a crash (SIGKILL, power loss) the file therefore holds every complete line and a count that
never exceeds them — any BVH reader loads it. :meth:`BvhWriter.close` writes the final count.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

UNITS = {"m": 1.0, "cm": 100.0}
ROTATION_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")
EULER_SEQ = "ZYX"            # scipy: uppercase = intrinsic, matching R = Rz · Ry · Rx
DECIMALS = 6
_COUNT_WIDTH = 12            # digits reserved for the frame count / frame time in the header

__all__ = ["BvhWriter", "UNITS", "bvh_name", "depth_first", "quaternions_to_euler_zyx", "unwrap_euler"]


def bvh_name(name: str) -> str:
    """A joint name as one BVH token."""
    return "_".join(str(name).split()) or "joint"


def depth_first(parents: np.ndarray) -> list[int]:
    """Joint indices in depth-first order from the root (children in index order): the order
    in which the BVH hierarchy, and therefore each MOTION line, lists them."""
    parents = np.asarray(parents)
    kids: dict[int, list[int]] = {}
    for j, p in enumerate(parents):
        kids.setdefault(int(p), []).append(j)
    order: list[int] = []
    stack = list(reversed(kids.get(-1, [])))
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(kids.get(j, [])))
    return order


def quaternions_to_euler_zyx(rotations_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) w,x,y,z quaternions -> (..., 3) intrinsic Z, Y, X angles in degrees."""
    q = np.asarray(rotations_wxyz, dtype=np.float64)
    flat = q.reshape(-1, 4)
    eul = Rotation.from_quat(flat, scalar_first=True).as_euler(EULER_SEQ, degrees=True)
    return eul.reshape(q.shape[:-1] + (3,))


def unwrap_euler(angles: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """(J, 3) Z, Y, X degrees -> the equivalent triples nearest ``previous`` (J, 3).

    A rotation has two Euler triples in one sequence, ``(a, b, c)`` and ``(a+180, 180-b, c+180)``,
    each up to multiples of 360° per angle; pick, per joint, the candidate closest to the previous
    frame's angles (no jumps in an animation curve)."""
    a = np.asarray(angles, dtype=np.float64)
    if previous is None:
        return a
    alt = np.stack([a[:, 0] + 180.0, 180.0 - a[:, 1], a[:, 2] + 180.0], axis=1)
    best = None
    best_cost = None
    for cand in (a, alt):
        wrapped = cand + 360.0 * np.round((previous - cand) / 360.0)
        cost = np.abs(wrapped - previous).sum(axis=1)
        if best is None:
            best, best_cost = wrapped, cost
        else:
            take = cost < best_cost - 1e-9
            best = np.where(take[:, None], wrapped, best)
            best_cost = np.minimum(cost, best_cost)
    return best


class BvhWriter:
    """Write a rig's hierarchy, then one frame at a time (crash-safe, see the module doc).

    ``rest_positions`` are the rig's global rest heads (metres), ``rest_tails`` its bone ends
    (for the End Sites). Frames are given as a Pose's fields: ``rotations`` (J, 4) local w,x,y,z
    in the rig's joint order and ``root_translation`` (3,) metres.
    """

    def __init__(self, path: str | Path, joint_names, parents, rest_positions, rest_tails=None, *,
                 frame_time: float = 1.0 / 30.0, units: str = "m") -> None:
        if units not in UNITS:
            raise ValueError(f"units: expected one of {', '.join(UNITS)}, got {units!r}")
        if not frame_time > 0:
            raise ValueError(f"frame_time: expected > 0 s, got {frame_time!r}")
        self.path = Path(path)
        self.scale = UNITS[units]
        self.units = units
        self.parents = np.asarray(parents, dtype=np.int64)
        self.rest = np.asarray(rest_positions, dtype=np.float64)
        J = len(self.parents)
        if len(joint_names) != J or self.rest.shape != (J, 3):
            raise ValueError(f"expected {J} joint names and ({J}, 3) rest positions")
        self.joint_names = [bvh_name(n) for n in joint_names]
        self.order = depth_first(self.parents)
        self.root = int(self.order[0])
        tails = None if rest_tails is None else np.asarray(rest_tails, dtype=np.float64)
        self.frames = 0
        self.frame_time = float(frame_time)
        self._previous: np.ndarray | None = None
        self._fmt = f"{{:.{DECIMALS}f}}"
        header, self._count_at, self._time_at = self._header(tails)
        # "x" would refuse to overwrite; an export replaces an older file of the same name
        self._file = open(self.path, "w+b")
        self._file.write(header.encode())
        self._file.flush()
        self._end = self._file.tell()

    # ------------------------------------------------------------------ header
    def _header(self, tails) -> tuple[str, int, int]:
        lines = ["HIERARCHY"]
        kids = {j: [int(c) for c in np.flatnonzero(self.parents == j)] for j in range(len(self.parents))}
        depth = {}
        for j in self.order:
            p = int(self.parents[j])
            depth[j] = 0 if p < 0 else depth[p] + 1
        s = self.scale
        f = self._fmt
        stack: list[int] = []
        for j in self.order:
            while stack and stack[-1] != self.parents[j]:
                k = stack.pop()
                lines.append("  " * depth[k] + "}")
            ind = "  " * depth[j]
            p = int(self.parents[j])
            offset = np.zeros(3) if p < 0 else (self.rest[j] - self.rest[p]) * s
            lines.append(f"{ind}{'ROOT' if p < 0 else 'JOINT'} {self.joint_names[j]}")
            lines.append(f"{ind}{{")
            lines.append(f"{ind}  OFFSET {' '.join(f.format(v) for v in offset)}")
            if p < 0:
                lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition {' '.join(ROTATION_CHANNELS)}")
            else:
                lines.append(f"{ind}  CHANNELS 3 {' '.join(ROTATION_CHANNELS)}")
            if not kids[j]:
                end = (tails[j] - self.rest[j]) * s if tails is not None else np.array([0.0, 0.1 * s, 0.0])
                lines += [f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET {' '.join(f.format(v) for v in end)}",
                          f"{ind}  }}"]
            stack.append(j)
        while stack:
            k = stack.pop()
            lines.append("  " * depth[k] + "}")
        lines.append("MOTION")
        text = "\n".join(lines) + "\n"
        count_at = len(text.encode()) + len("Frames: ")
        text += "Frames: " + "0".ljust(_COUNT_WIDTH) + "\n"
        time_at = len(text.encode()) + len("Frame Time: ")
        text += "Frame Time: " + self._time_text(self.frame_time) + "\n"
        return text, count_at, time_at

    @staticmethod
    def _time_text(frame_time: float) -> str:
        return f"{frame_time:.{_COUNT_WIDTH - 3}f}"[:_COUNT_WIDTH].ljust(_COUNT_WIDTH)

    # ------------------------------------------------------------------ frames
    def motion_line(self, rotations: np.ndarray, root_translation: np.ndarray) -> str:
        """The MOTION line of one frame (updates the Euler unwrapping state)."""
        q = np.asarray(rotations, dtype=np.float64)
        if q.shape != (len(self.parents), 4):
            raise ValueError(f"expected ({len(self.parents)}, 4) rotations, got {q.shape}")
        eul = unwrap_euler(quaternions_to_euler_zyx(q), self._previous)
        self._previous = eul
        pos = (self.rest[self.root] + np.asarray(root_translation, dtype=np.float64)) * self.scale
        values = np.concatenate([pos, eul[self.order].ravel()])
        return " ".join(self._fmt.format(v) for v in values) + "\n"

    def write_frame(self, rotations: np.ndarray, root_translation: np.ndarray) -> None:
        """Append one frame and make it durable in the file (line, then the header's count)."""
        line = self.motion_line(rotations, root_translation).encode()
        f = self._file
        f.seek(self._end)
        f.write(line)
        self._end += len(line)
        self.frames += 1
        f.seek(self._count_at)
        f.write(str(self.frames).ljust(_COUNT_WIDTH).encode())
        f.flush()

    def set_frame_time(self, frame_time: float) -> None:
        """Rewrite ``Frame Time:`` (a live export learns the rate from the stream)."""
        if not frame_time > 0:
            return
        self.frame_time = float(frame_time)
        self._file.seek(self._time_at)
        self._file.write(self._time_text(self.frame_time).encode())
        self._file.flush()

    def close(self) -> None:
        if self._file.closed:
            return
        self._file.seek(self._count_at)
        self._file.write(str(self.frames).ljust(_COUNT_WIDTH).encode())
        self._file.flush()      # no fsync: it can take seconds on a busy disk, and a stop must be quick
        self._file.close()

    def __enter__(self) -> "BvhWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
