"""The graph's /skeleton → /pose chain run offline: clean (filter on skeletons) → retarget →
filter (on poses), the same classes with the same settings as the running nodes.

A bag that holds only ``/skeleton`` (a recording of the sensor, or ``bag import``) is exported
by running its frames through what ``launch/demo.yaml`` runs: :class:`~nodes.filter.SkeletonFilter`,
:class:`~nodes.retarget.Retargeter`, :class:`~nodes.filter.PoseFilter`, each behind a
:class:`~nodes.filter.StreamClock`, built from the nodes' own parameters exactly as
``nodes/filter/node.py`` and ``nodes/retarget/node.py`` build them (the parameters arrive here
already validated by the nodes' parameter declarations: see ``nodes/export/cli.py``).

Streaming semantics follow the filter node: a message the clock drops is skipped, a reset
flushes what the lag holds back and restarts, missing frames are filled by prediction, a pause
longer than ``idle_flush`` (in stamp time, which is replay time at rate 1) flushes, and the end of
the take flushes the last ``lag`` frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Iterable, Iterator

import numpy as np

import messages as msg
from messages.joint_sets import NITE15, NITE15_JOINTS
from nodes.filter import (PoseFilter, PoseFilterConfig, SkeletonFilter, SkeletonFilterConfig,
                          StreamClock)
from nodes.retarget import Retargeter

__all__ = ["ChainFrame", "skeleton_filter", "pose_filter", "retargeter", "run_chain"]


@dataclass
class ChainFrame:
    """One /pose the graph would have published."""
    stamp: float
    rotations: np.ndarray        # (J, 4) float32 w, x, y, z
    root_translation: np.ndarray  # (3,) float32
    joint_flags: np.ndarray      # (J,) uint8
    flags: int


def skeleton_filter(p: SimpleNamespace) -> SkeletonFilter:
    """The filter node's skeleton filter (``input: skeleton``) for parameters ``p``."""
    return SkeletonFilter(SkeletonFilterConfig(
        window=p.window, lag=p.lag, delta=p.delta, predict_delta=p.predict_delta, smooth=p.smooth,
        reject_outliers=p.reject_outliers, gate_k=p.gate_k, gate_floor=p.gate_floor,
        gate_initial=max(p.gate_initial, p.gate_floor),
        max_rejected=p.max_rejected, confidence_threshold=p.confidence_threshold,
        rest_delta=p.rest_delta or None, rest_speed=p.rest_speed,
        motion_speed=max(p.motion_speed, p.rest_speed + 1e-6), rate_hz=p.rate or 30.0))


def pose_filter(p: SimpleNamespace, n_joints: int) -> PoseFilter:
    """The filter node's pose filter (``input: pose``) for parameters ``p``."""
    return PoseFilter(n_joints, PoseFilterConfig(
        window=p.window, lag=p.lag, delta=p.delta, predict_delta=p.predict_delta, smooth=p.smooth,
        reject_outliers=p.reject_outliers, gate_k=p.gate_k,
        gate_floor_rad=np.radians(p.gate_floor_deg), gate_floor_m=p.gate_floor,
        max_rejected=p.max_rejected))


def retargeter(rig, p: SimpleNamespace) -> Retargeter:
    """The retarget node's retargeter for parameters ``p`` (``floor_height`` 'auto' or metres)."""
    floor = None if p.floor_height == "auto" else float(p.floor_height)
    return Retargeter(rig, p.method, camera_up=[float(v) for v in p.camera_up], contact_fix=p.contact_fix,
                      hand_constraint=p.hand_constraint, joint_limits=p.joint_limits,
                      min_confidence=p.min_confidence, low_confidence=p.low_confidence, floor_height=floor)


class _FilterStage:
    """What ``FilterNode._handle`` does around a filter: clock, drops, resets, gaps, flushes."""

    def __init__(self, p: SimpleNamespace, make_filter) -> None:
        self.p = p
        self.make_filter = make_filter
        self.clock = StreamClock(p.rate, p.max_gap)
        self.filter = None
        self.last_stamp: float | None = None
        self.dropped = 0

    def feed(self, stamp: float, seq: int, publisher: int, step_args: tuple, tag: Any) -> list:
        out: list = []
        if self.filter is None:
            self.filter = self.make_filter()
        p = self.p
        if (p.idle_flush > 0 and self.last_stamp is not None and self.filter.pending
                and stamp - self.last_stamp > p.idle_flush):
            out += self.filter.flush()
            self.filter.reset()
            self.clock.reset()
        self.last_stamp = stamp
        d = self.clock.observe(stamp, seq, publisher)
        if d.action == "drop":
            self.dropped += 1
            return out
        if d.action == "reset":
            out += self.filter.flush()
            self.filter.reset()
        elif d.missing:
            out += self.filter.fill(d.missing)
        r = self.filter.step(*step_args, tag=tag, flags=d.flags)
        if r is None and self.filter.smoother.count == 0:
            self.dropped += 1
            return out
        if r is not None:
            out.append(r)
        return out

    def flush(self) -> list:
        return [] if self.filter is None else self.filter.flush()


def run_chain(skeletons: Iterable, rig, clean: SimpleNamespace, retarget: SimpleNamespace,
              filter: SimpleNamespace) -> Iterator[ChainFrame]:
    """Yield the /pose frames the graph publishes for ``skeletons`` (``messages.Skeleton``,
    in order, with their stamps, sequence numbers and publishers as recorded)."""
    clean_stage = _FilterStage(clean, lambda: skeleton_filter(clean))
    rt = retargeter(rig, retarget)
    pose_stage = _FilterStage(filter, lambda: pose_filter(filter, rig.n_joints))
    raw_seq = 0

    def cleaned_to_poses(items) -> Iterator[ChainFrame]:
        nonlocal raw_seq
        for out in items:
            src = out.tag
            predicted = (out.joint_flags & msg.FLAG_PREDICTED).astype(bool)
            conf = np.where(predicted, clean.predicted_confidence, src.confidence).astype(np.float32)
            positions = out.positions.astype(np.float32)
            result = rt.step(positions, conf, src.stamp)
            raw = result.to_message(rig.name, src.stamp)
            raw_seq += 1
            for f in pose_stage.feed(src.stamp, raw_seq, 1, (raw.rotations, raw.root_translation), raw):
                yield _frame(f)

    for m in skeletons:
        if m.joint_set != NITE15 or len(m.positions) != len(NITE15_JOINTS):
            continue          # the filter and retarget nodes drop these too
        yield from cleaned_to_poses(clean_stage.feed(
            m.stamp, m.seq, m.publisher, (m.positions, m.confidence), m))
    yield from cleaned_to_poses(clean_stage.flush())
    for f in pose_stage.flush():
        yield _frame(f)


def _frame(out) -> ChainFrame:
    src = out.tag
    return ChainFrame(stamp=float(src.stamp), rotations=out.rotations.astype(np.float32),
                      root_translation=out.root_translation.astype(np.float32),
                      joint_flags=(out.joint_flags | src.joint_flags).astype(np.uint8),
                      flags=int(out.flags | int(getattr(src, "flags", 0))))
