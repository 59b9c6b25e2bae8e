"""Readers for the real Kinect skeleton datasets: CAD-60, UTKinect-Action3D, MSR Action3D.

Each reader returns a :class:`Take`: canonical NiTE-15 positions in metres in the canonical camera
frame (see :mod:`messages.joint_sets`), per-joint confidences, and stamps from the frame numbers
at the dataset's rate. Formats (from the datasets' own descriptions):

* **CAD-60** (Sung et al., ICRA 2012; OpenNI/NiTE): one row per frame, comma separated, trailing
  comma: ``frame, 11 × (3×3 orientation, orientation conf, x, y, z, position conf),
  4 × (x, y, z, position conf)`` — 171 numbers; millimetres; 15 joints in the order
  :data:`CAD60_JOINTS`; 30 Hz. Confidences are 0 or 1.
* **UTKinect-Action3D** (Xia et al., CVPRW 2012; Kinect SDK v1): ``frame_id, 20 × (x, y, z)`` in
  metres, whitespace separated; ``frame_id`` counts depth frames at 30 Hz, with irregular steps,
  duplicated ids (two skeletons stored for one depth frame) and possibly out-of-order ids; no
  confidence.
* **MSR Action3D** (Li et al., CVPRW 2010): 20 lines per frame, ``x y z v`` (horizontal, vertical,
  depth in metres; ``v`` in [0, 1] behaves like a confidence), joints in
  :data:`~nodes.bag.joint_mapping.MSR20_JOINTS` order, 15 Hz. Some frames are all zeros (the
  tracker lost the user): they are skipped and listed in ``Take.skipped``.

Frame-id handling (all readers): rows are sorted by frame id (stable), a repeated id keeps its
first row, and the later rows are counted in ``Take.duplicates``; stamps are
``start + (frame_id - first_id) / rate_hz``.

**Handedness.** All three files already have the canonical layout when read as is: +y up, +z away
from the sensor, and the joints labelled R at larger x than those labelled L. For the two Kinect
SDK datasets the labels are the performer's own (the right limb acts in MSR's one-armed actions
and in UTKinect's throws). For CAD-60 the data cannot decide between "performer's own labels in
a right-handed frame" and OpenNI's non-mirrored convention (x to the sensor's right, NiTE naming
joints as in a mirror) — the two are exact mirror images of each other, and no geometric test on
the skeleton tells them apart; in the brushing-teeth take the hand labelled L_HAND is the one at
the head, which fits a left-handed performer (CAD-60 has one) as well as the mirror convention.
We read CAD-60 as is (no change: the canonical layout, like the SDK sets); ``mirror=True``
(``--mirror``) negates x and swaps L/R for takes known to come from the other convention.
"""

from __future__ import annotations

import math

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from messages.joint_sets import NITE15_JOINTS, NITE15_MIRROR
from nodes.errors import UserError

from .joint_mapping import MSR_TO_SDK, sdk20_to_nite15

CAD60_JOINTS: tuple[str, ...] = (
    "HEAD", "NECK", "TORSO", "L_SHOULDER", "L_ELBOW", "R_SHOULDER", "R_ELBOW",
    "L_HIP", "L_KNEE", "R_HIP", "R_KNEE", "L_HAND", "R_HAND", "L_FOOT", "R_FOOT",
)
CAD60_TO_NITE = np.array([CAD60_JOINTS.index(n) for n in NITE15_JOINTS])
CAD60_RATE_HZ = 30.0
UTKINECT_RATE_HZ = 30.0
MSR_RATE_HZ = 15.0


@dataclass
class Take:
    """A skeleton sequence in the canonical joint set and frame."""
    source: str
    stamps: np.ndarray        # (T,) float64 seconds
    positions: np.ndarray     # (T, 15, 3) float32 metres, camera frame
    confidence: np.ndarray    # (T, 15) float32 in [0, 1]
    frame_ids: np.ndarray     # (T,) int64, the source's frame numbers
    rate_hz: float
    source_frames: int        # frames (rows or blocks) in the source file
    duplicates: int = 0       # rows dropped because their frame id was already seen
    reordered: bool = False   # frame ids were not increasing in the file
    skipped: list[int] = field(default_factory=list)  # frame ids skipped (all-zero frames)

    def summary(self) -> dict[str, str]:
        return {"source": self.source, "source_frames": str(self.source_frames),
                "frames": str(len(self.stamps)), "rate_hz": str(self.rate_hz),
                "duplicates": str(self.duplicates), "reordered": str(self.reordered).lower(),
                "skipped_frames": ",".join(map(str, self.skipped))}


def _read_lines(path: Path) -> list[str]:
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise UserError(f"{path}: cannot read: {e.strerror}") from None
    if not data.strip():
        raise UserError(f"{path}: line 1: file is empty, expected skeleton rows")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise UserError(f"{path}: line {line}: not a text file (byte {e.start} is not ASCII)") from None
    return text.splitlines()


def _numbers(path: Path, lineno: int, parts: list[str], expected: int, what: str) -> list[float]:
    if len(parts) != expected:
        raise UserError(f"{path}: line {lineno}: expected {expected} numbers ({what}), got {len(parts)}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        bad = next(p for p in parts if not _is_float(p))
        raise UserError(f"{path}: line {lineno}: {bad!r} is not a number ({what})") from None
    for i, v in enumerate(values):
        if not math.isfinite(v):  # one NaN would make a whole take's frames NaN downstream
            raise UserError(f"{path}: line {lineno}: value {i + 1} is {parts[i]!r}, not a finite number ({what})")
    return values


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _order(frame_ids: np.ndarray) -> tuple[np.ndarray, int, bool]:
    """Indices that sort rows by frame id keeping the first of each id; duplicates; reordered."""
    reordered = bool(np.any(np.diff(frame_ids) < 0))
    order = np.argsort(frame_ids, kind="stable")
    ids = frame_ids[order]
    keep = np.ones(len(ids), dtype=bool)
    keep[1:] = ids[1:] != ids[:-1]
    return order[keep], int((~keep).sum()), reordered


def _finish(source: str, ids: np.ndarray, P: np.ndarray, C: np.ndarray, rate: float, start: float,
            source_frames: int, skipped: list[int] | None = None) -> Take:
    keep, dups, reordered = _order(ids)
    ids, P, C = ids[keep], P[keep], C[keep]
    if len(ids) == 0:
        raise UserError(f"{source}: no usable frames")
    stamps = start + (ids - ids[0]) / rate
    return Take(source, stamps.astype(np.float64), np.ascontiguousarray(P, dtype=np.float32),
                np.ascontiguousarray(np.clip(C, 0.0, 1.0), dtype=np.float32), ids.astype(np.int64),
                rate, source_frames, dups, reordered, skipped or [])


def mirror_take(positions: np.ndarray, confidence: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mirror image: x negated and L/R joints swapped (see the module docstring)."""
    P = positions[..., NITE15_MIRROR, :].copy()
    P[..., 0] *= -1
    return P, confidence[..., NITE15_MIRROR]


def read_cad60(path: str | Path, *, start: float = 0.0, mirror: bool = False) -> Take:
    """Read a CAD-60 skeleton file (see the module docstring)."""
    path = Path(path)
    rows = []
    for lineno, line in enumerate(_read_lines(path), 1):
        s = line.strip()
        if not s or s == "END":  # the original release ends each file with "END"
            continue
        parts = s.rstrip(",").split(",")
        rows.append(_numbers(path, lineno, parts, 171, "a CAD-60 row: frame, 11 x 14 joint values, 4 x 4"))
    a = np.array(rows)
    with_orient = a[:, 1:155].reshape(-1, 11, 14)
    without = a[:, 155:171].reshape(-1, 4, 4)
    P = np.concatenate([with_orient[:, :, 10:13], without[:, :, 0:3]], axis=1) / 1000.0
    C = np.concatenate([with_orient[:, :, 13], without[:, :, 3]], axis=1)
    P, C = P[:, CAD60_TO_NITE], C[:, CAD60_TO_NITE]
    if mirror:
        P, C = mirror_take(P, C)
    return _finish(str(path), a[:, 0].astype(np.int64), P, C, CAD60_RATE_HZ, start, len(rows))


def read_utkinect(path: str | Path, *, start: float = 0.0, hand: str = "hand", foot: str = "ankle") -> Take:
    """Read a UTKinect-Action3D ``joints_sXX_eYY.txt`` file (see the module docstring)."""
    path = Path(path)
    rows = []
    for lineno, line in enumerate(_read_lines(path), 1):
        parts = line.split()
        if parts:
            rows.append(_numbers(path, lineno, parts, 61, "a UTKinect row: frame id, 20 x (x, y, z)"))
    a = np.array(rows)
    P, C = sdk20_to_nite15(a[:, 1:].reshape(-1, 20, 3), hand=hand, foot=foot)
    return _finish(str(path), a[:, 0].astype(np.int64), P, C, UTKINECT_RATE_HZ, start, len(rows))


def read_msr3d(path: str | Path, *, start: float = 0.0, hand: str = "hand", foot: str = "ankle") -> Take:
    """Read an MSR Action3D ``aXX_sYY_eZZ_skeleton3D.txt`` file (see the module docstring)."""
    path = Path(path)
    rows = []
    for lineno, line in enumerate(_read_lines(path), 1):
        parts = line.split()
        if parts:
            rows.append(_numbers(path, lineno, parts, 4, "an MSR Action3D joint line: x y z confidence"))
    if len(rows) % 20:
        raise UserError(f"{path}: line {len(rows)}: {len(rows)} joint lines is not a whole number of "
                        f"20-joint frames")
    a = np.array(rows).reshape(-1, 20, 4)
    zero = np.all(a[:, :, :3] == 0.0, axis=(1, 2))
    ids = np.arange(len(a))
    P, C = sdk20_to_nite15(a[~zero][:, MSR_TO_SDK, :3], a[~zero][:, MSR_TO_SDK, 3], hand=hand, foot=foot)
    return _finish(str(path), ids[~zero], P, C, MSR_RATE_HZ, start, len(a), ids[zero].tolist())


READERS = {"cad60": read_cad60, "utkinect": read_utkinect, "msr3d": read_msr3d}
