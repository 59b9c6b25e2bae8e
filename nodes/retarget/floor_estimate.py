"""The camera's up direction and the floor, estimated from the skeleton over time.

A tripod is never level: with the camera pitched a few degrees, "camera y" is not up, and a
performer walking towards the camera would bob up and down on the character. The Kinect SDK and
NiTE report a floor plane for this reason; without depth, the skeleton itself says where the floor
is (ALGORITHMS.md §1, camera up):

* **Feet at rest lie on the floor.** Every position of a slow foot near the current ankle level is
  kept (thinned: a new sample only once the foot has moved 3 cm, or every second), in a ring of
  the last ``capacity`` samples. A robust plane through them (inliers within ``inlier_m`` of the
  median height, then the principal axes of the inliers) gives the floor's normal in every
  direction the samples spread over: a line of footsteps (≥ ``min_spread_m`` standard deviation,
  e.g. walking towards the camera) fixes the tilt along it; the whole normal only when the samples
  spread ≥ ``min_spread_both_m`` both ways (walking about the room). The two foot tracks of one
  walk are not enough for the roll: a Kinect SDK skeleton's bone lengths wobble by centimetres
  (sensor_model), so the left and right ankle heights differ by as much, degrees of roll over
  their 0.3–0.5 m apart. A Kinect's own tilt motor, like most tripod error, is pitch.
* **Standing posture** gives the rest: the direction from the feet to the hip centre, averaged over
  frames where both legs are straight and the feet are still (a standing person's legs are
  vertical on average; left and right lean cancel). Until anything is known, the initial up
  (``camera_up``) is used. Posture moves the estimate only when it disagrees by more than
  ``posture_deadband_deg`` (it is good to a degree or two), the feet when by ``deadband_deg``.

The floor is the *lowest* level where feet rest (samples within ``inlier_m`` of their 5th
percentile): a performer hanging from a bar or stepping onto a box does not lift it. Each refit
moves the estimate towards the new one by at most ``max_step_deg`` (so the character does not jerk)
and the ankle level (``up · p`` of a foot on the floor) is the median height of the floor samples. Cost: a few array operations per frame, one 3×3 eigenproblem every ``refit_every`` frames.
"""

from __future__ import annotations

import numpy as np

from messages.joint_sets import J as NITE

_FEET = (NITE["L_FOOT"], NITE["R_FOOT"])
_HIPS = (NITE["L_HIP"], NITE["R_HIP"])
_KNEES = (NITE["L_KNEE"], NITE["R_KNEE"])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.sqrt(v @ v)), 1e-12)


def rotate_towards(a: np.ndarray, b: np.ndarray, max_angle: float) -> np.ndarray:
    """Unit ``a`` turned towards unit ``b`` by at most ``max_angle`` radians (in their plane)."""
    c = float(np.clip(a @ b, -1.0, 1.0))
    angle = np.arccos(c)
    if angle <= max_angle or angle < 1e-9:
        return b.copy()
    perp = _unit(b - c * a)
    return np.cos(max_angle) * a + np.sin(max_angle) * perp


class FloorEstimator:
    def __init__(self, initial_up=(0.0, 1.0, 0.0), *, capacity: int = 600, refit_every: int = 15,
                 still_speed: float = 0.3, sample_spacing_m: float = 0.03, inlier_m: float = 0.04,
                 min_spread_m: float = 0.12, max_step_deg: float = 2.0, posture_tau_s: float = 10.0,
                 deadband_deg: float = 0.1, posture_deadband_deg: float = 2.0, min_spread_both_m: float = 0.5,
                 ridge_m: float = 0.1):
        self.initial_up = _unit(np.asarray(initial_up, dtype=np.float64))
        self.capacity, self.refit_every = capacity, refit_every
        self.still_speed, self.sample_spacing = still_speed, sample_spacing_m
        self.inlier, self.min_spread, self.min_spread_both = inlier_m, min_spread_m, min_spread_both_m
        self.ridge = ridge_m
        self.max_step = np.radians(max_step_deg)
        self.posture_tau = posture_tau_s
        self.deadband, self.posture_deadband = deadband_deg, posture_deadband_deg
        self.reset()

    def reset(self) -> None:
        self.up = self.initial_up.copy()
        self.ankle_level: float | None = None
        self.confidence = 0.0
        self.tilt_from = "initial"        # what fixed the last estimate: initial | posture | feet
        self._samples = np.zeros((self.capacity, 3))
        self._foot = np.zeros(self.capacity, dtype=np.int8)
        self._n = 0
        self._last_sample = np.full((2, 3), np.inf)
        self._since_sample = np.zeros(2)
        self._last_feet = None
        self._posture = np.zeros(3)
        self._posture_w = 0.0
        self._frames = 0
        self._refit_n = 0

    @property
    def samples(self) -> np.ndarray:
        return self._samples[: min(self._n, self.capacity)]

    def update(self, P: np.ndarray, usable_feet: np.ndarray, dt: float) -> bool:
        """Feed one frame of NiTE-15 positions (camera frame) and which feet are measured (not
        predicted or held). Returns True when the estimate changed this frame."""
        feet = P[list(_FEET)]
        self._frames += 1
        if self._last_feet is not None and dt > 0:
            speed = np.sqrt(((feet - self._last_feet) ** 2).sum(axis=1)) / dt
        else:
            speed = np.full(2, np.inf)
        self._last_feet = feet.copy()
        still = (speed < self.still_speed) & usable_feet
        self._since_sample += dt
        for k in np.flatnonzero(still):
            d = feet[k] - self._last_sample[k]
            if d @ d > self.sample_spacing ** 2 or self._since_sample[k] > 1.0:
                self._samples[self._n % self.capacity] = feet[k]
                self._foot[self._n % self.capacity] = k
                self._n += 1
                self._last_sample[k] = feet[k]
                self._since_sample[k] = 0.0
        if still.all():
            thigh = P[list(_KNEES)] - P[list(_HIPS)]
            shin = feet - P[list(_KNEES)]
            cos = (thigh * shin).sum(axis=1) / np.sqrt((thigh * thigh).sum(axis=1) * (shin * shin).sum(axis=1) + 1e-18)
            if (cos > 0.97).all():                                          # both knees straight (< 14°)
                axis = _unit(0.5 * (P[_HIPS[0]] + P[_HIPS[1]]) - feet.mean(axis=0))
                if axis @ self.up > np.cos(np.radians(25.0)):
                    a = min(dt / self.posture_tau, 1.0)
                    self._posture = (1 - a) * self._posture + a * axis
                    self._posture_w = (1 - a) * self._posture_w + a
        if self._frames % self.refit_every or self._n == self._refit_n:
            return False                       # nothing new to fit
        self._refit_n = self._n
        return self._refit()

    def _refit(self) -> bool:
        posture = self._posture_w > 0.05
        prior = self.up
        source = self.tilt_from
        if posture:
            p = _unit(self._posture)
            # standing posture is only good to a degree or two: it moves the estimate only when
            # the two disagree by more than that
            if np.degrees(np.arccos(np.clip(p @ self.up, -1.0, 1.0))) > self.posture_deadband:
                prior, source = p, "posture"
        X, foot = self.samples, self._foot[: min(self._n, self.capacity)]
        anchor = prior if source == "posture" else self.initial_up
        new = prior
        level = None
        conf = 0.3 if posture else 0.0
        if len(X) >= 12:
            inl = np.ones(len(X), dtype=bool)
            for _ in range(3):
                fit = self._fit_tilt(X[inl], foot[inl], anchor)
                if fit is None:
                    break
                cand, c = fit
                if cand @ prior < np.cos(np.radians(30.0)):   # not a floor (a wall of samples)
                    break
                new, source, conf = cand, "feet", max(conf, c)
                inl = self._floor_samples(X @ cand, foot)
                if inl.sum() < 12:
                    break
        changed = False
        if np.degrees(np.arccos(np.clip(new @ self.up, -1.0, 1.0))) > self.deadband:
            self.up = _unit(rotate_towards(self.up, new, self.max_step))
            changed = True
        if len(X) >= 4:
            h = X @ self.up
            inl = self._floor_samples(h, foot)
            if inl.sum() >= 4:
                level = float(np.median(h[inl]))
        if level is not None:
            changed |= self.ankle_level is None or abs(level - self.ankle_level) > 1e-4
            self.ankle_level = level
        self.confidence = max(self.confidence, conf) if source != "initial" else 0.0
        self.tilt_from = source
        return changed

    def _fit_tilt(self, X: np.ndarray, foot: np.ndarray, anchor: np.ndarray):
        """(normal, confidence) of the plane through foot samples, or None without the spread.

        Heights along ``anchor`` (the given up, or the standing posture) are regressed on the two
        horizontal coordinates with one intercept per foot (a Kinect SDK skeleton's left and right
        ankle heights differ by centimetres: its bone lengths wobble), solved only along the
        directions the feet spread over by ``min_spread_m`` or more: across a straight walk the
        wobble (which moves a foot along its slanted leg: down *and* out) would fake a roll, so
        there the anchor's tilt is kept."""
        e1 = _unit(np.cross(anchor, [1.0, 0.0, 0.0] if abs(anchor[0]) < 0.9 else [0.0, 0.0, 1.0]))
        e2 = np.cross(anchor, e1)
        A = np.stack([X @ e1, X @ e2], axis=1)
        h = X @ anchor
        for f in (0, 1):                        # per-foot intercepts: centre each foot's samples
            m = foot == f
            if m.any():
                A[m] -= A[m].mean(axis=0)
                h = np.where(m, h - h[m].mean(), h)
        w, V = np.linalg.eigh(A.T @ A / len(X))
        spread = np.sqrt(np.maximum(w, 0.0))
        use = spread >= self.min_spread
        if not use.any():
            return None
        b = V.T @ (A.T @ h / len(X))
        g = V[:, use] @ (b[use] / w[use])
        cand = _unit(anchor - g[0] * e1 - g[1] * e2)
        return cand, (1.0 if use.all() else 0.7)

    def _floor_samples(self, h: np.ndarray, foot: np.ndarray) -> np.ndarray:
        """Samples on the floor: per foot, near the lowest level where it rests (its 10th
        percentile), not the feet of a performer hanging from a bar or standing on a step."""
        keep = np.zeros(len(h), dtype=bool)
        for f in (0, 1):
            m = foot == f
            if m.sum() >= 4:
                low = np.percentile(h[m], 10)
                keep |= m & (h > low - self.inlier) & (h < low + 3.0 * self.inlier)
        return keep
