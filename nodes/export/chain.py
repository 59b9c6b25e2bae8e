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
from nodes.filter import StreamClock
from nodes.filter.from_params import pose_filter_from_params, skeleton_filter_from_params
from nodes.retarget.from_params import retargeter_from_params

__all__ = ["ChainFrame", "run_chain"]


@dataclass
class ChainFrame:
    """One /pose the graph would have published."""
    stamp: float
    rotations: np.ndarray        # (J, 4) float32 w, x, y, z
    root_translation: np.ndarray  # (3,) float32
    joint_flags: np.ndarray      # (J,) uint8
    flags: int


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
              filter: SimpleNamespace | None = None) -> Iterator[ChainFrame]:
    """Yield the /pose frames the graph publishes for ``skeletons`` (``messages.Skeleton``,
    in order, with their stamps, sequence numbers and publishers as recorded). ``filter``: the
    parameters of a /pose filter stage after retarget, when the graph has one (the shipped graphs
    do not: the retarget publishes /pose)."""
    clean_stage = _FilterStage(clean, lambda: skeleton_filter_from_params(clean))
    rt = retargeter_from_params(retarget, rig)
    pose_stage = (_FilterStage(filter, lambda: pose_filter_from_params(filter, rig.n_joints))
                  if filter is not None else None)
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
            if pose_stage is None:
                yield ChainFrame(stamp=float(src.stamp), rotations=raw.rotations, root_translation=raw.root_translation,
                                 joint_flags=raw.joint_flags.astype(np.uint8), flags=int(raw.flags))
                continue
            for f in pose_stage.feed(src.stamp, raw_seq, 1, (raw.rotations, raw.root_translation), raw):
                yield _frame(f)

    for m in skeletons:
        if m.joint_set != NITE15 or len(m.positions) != len(NITE15_JOINTS):
            continue          # the filter and retarget nodes drop these too
        yield from cleaned_to_poses(clean_stage.feed(
            m.stamp, m.seq, m.publisher, (m.positions, m.confidence), m))
    yield from cleaned_to_poses(clean_stage.flush())
    for f in pose_stage.flush() if pose_stage is not None else ():
        yield _frame(f)


def _frame(out) -> ChainFrame:
    src = out.tag
    return ChainFrame(stamp=float(src.stamp), rotations=out.rotations.astype(np.float32),
                      root_translation=out.root_translation.astype(np.float32),
                      joint_flags=(out.joint_flags | src.joint_flags).astype(np.uint8),
                      flags=int(out.flags | int(getattr(src, "flags", 0))))
