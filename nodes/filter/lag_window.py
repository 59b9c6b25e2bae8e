"""What both fixed-lag filters keep about the frames inside their lag window, in one place.

The /skeleton filter (:mod:`skeleton_filter`) and the /pose filter (:mod:`pose_filter`) both push
cleaned frames into a :class:`fixed_lag_smoother.FixedLagSmoother` and emit the frame ``lag`` back.
Until it is emitted, a frame's decisions can still be revised (a rejected joint re-acquired from its
measurements, a take-back), so for every ring slot of the smoother they keep the same things: the
measured values (as received), the per-joint and frame flags, the caller's tag, the confidence, and
whether the slot holds a real input or a gap filled by prediction. :class:`LagWindow` is that
history with the operations on it: push and emit, pending frames, restoring measurements into the
history, filling gaps and flushing at the end of a stream. A filter subclasses it and provides
``_emit(out, slot)`` (its output type) and, if its channels need it, ``_after_fill(p)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from messages.types import FLAG_OUTLIER, FLAG_PREDICTED

from .fixed_lag_smoother import FixedLagSmoother


class LagWindow(ABC):
    def __init__(self, smoother: FixedLagSmoother, n_joints: int, channel_shape: tuple, emit_lag: int,
                 max_rejected: int):
        self.smoother = smoother
        self.n = n_joints
        self.emit_lag = emit_lag
        self._max_rejected = max_rejected
        w = smoother.window
        self._measured = np.zeros((w,) + tuple(channel_shape))   # inputs as received, same slots
        self._flags = np.zeros((w, n_joints), dtype=np.uint8)
        self._frame_flags = np.zeros(w, dtype=np.int64)
        self._confidence = np.zeros((w, n_joints))
        self._tags: list[Any] = [None] * w
        self._real = np.zeros(w, dtype=bool)
        self._last_measured = None

    def _reset_window(self) -> None:
        self.smoother.reset()
        self._real[:] = False

    @property
    def pending(self) -> int:
        """Real frames pushed but not yet emitted."""
        s = self.smoother
        n = min(s.count, self.emit_lag)
        return int(sum(self._real[(s.newest - k) % s.window] for k in range(n)))

    def _real_slots(self, span: int) -> list[int]:
        s = self.smoother
        span = min(span, s.count, s.window)
        return [slot for slot in ((s.newest - k) % s.window for k in range(span)) if self._real[slot]]

    def _restore_measurements(self, channels: np.ndarray, span: int | None = None, rebuild: bool = True,
                              keep_frame_flag: bool = False) -> None:
        """Put the measurements of ``channels`` (a mask or indices over the smoother's channels) of
        the last ``span`` (default ``max_rejected``) frames back into the history and clear their
        outlier flags; with ``rebuild``, older slots get the oldest of them (what came before is
        not to be trusted). Channels past the joints (the /pose filter's root) have no flags; with
        ``keep_frame_flag`` the frame keeps its outlier flag (the restored channel's was not per joint)."""
        s = self.smoother
        span = self._max_rejected if span is None else span
        slots = self._real_slots(span)
        if not slots:
            return
        ch = np.asarray(channels)
        joints = ch[:self.n] if ch.dtype == bool else ch[ch < self.n]
        for slot in slots:
            s.buffer[slot, channels] = self._measured[slot, channels]
            self._flags[slot, joints] &= ~np.uint8(FLAG_OUTLIER | FLAG_PREDICTED)
            if not keep_frame_flag and not (self._flags[slot] & FLAG_OUTLIER).any():
                self._frame_flags[slot] &= ~FLAG_OUTLIER
        if rebuild:
            oldest = self._measured[slots[-1], channels]
            for k in range(min(span, s.count, s.window), s.window):
                s.buffer[(s.newest - k) % s.window, channels] = oldest

    def _push(self, cleaned, jflags, flags, tag, real, confidence=None):
        """Push a cleaned frame; return the frame it emits (``_emit``), if any."""
        s = self.smoother
        out = s.push(cleaned)
        slot = s.newest
        self._measured[slot] = self._last_measured if real else cleaned
        self._flags[slot] = jflags
        self._frame_flags[slot] = flags
        self._confidence[slot] = 0.0 if confidence is None else confidence
        self._tags[slot] = tag
        self._real[slot] = real
        if out is None:
            return None
        lag_slot = (slot - self.emit_lag) % s.window
        if not self._real[lag_slot]:
            return None
        return self._emit(out, lag_slot)

    @abstractmethod
    def _emit(self, out: np.ndarray, slot: int):
        """The filter's output for the smoothed channels ``out`` of the frame in ``slot``."""

    def _after_fill(self, predicted: np.ndarray) -> None:
        """Called after each predicted frame pushed by :meth:`fill`."""

    def fill(self, frames: int = 1) -> list:
        """Push ``frames`` predicted frames for input that never arrived (a gap); return what they emit."""
        outs = []
        for _ in range(frames):
            p = self.smoother.predict()
            if p is None:
                break
            jf = np.full(self.n, FLAG_PREDICTED, dtype=np.uint8)
            o = self._push(p, jf, FLAG_PREDICTED, None, real=False)
            self._after_fill(p)
            if o is not None:
                outs.append(o)
        return outs

    def flush(self) -> list:
        """Emit the frames still held back by the lag (extrapolating past the last input)."""
        return self.fill(self.emit_lag) if self.pending else []
