"""Checks on the time axis of a stream: duplicates, time going backwards, gaps.

The smoother assumes one sample per sensor period. :class:`StreamClock` looks at each message's
stamp and sequence number and says whether to accept it (and how many frames are missing before
it, to be filled by prediction), drop it (a duplicate or a small step back in time), or reset the
filter (a long gap, or a large step back in time such as a looping replay).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from messages.types import FLAG_GAP, FLAG_INVALID_INPUT


@dataclass(frozen=True)
class ClockDecision:
    action: str          # "accept" | "drop" | "reset"
    missing: int = 0     # frames missing before this one (accept only)
    flags: int = 0       # FLAG_* for this frame
    reason: str = ""


class StreamClock:
    def __init__(self, rate_hz: float = 0.0, max_gap_frames: int = 10, reset_backwards_s: float = 1.0):
        """``rate_hz`` 0 means estimate the period from the stream (median of recent steps)."""
        self.nominal = 1.0 / rate_hz if rate_hz > 0 else None
        self.max_gap_frames = max_gap_frames
        self.reset_backwards_s = reset_backwards_s
        self.steps: deque[float] = deque(maxlen=15)
        self.last_stamp: float | None = None
        self.last_seq: int | None = None
        self.last_publisher: int | None = None

    def reset(self) -> None:
        self.steps.clear()
        self.last_stamp = self.last_seq = self.last_publisher = None

    def period(self) -> float | None:
        if self.nominal is not None:
            return self.nominal
        return float(np.median(self.steps)) if len(self.steps) >= 3 else None

    def observe(self, stamp: float, seq: int = 0, publisher: int = 0) -> ClockDecision:
        if not math.isfinite(stamp):
            return ClockDecision("drop", flags=FLAG_INVALID_INPUT, reason=f"stamp is {stamp}")
        if self.last_stamp is None:
            self._remember(stamp, seq, publisher)
            return ClockDecision("accept")
        dt = stamp - self.last_stamp
        if dt <= 0:
            if dt < -self.reset_backwards_s:
                self.reset()
                self._remember(stamp, seq, publisher)
                return ClockDecision("reset", flags=FLAG_GAP | FLAG_INVALID_INPUT,
                                     reason=f"time went back by {-dt:.3f} s")
            return ClockDecision("drop", flags=FLAG_INVALID_INPUT,
                                 reason="duplicate stamp" if dt == 0 else f"time went back by {-dt * 1e3:.1f} ms")
        flags = 0
        seq_missing = 0
        if publisher == self.last_publisher and self.last_seq is not None and seq > self.last_seq + 1:
            seq_missing = seq - self.last_seq - 1
        period = self.period()
        time_missing = max(int(round(dt / period)) - 1, 0) if period else 0
        if seq_missing or time_missing:
            flags |= FLAG_GAP
        if time_missing > self.max_gap_frames:
            self.reset()
            self._remember(stamp, seq, publisher)
            return ClockDecision("reset", flags=flags, reason=f"gap of {dt:.3f} s")
        if time_missing == 0 and (period is None or dt < 1.5 * period):
            self.steps.append(dt)
        self._remember(stamp, seq, publisher)
        return ClockDecision("accept", missing=time_missing, flags=flags,
                             reason=f"{max(seq_missing, time_missing)} frame(s) missing" if flags else "")

    def _remember(self, stamp: float, seq: int, publisher: int) -> None:
        self.last_stamp, self.last_seq, self.last_publisher = stamp, seq, publisher
