"""Frame-to-frame skeleton tracking from depth: segmentation, fit, loss detection, re-initialisation.

The loop of Wei, Zhang & Chai 2012 (registration from the last pose, detection when registration
fails) around :mod:`articulated_fit` (Ganapathi et al. 2012's ICP with free space):

1. floor (RANSAC, refreshed every ``floor_every`` frames) and the nearest person blob;
2. searching: place the body on the blob, pick every limb's best hypothesis, fit (automatic
   initialisation: no calibration pose);
3. tracking: predict with a damped constant velocity, fit from the prediction; limbs whose
   points the fit no longer explains are re-detected and the better fit is kept;
4. a frame whose fit explains too little of the blob (or no blob) counts as a miss; after
   ``lost_after`` misses the tracker is lost and goes back to 2.

Plain numpy; no I/O. :class:`SkeletonTracker.step` takes one depth frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from messages.joint_sets import J
from nodes.tracker import limb_detection as det
from nodes.tracker.articulated_fit import FitConfig, SilhouetteField, fit
from nodes.tracker.body_model import BodyModel, scaled_template
from nodes.tracker.segmentation import Floor, Intrinsics, back_project, fit_floor, person_segment, strided


@dataclass
class TrackerConfig:
    stride: int = 2                   # at 320×240: 160×120 samples
    max_points: int = 1200
    floor_every: int = 15             # frames between floor re-fits
    max_range: float = 6.0            # m
    min_explained: float = 0.55       # below: a miss
    max_outside: float = 0.35         # above: a miss
    redetect_support: float = 4.0     # a limb end with less point support is re-detected
    lost_after: int = 3
    redetect_every: int = 5           # frames between detections run alongside tracking
    init_yaws: tuple = (0.0, 0.5, -0.5, 1.4, -1.4)   # rad: facing the camera, turned, side on
    default_height: float = 1.75      # m, when no floor is visible
    fit: FitConfig = field(default_factory=FitConfig)


@dataclass
class TrackOutput:
    state: str                        # "tracking" | "searching" | "no_person"
    joints: np.ndarray | None         # (15, 3) metres, camera frame
    confidence: np.ndarray | None     # (15,)
    floor: Floor | None
    floor_changed: bool
    explained: float = 0.0
    outside: float = 0.0
    redetected: int = 0


class SkeletonTracker:
    def __init__(self, cfg: TrackerConfig = TrackerConfig(), seed: int = 0):
        self.cfg = cfg
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        self.floor: Floor | None = None
        self.frame = 0
        self.body: BodyModel | None = None
        self.X: np.ndarray | None = None
        self.X_prev: np.ndarray | None = None
        self.misses = 0
        self.state = "no_person"
        self.intrinsics_key = None

    def step(self, depth: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> TrackOutput:
        cfg = self.cfg
        key = (depth.shape, round(fx, 3), round(fy, 3), round(cx, 3), round(cy, 3))
        if key != self.intrinsics_key:   # another camera or mode: nothing carries over
            self.reset()
            self.intrinsics_key = key
        stride = max(1, int(round(cfg.stride * depth.shape[1] / 320)))
        z, k = strided(depth, Intrinsics(fx, fy, cx, cy), stride)
        floor_changed = False
        if self.frame % cfg.floor_every == 0 or self.floor is None:
            new = self._fit_floor(z, k)
            if new is not None:
                floor_changed = (self.floor is None or np.degrees(np.arccos(np.clip(new.normal @ self.floor.normal, -1, 1))) > 1.0
                                 or abs(new.offset - self.floor.offset) > 0.01)
                if floor_changed or self.floor is None:
                    self.floor = new
        self.frame += 1
        seg = person_segment(z, k, stride, self.floor, max_range=cfg.max_range, max_points=cfg.max_points,
                             rng=self.rng)
        if seg is None:
            return self._miss(floor_changed, "no_person")
        silhouette = SilhouetteField(seg)
        redetected = 0
        if self.X is None:
            res, height = self._initialise(seg, silhouette)
        else:
            pred = self.X + 0.5 * (self.X - self.X_prev) if self.X_prev is not None else self.X
            res = fit(pred, seg, self.body, pred, cfg.fit, silhouette)
            weak = self._weak_limbs(res)
            if weak or not self._good(res):
                Y, _ = det.best_limbs(res.joints, seg, self.body, silhouette, weak or det.LIMBS)
                alt = fit(Y, seg, self.body, None, cfg.fit, silhouette)
                if det.score(alt.joints, seg, self.body, silhouette) > det.score(res.joints, seg, self.body, silhouette):
                    res = alt
                    redetected = len(weak) or 4
            if self.frame % cfg.redetect_every == 0:
                # detection in parallel with registration (Wei et al. 2012): a fresh initialisation
                # replaces the tracked fit when it explains the depth better (drift, lost limbs)
                alt = self._detect(seg, silhouette, self.body, yaws=(0.0, self._yaw(res.joints)))
                if det.score(alt.joints, seg, self.body, silhouette) > det.score(res.joints, seg, self.body, silhouette) + 0.02:
                    res = alt
                    redetected = 4
        if not self._good(res):
            self.misses += 1
            if self.misses >= cfg.lost_after or self.state != "tracking":
                self.X = self.X_prev = None
                self.state = "searching"
                return TrackOutput("searching", None, None, self.floor, floor_changed, res.explained, res.outside)
        else:
            self.misses = 0
        self.X_prev = self.X if self.X is not None else res.joints
        self.X = res.joints
        self.state = "tracking"
        conf = np.where(res.support >= 3, 1.0, 0.5).astype(np.float32)
        if self.misses:
            conf[:] = 0.5
        return TrackOutput("tracking", res.joints.astype(np.float32), conf, self.floor, floor_changed,
                           res.explained, res.outside, redetected)

    # ------------------------------------------------------------------ parts
    def _fit_floor(self, z: np.ndarray, k: Intrinsics) -> Floor | None:
        h = z.shape[0]
        low = np.zeros(z.shape, bool)
        low[h // 2:] = z[h // 2:] > 0
        pts = back_project(z, k, low)
        if len(pts) > 4000:
            pts = pts[self.rng.choice(len(pts), 4000, replace=False)]
        hint = self.floor.normal if self.floor is not None else (0.0, 1.0, 0.0)
        return fit_floor(pts, self.rng, up_hint=hint)

    def _initialise(self, seg, silhouette):
        height = det.estimate_height(seg, self.floor, self.cfg.default_height)
        self.body = scaled_template(height)
        res = self._detect(seg, silhouette, self.body)
        self.X_prev = None
        return res, height

    def _yaw(self, X: np.ndarray) -> float:
        """The torso's turn about the floor normal (0 = facing the camera)."""
        back = det.torso_frame(X)[2]
        return float(np.arctan2(back[0], back[2]))

    def _detect(self, seg, silhouette, body, yaws=None):
        """Detection: the rest pose placed on the blob (a few turns and depths), every limb's best
        hypothesis, then the fit; the best-scoring start wins."""
        best, best_score = None, -np.inf
        for yaw in (self.cfg.init_yaws if yaws is None else yaws):
            X0 = det.initial_pose(seg, self.floor, body, yaw=yaw)
            Y, s0 = det.best_limbs(X0, seg, body, silhouette)
            if best is not None and s0 < best_score - 0.25:
                continue
            res = fit(Y, seg, body, None, self.cfg.fit, silhouette, iterations=self.cfg.fit.iterations)
            Y, _ = det.best_limbs(res.joints, seg, body, silhouette)
            res = fit(Y, seg, body, None, self.cfg.fit, silhouette, iterations=self.cfg.fit.iterations)
            s = det.score(res.joints, seg, body, silhouette)
            if s > best_score:
                best, best_score = res, s
        return best

    def _weak_limbs(self, res) -> list[str]:
        ends = {"L_ARM": J["L_HAND"], "R_ARM": J["R_HAND"], "L_LEG": J["L_FOOT"], "R_LEG": J["R_FOOT"]}
        mids = {"L_ARM": J["L_ELBOW"], "R_ARM": J["R_ELBOW"], "L_LEG": J["L_KNEE"], "R_LEG": J["R_KNEE"]}
        return [limb for limb in det.LIMBS
                if res.support[ends[limb]] + res.support[mids[limb]] < self.cfg.redetect_support]

    def _good(self, res) -> bool:
        return res.explained >= self.cfg.min_explained and res.outside <= self.cfg.max_outside

    def _miss(self, floor_changed: bool, state: str) -> TrackOutput:
        self.misses += 1
        if self.misses >= self.cfg.lost_after:
            self.X = self.X_prev = None
        self.state = state
        return TrackOutput(state, None, None, self.floor, floor_changed)
