"""``bag import``: dataset files → bags of canonical ``/skeleton`` messages.

* ``cad60``, ``utkinect``, ``msr3d``: see :mod:`nodes.bag.datasets` (formats, rates, handedness)
  and :mod:`nodes.bag.joint_mapping` (20 → 15 joints).
* ``bvh``: forward kinematics and the CMU → NiTE-15 mapping of :mod:`nodes.bag.bvh` give the exact
  joint positions, written on ``/skeleton/truth``; the same positions seen through
  :func:`nodes.bag.sensor_model.simulate` go on ``/skeleton``, with one ``FrameLabel`` per frame
  on ``/skeleton/label`` (same stamp as the skeleton). The clip is downsampled from its own rate
  (CMU: 120 fps; the CC-rig clips: 60 fps) to ``rate_hz`` (default 30) by keeping every k-th frame,
  k = round(source rate / rate_hz) (4 and 2); the converter's T-pose reference frame at the start of
  some CMU clips is skipped unless ``keep_reference``.

Every bag gets a metadata record ``depthpuppet.import`` (source file, frame counts, duplicates,
skipped frames, sensor-model parameters). Stamps start at ``start`` (seconds since the epoch,
default 0) and ``log_time`` equals the stamp, so playback has the dataset's timing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import messages as msg

from nodes.errors import UserError

from .bagfile import BagWriter
from .datasets import READERS, Take

FORMATS = ("cad60", "utkinect", "msr3d", "bvh")
IMPORT_METADATA = "depthpuppet.import"


def write_take(take: Take, out: str | Path, *, topic: str = "/skeleton", extra: dict | None = None) -> int:
    """Write a :class:`Take` as Skeleton messages; returns the number written."""
    with BagWriter(out) as bag:
        for t in range(len(take.stamps)):
            bag.add(topic, msg.Skeleton(positions=take.positions[t], confidence=take.confidence[t],
                                        stamp=float(take.stamps[t])))
        bag.add_metadata(IMPORT_METADATA, {**take.summary(), **(extra or {})})
    return len(take.stamps)


def downsample_step(frame_time: float, rate_hz: float) -> int:
    """Keep every k-th frame: k = round(source rate / target rate), at least 1."""
    return max(1, int(round(1.0 / (frame_time * rate_hz))))


def import_bvh(path: str | Path, out: str | Path, *, rate_hz: float = 30.0, seed: int = 0,
               wrong_frame_rate: float = 0.02, kinds: tuple[str, ...] = ("swap", "snap", "garbage"),
               keep_reference: bool = False, start: float = 0.0, jitter: float = 1.0,
               bone_wobble: float = 1.0) -> dict:
    """Import a BVH clip: truth, simulated sensor view and labels. Returns the metadata written."""
    from nodes.bag.bvh import bvh_positions_nite15, read_bvh  # the retarget package's BVH support

    from .sensor_model import simulate
    if not (np.isfinite(rate_hz) and 0.1 <= rate_hz <= 1000.0):
        raise UserError(f"bag import: --rate-hz {rate_hz}: expected frames per second between 0.1 and 1000")
    _check_start(start)
    _check_text(path)
    clip = read_bvh(path)
    truth_all = bvh_positions_nite15(clip, include_reference=keep_reference)
    step = downsample_step(clip.frame_time, rate_hz)
    truth = truth_all[::step]
    dt = clip.frame_time * step
    try:
        sim = simulate(truth, 1.0 / dt, seed, wrong_frame_rate=wrong_frame_rate, kinds=tuple(kinds),
                       jitter=jitter, bone_wobble=bone_wobble)
    except ValueError as e:
        raise UserError(f"{path}: sensor model: {e}") from None
    ones = np.ones(15, dtype=np.float32)
    with BagWriter(out) as bag:
        for t in range(len(truth)):
            stamp = start + t * dt
            bag.add("/skeleton/truth", msg.Skeleton(positions=truth[t], confidence=ones, stamp=stamp))
            bag.add("/skeleton", msg.Skeleton(positions=sim.positions[t], confidence=sim.confidence[t], stamp=stamp))
            bag.add("/skeleton/label", msg.FrameLabel(kind=sim.kinds[t], joints=sim.joints[t], stamp=stamp))
        meta = {"source": str(path), "source_frames": str(clip.n_frames),
                "source_rate_hz": f"{1.0 / clip.frame_time:.6g}", "frames": str(len(truth)),
                "rate_hz": f"{1.0 / dt:.6g}", "downsample_step": str(step),
                "reference_frames_skipped": str(clip.n_frames - len(truth_all)),
                "wrong_frames": str(int(sim.wrong.sum())),
                **{f"sensor_model.{k}": str(v) for k, v in sim.params.items()}, "sensor_model.seed": str(seed)}
        bag.add_metadata(IMPORT_METADATA, meta)
    return meta


def _check_start(start: float) -> None:
    if not (np.isfinite(start) and 0.0 <= start < 4e9):
        raise UserError(f"bag import: --start {start}: expected seconds since the epoch (>= 0, finite)")


def _check_text(path: str | Path) -> None:
    """A one-line error for a binary or unreadable file, before a text parser sees it."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise UserError(f"{path}: cannot read: {e.strerror}") from None
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise UserError(f"{path}: line {line}: not a text file (byte {e.start} is not UTF-8)") from None


def import_file(fmt: str, path: str | Path, out: str | Path, **options) -> dict:
    """Import ``path`` in format ``fmt`` (one of :data:`FORMATS`) into the bag ``out``."""
    if fmt == "bvh":
        return import_bvh(path, out, **options)
    _check_start(options.get("start", 0.0))
    take = READERS[fmt](path, **options)
    write_take(take, out)
    return take.summary()
