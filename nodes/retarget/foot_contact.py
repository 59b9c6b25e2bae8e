"""Foot contact: a planted foot does not slide (the paper's "shake", §4).

Detection on the performer (ALGORITHMS.md §1): a foot is planted when it is low (ankle within
``height`` of the ankle level of the floor) and slow (horizontal speed below ``speed``), with
hysteresis so contact does not chatter. Correction on the character: while a foot is planted its
position on the character is pinned where it was when contact began, by shifting the root
horizontally by the foot's drift; the shift is kept after the contact ends (the character walks
its own stride), so the root never jumps. In double support the foot planted first is pinned.
"""

from __future__ import annotations

import numpy as np


class FootContact:
    def __init__(self, height: float = 0.04, speed: float = 0.25, release_height: float = 0.06,
                 release_speed: float = 0.5):
        self.height, self.speed = height, speed
        self.release_height, self.release_speed = release_height, release_speed
        self.planted = np.zeros(2, dtype=bool)
        self.since = np.zeros(2)                  # frames each foot has been planted
        self.anchor = np.zeros((2, 3))
        self.offset = np.zeros(3)                 # accumulated horizontal root correction
        self._last = None

    def reset(self) -> None:
        self.planted[:] = False
        self.since[:] = 0
        self.offset[:] = 0.0
        self._last = None

    def detect(self, feet_height: np.ndarray, feet_horizontal: np.ndarray, dt: float) -> np.ndarray:
        """Update contact from the performer's feet: heights above ankle level (2,), horizontal
        positions (2, 3) in any frame, frame interval ``dt`` seconds. Returns the planted mask."""
        if self._last is None or dt <= 0:
            speed = np.zeros(2)
        else:
            speed = np.linalg.norm(feet_horizontal - self._last, axis=1) / dt
        self._last = feet_horizontal.copy()
        enter = (feet_height < self.height) & (speed < self.speed)
        stay = (feet_height < self.release_height) & (speed < self.release_speed)
        self.planted = np.where(self.planted, stay, enter)
        self.since = np.where(self.planted, self.since + 1, 0)
        return self.planted

    def correct(self, feet_char: np.ndarray, horizontal: np.ndarray, newly: np.ndarray) -> np.ndarray:
        """Given the character's feet (2, 3) placed with the current offset, return the extra
        horizontal root shift that keeps planted feet on their anchors (and update the offset).
        ``horizontal`` is the (3, 3) projector onto the character's floor plane; ``newly`` marks
        feet whose contact began this frame (their anchor is set here)."""
        for k in range(2):
            if newly[k]:
                self.anchor[k] = feet_char[k]
        if not self.planted.any():
            return np.zeros(3)
        # One root shift cannot pin two feet whose stride differs from the performer's: pin the
        # foot that has been down longer (the stance foot); the landing foot is pinned once the
        # other lifts.
        k = int(np.argmax(np.where(self.planted, self.since, -1)))
        shift = -(horizontal @ (feet_char[k] - self.anchor[k]))
        self.offset += shift
        return shift
