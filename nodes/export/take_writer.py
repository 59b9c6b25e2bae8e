"""Writes a performance as it arrives: BVH line by line, the GLB at checkpoints and at the end.

The one place that turns a stream of poses into files, used by the ``export`` node (live) and the
``depthpuppet export`` verb (offline):

* a pose whose stamp is not after the previous one is skipped and counted (a clip has one time
  axis; a looping replay or a duplicate would fold it);
* **BVH** (:class:`~nodes.export.bvh_writer.BvhWriter`) has one fixed frame time: the take's
  period (given, or the median step of the stamps so far — rewritten in the header as it is
  learnt). A gap in the stamps of *k* missing periods is filled by holding the last pose *k*
  times (counted in ``held``), so BVH time stays the take's time;
* **GLB** (:func:`~nodes.export.gltf_writer.write_glb`) keys every pose at its own stamp (no
  filling needed: glTF keyframes carry their times), with the rig's mesh and its skin weights
  (``heat`` or ``artist``, the 4 influences the skin node uses). :meth:`TakeWriter.checkpoint`
  rewrites it atomically, so a crash keeps the last checkpoint.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nodes.errors import UserError

from .bvh_writer import UNITS, BvhWriter
from .gltf_writer import unit_normals, write_glb

__all__ = ["TakeWriter", "check_writable", "missing_periods"]

log = logging.getLogger(__name__)
#: a stamp gap is filled when it is at least this many periods long (jitter stays unfilled)
GAP_PERIODS = 1.5


def missing_periods(dt: float, period: float) -> int:
    """Frames missing in a step of ``dt`` seconds at ``period`` (0 for ordinary jitter)."""
    if not period > 0 or dt < GAP_PERIODS * period:
        return 0
    return max(int(round(dt / period)) - 1, 0)


def check_writable(path: str | Path, what: str) -> Path:
    """The output path, or a UserError naming it when it cannot be written (tried for real: a
    permission check alone says yes to root on a read-only file system)."""
    p = Path(path).expanduser()
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise UserError(f"{path}: {what}: is a directory, expected a file name")
    if not parent.is_dir():
        raise UserError(f"{path}: {what}: folder {parent} does not exist")
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as e:
        raise UserError(f"{path}: {what}: cannot write ({e.strerror})") from None
    if not existed:
        p.unlink()
    return p


class _Rows:
    """An append-only array (amortised doubling): the take so far without a stack per GLB write."""

    def __init__(self, shape: tuple[int, ...], dtype) -> None:
        self._data = np.empty((256, *shape), dtype=dtype)
        self.n = 0

    def append(self, row) -> None:
        if self.n == len(self._data):
            grown = np.empty((2 * len(self._data), *self._data.shape[1:]), dtype=self._data.dtype)
            grown[:self.n] = self._data
            self._data = grown
        self._data[self.n] = row
        self.n += 1

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, index):
        return self.view()[index]

    def view(self) -> np.ndarray:
        return self._data[:self.n]


@dataclass
class _Mesh:
    vertices: np.ndarray
    faces: np.ndarray
    indices: np.ndarray
    weights: np.ndarray
    normals: np.ndarray      # computed once: every checkpoint (and the final write) reuses them


class TakeWriter:
    """Poses in (``add``), BVH and/or GLB out. ``period`` 0 = learn it from the stamps."""

    def __init__(self, rig, *, bvh: str | Path | None = None, gltf: str | Path | None = None,
                 units: str = "m", weights: str = "heat", period: float = 0.0) -> None:
        if bvh is None and gltf is None:
            raise UserError("export: give a BVH and/or a glTF output file")
        if units not in UNITS:
            raise UserError(f"export: units: expected one of {', '.join(UNITS)}, got {units!r}")
        self.rig = rig
        self.bvh_path = None if bvh is None else check_writable(bvh, "BVH output")
        self.gltf_path = None if gltf is None else check_writable(gltf, "glTF output")
        self.period = float(period)
        self._learn_period = not period > 0
        self._steps: deque[float] = deque(maxlen=301)
        self.stamps = _Rows((), np.float64)
        self.rotations = _Rows((rig.n_joints, 4), np.float32)
        self.translations = _Rows((3,), np.float32)
        self.skipped = 0
        self.held = 0
        self.mesh: _Mesh | None = None
        self._gltf_frames = 0
        if self.gltf_path is not None and rig.mesh_path is not None:
            from nodes.skin.rig_weights import rig_weights
            sw = rig_weights(rig, weights)
            self.mesh = _Mesh(sw.vertices, sw.faces, sw.indices, sw.weights, unit_normals(sw.vertices, sw.faces))
        self.bvh = None
        if self.bvh_path is not None:
            try:
                self.bvh = BvhWriter(self.bvh_path, rig.joint_names, rig.parents, rig.rest_positions,
                                     rig.rest_tails, frame_time=self.period or 1.0 / 30.0, units=units)
            except OSError as e:
                raise UserError(f"{self.bvh_path}: BVH output: cannot write ({e.strerror})") from None

    @property
    def frames(self) -> int:
        return len(self.stamps)

    def add(self, stamp: float, rotations: np.ndarray, root_translation: np.ndarray) -> bool:
        """Take one pose; False when it was skipped (stamp not after the last one, not finite)."""
        stamp = float(stamp)
        q = np.asarray(rotations, dtype=np.float32)
        t = np.asarray(root_translation, dtype=np.float32)
        if q.shape != (self.rig.n_joints, 4) or t.shape != (3,):
            raise ValueError(f"expected ({self.rig.n_joints}, 4) rotations and (3,) translation, got {q.shape}, {t.shape}")
        if (not np.isfinite(stamp) or (len(self.stamps) and stamp <= self.stamps[-1])
                or not np.isfinite(q).all() or not np.isfinite(t).all()):
            self.skipped += 1
            return False
        if len(self.stamps):
            dt = stamp - self.stamps[-1]
            if self._learn_period:
                if not self.period or dt < GAP_PERIODS * self.period:
                    self._steps.append(dt)
                self.period = float(np.median(self._steps))
                if self.bvh is not None and len(self._steps) in (1, 3, 10, 30, 100, 300):
                    self.bvh.set_frame_time(self.period)
            hold = missing_periods(dt, self.period) if len(self._steps) >= 3 or not self._learn_period else 0
            if hold and self.bvh is not None:
                for _ in range(hold):
                    self.bvh.write_frame(self.rotations[-1], self.translations[-1])
                self.held += hold
        self.stamps.append(stamp)
        self.rotations.append(q)
        self.translations.append(t)
        if self.bvh is not None:
            self.bvh.write_frame(q, t)
        return True

    def checkpoint(self) -> bool:
        """Rewrite the GLB with everything so far (atomic); False when there was nothing new."""
        if self.gltf_path is None or self.frames == self._gltf_frames or not self.frames:
            return False
        m = self.mesh
        rig = self.rig
        try:
            self._write_glb(m, rig)
        except OSError as e:
            raise UserError(f"{self.gltf_path}: glTF output: cannot write ({e.strerror})") from None
        self._gltf_frames = self.frames
        return True

    def _write_glb(self, m, rig) -> None:
        write_glb(self.gltf_path, joint_names=rig.joint_names, parents=rig.parents,
                  rest_positions=rig.rest_positions, times=self.stamps.view(),
                  rotations=self.rotations.view(), root_translations=self.translations.view(),
                  vertices=None if m is None else m.vertices, faces=None if m is None else m.faces,
                  joint_indices=None if m is None else m.indices, joint_weights=None if m is None else m.weights,
                  normals=None if m is None else m.normals, name=rig.name)

    def close(self) -> None:
        """Final frame time and count in the BVH (first: it is quick), then the GLB with every frame."""
        if self.bvh is not None:
            if self._learn_period and self._steps:
                self.bvh.set_frame_time(self.period)
            self.bvh.close()
        self.checkpoint()

    def summary(self) -> str:
        parts = [f"{self.frames} frames"]
        if self.period:
            parts.append(f"{1.0 / self.period:.3g} Hz")
        if self.held:
            parts.append(f"{self.held} gap frames held in the BVH")
        if self.skipped:
            parts.append(f"{self.skipped} skipped (stamp not increasing)")
        outs = [str(p) for p in (self.bvh_path, self.gltf_path) if p is not None]
        return f"{' and '.join(outs)}: " + ", ".join(parts)
