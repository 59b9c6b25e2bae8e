"""Foot contact: a planted foot does not slide (the paper's "shake", §4), and the root does not drift.

Detection on the performer (ALGORITHMS.md §1): a foot is planted when it is low (ankle within
``height`` of the ankle level of the floor) and slow (horizontal speed below ``speed``), with
hysteresis so contact does not chatter. Only a *measured* foot can be planted: one the filter or
the guard predicted or held (``usable`` False) never is, and a planted foot that becomes one is
released — a held foot looks perfectly still and would pin the character while the performer walks
on. It is released too when the foot rises (a jump, a running flight phase) or moves faster.

Correction on the character: the root follows the performer's (leg-ratio-scaled) path exactly —
nothing accumulates, so there is no drift. While a foot is planted, its leg is bent by two-bone IK
so the ankle stays where it landed (:meth:`targets` gives the IK target); a pin that would stretch
the leg more than ``release_distance`` from the foot's own place is let go. When the foot lifts,
the remaining correction fades out over a few frames (factor ``fade`` per frame), so the foot does
not pop back to where the root puts it; a foot down again within ``resume_frames`` near its pin
keeps the pin (the contact flickered).
"""

from __future__ import annotations

import numpy as np


class FootContact:
    def __init__(self, height: float = 0.04, speed: float = 0.25, release_height: float = 0.06,
                 release_speed: float = 0.5, release_distance: float = 0.12, fade: float = 0.6,
                 resume_frames: int = 4):
        self.height, self.speed = height, speed
        self.release_height, self.release_speed = release_height, release_speed
        self.release_distance, self.fade = release_distance, fade
        self.planted = np.zeros(2, dtype=bool)
        self.since = np.zeros(2)                  # frames each foot has been planted
        self.anchor = np.zeros((2, 3))
        self.pull = np.zeros((2, 3))              # correction still being faded out after a release
        self._pinned = np.zeros(2, dtype=bool)    # planted as of the last targets() call
        self._released_for = np.full(2, 10 ** 6)  # frames since each foot's last release
        self.resume_frames = resume_frames
        self._last = None

    def reset(self) -> None:
        self.planted[:] = False
        self._pinned[:] = False
        self._released_for[:] = 10 ** 6
        self.since[:] = 0
        self.pull[:] = 0.0
        self._last = None

    def detect(self, feet_height: np.ndarray, feet_horizontal: np.ndarray, dt: float,
               usable: np.ndarray | None = None) -> np.ndarray:
        """Update contact from the performer's feet: heights above ankle level (2,), horizontal
        positions (2, 3) in any frame, frame interval ``dt`` seconds, which feet were measured
        (not predicted / held). Returns the planted mask."""
        if self._last is None or dt <= 0:
            speed = np.zeros(2)
        else:
            speed = np.linalg.norm(feet_horizontal - self._last, axis=1) / dt
        self._last = feet_horizontal.copy()
        enter = (feet_height < self.height) & (speed < self.speed)
        stay = (feet_height < self.release_height) & (speed < self.release_speed)
        self.planted = np.where(self.planted, stay, enter)
        if usable is not None:
            self.planted &= usable
        self.since = np.where(self.planted, self.since + 1, 0)
        return self.planted

    def targets(self, feet_char: np.ndarray, horizontal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the character's feet (2, 3, placed by the root) should be: (targets (2, 3), active
        (2,) mask). ``horizontal`` is the (3, 3) projector onto the character's floor plane."""
        newly = self.planted & ~self._pinned
        miss = (self.anchor - feet_char) @ horizontal.T
        for k in np.flatnonzero(newly):
            # down again within a few frames of a release, near where it was pinned: the contact
            # only flickered (a noisy height or speed): keep the pin, or the foot would step
            resume = (self._released_for[k] <= self.resume_frames
                      and miss[k] @ miss[k] < (0.5 * self.release_distance) ** 2)
            if not resume:
                self.anchor[k] = feet_char[k]
                miss[k] = 0.0
            self.pull[k] = 0.0
        far = self.planted & ((miss * miss).sum(axis=1) > self.release_distance ** 2)
        if far.any():                          # the pin would tear the leg: the foot did move
            self.planted &= ~far
            self.since[far] = 0
        released = self._pinned & ~self.planted
        self.pull[released] = miss[released]
        self._released_for = np.where(released, 0, self._released_for + 1)
        self.pull[~self.planted & ~released] *= self.fade
        self._pinned = self.planted.copy()
        out = feet_char.copy()
        out[self.planted] = feet_char[self.planted] + miss[self.planted]
        fading = ~self.planted & ((self.pull * self.pull).sum(axis=1) > 1e-6)
        out[fading] = feet_char[fading] + self.pull[fading]
        if not fading.all():
            self.pull[~self.planted & ~fading] = 0.0
        return out, self.planted | fading
