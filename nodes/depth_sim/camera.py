"""A Kinect v1 (PrimeSense structured light) depth camera: intrinsics, pose on a tripod, depth noise.

The facts modelled (ALGORITHMS.md §5; Khoshelham & Oude Elberink, "Accuracy and resolution of
Kinect depth data", Sensors 2012; Smisek, Jancosek & Pajdla, "3D with Kinect", ICCV-W 2011):

* **Intrinsics.** The IR camera is 640×480 with f ≈ 580 px; the 320×240 stream is the same image
  binned 2×2, f ≈ 286 px (:data:`RESOLUTIONS`). Principal point at (W/2, H/2), the convention of
  the sensor node (``nodes/sensor/device.py``): pixel (u, v) at depth z is, in the camera frame of
  :mod:`messages.joint_sets` (+x the sensor's left, +y up, +z away),
  ``x = -(u - cx)·z/fx``, ``y = -(v - cy)·z/fy``.
* **Depth from disparity.** Depth is triangulated between the IR projector and the IR camera
  (baseline b ≈ 7.5 cm) from a disparity d = f·b/z (native pixels, f of the 640×480 grid whatever
  the output size), measured to **1/8 px**: ``z = f·b / (round(8·d)/8)``. The step between two
  depth levels is z²/(8·f·b): 11.5 mm at 2 m, 46 mm at 4 m (then rounded to whole mm, as OpenNI
  delivers it).
* **Axial noise** σ_z ≈ 1.4e-6·z² (z in mm: 5.6 mm at 2 m, 22 mm at 4 m), *including* the
  quantisation: the disparity gets Gaussian noise of σ_d = sqrt((k·f·b)² − (1/8)²/12) px before it
  is rounded, so that noise plus rounding add up to the measured σ_z (k = 1.4e-6 /mm).
* **Range.** Nothing nearer than ``min_range`` (0.5 m) or farther than ``max_range`` (6 m).
* **Geometry of the projector.** It sits ``baseline`` to the *sensor's right* of the IR camera
  (seen from the front: projector left, RGB camera middle, IR camera right), i.e. at
  x = −baseline in the camera frame; :mod:`.ir_shadow` uses :meth:`KinectV1.projector_origin`.
* **Pose.** A tripod: the camera stands ``height`` above the floor, pitched down by ``pitch_deg``
  (positive = looking down), no roll. World frame: floor y = 0, +y up, the camera at
  (0, height, 0) looking along +z when not pitched, +x to its left (right-handed, like the camera
  frame). ``p_world = R·p_camera + t`` (:meth:`KinectV1.to_world`, :meth:`KinectV1.to_camera`).

``KinectV1.create("320x240", height=1.0, pitch_deg=3.0)`` builds one; :meth:`KinectV1.noise`
turns ideal depth (metres) into what the sensor reports (uint16 mm, 0 = no reading).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from nodes.errors import UserError

#: Output resolutions: (width, height) -> focal length in pixels (fx = fy).
RESOLUTIONS: dict[str, tuple[int, int, float]] = {
    "320x240": (320, 240, 286.0),
    "640x480": (640, 480, 575.8),
}
#: Focal length of the native 640×480 IR grid on which disparity is measured (px).
NATIVE_FOCAL_PX = 575.8
#: Projector–camera baseline (m).
BASELINE_M = 0.075
#: Disparity quantisation (native px).
DISPARITY_STEP_PX = 1.0 / 8.0
#: Axial noise coefficient: σ_z = AXIAL_NOISE_PER_MM · z², z and σ in mm.
AXIAL_NOISE_PER_MM = 1.4e-6


def parse_resolution(text: str) -> tuple[int, int, float]:
    """``"320x240"`` -> (320, 240, 286.0); :class:`UserError` naming the choices otherwise."""
    key = str(text).lower().replace("×", "x").replace(" ", "")
    if key not in RESOLUTIONS:
        raise UserError(f"resolution: expected one of {', '.join(RESOLUTIONS)}, got {text!r}")
    return RESOLUTIONS[key]


@dataclass(frozen=True)
class KinectV1:
    """A Kinect v1 depth camera on a tripod. Lengths in metres, angles in degrees."""

    width: int = 320
    height_px: int = 240
    fx: float = 286.0
    fy: float = 286.0
    cx: float = 160.0
    cy: float = 120.0
    height: float = 1.0              # camera above the floor (m)
    pitch_deg: float = 3.0           # looking down (+) or up (−)
    x: float = 0.0                   # sideways position in the world (m, + = the camera's left)
    native_focal: float = NATIVE_FOCAL_PX
    baseline: float = BASELINE_M
    disparity_step: float = DISPARITY_STEP_PX
    axial_noise_per_mm: float = AXIAL_NOISE_PER_MM
    min_range: float = 0.5
    max_range: float = 6.0
    lateral_jitter_px: float = 0.5   # native px; see render.render_ideal
    R: np.ndarray = field(default=None, repr=False, compare=False)   # camera -> world rotation
    t: np.ndarray = field(default=None, repr=False, compare=False)   # camera origin in the world

    def __post_init__(self) -> None:
        a = math.radians(self.pitch_deg)
        # rotation about +x by the pitch: the optical axis (0,0,1) goes to (0, -sin a, cos a)
        R = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]])
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", np.array([self.x, self.height, 0.0]))

    @classmethod
    def create(cls, resolution: str = "320x240", *, height: float = 1.0, pitch_deg: float = 3.0,
               **overrides) -> "KinectV1":
        """A camera at one of :data:`RESOLUTIONS`; raises :class:`UserError` for bad values."""
        w, h, f = parse_resolution(resolution)
        if not (math.isfinite(height) and 0.05 <= height <= 5.0):
            raise UserError(f"camera_height: expected 0.05..5 m, got {height!r}")
        if not (math.isfinite(pitch_deg) and -60.0 <= pitch_deg <= 60.0):
            raise UserError(f"camera_pitch: expected -60..60 degrees, got {pitch_deg!r}")
        return cls(width=w, height_px=h, fx=f, fy=f, cx=w / 2.0, cy=h / 2.0, height=height,
                   pitch_deg=pitch_deg, **overrides)

    def with_(self, **changes) -> "KinectV1":
        """A copy with some fields changed (the pose is recomputed)."""
        return replace(self, **changes)

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.height_px, self.width

    @property
    def resolution(self) -> str:
        return f"{self.width}x{self.height_px}"

    @property
    def binning(self) -> float:
        """Native pixels per output pixel (2 at 320×240)."""
        return self.native_focal / self.fx

    def to_camera(self, p_world: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> camera frame."""
        return (np.asarray(p_world) - self.t) @ self.R

    def to_world(self, p_camera: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points -> world."""
        return np.asarray(p_camera) @ self.R.T + self.t

    def project(self, p_camera: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points -> (..., 2) pixel coordinates (u, v)."""
        p = np.asarray(p_camera, dtype=np.float64)
        z = p[..., 2]
        return np.stack([self.cx - self.fx * p[..., 0] / z, self.cy - self.fy * p[..., 1] / z], axis=-1)

    def back_project(self, depth_m: np.ndarray) -> np.ndarray:
        """(H, W) depth in metres -> (H, W, 3) camera-frame points (the sensor node's convention)."""
        v, u = np.mgrid[0:self.height_px, 0:self.width]
        z = np.asarray(depth_m, dtype=np.float64)
        return np.stack([-(u - self.cx) * z / self.fx, -(v - self.cy) * z / self.fy, z], axis=-1)

    def floor_plane(self) -> tuple[np.ndarray, float]:
        """The floor (world y = 0) in the camera frame: unit normal n (up) and d, n·p + d = 0."""
        n = self.R.T @ np.array([0.0, 1.0, 0.0])
        return n, float(self.t[1])

    def projector_origin(self) -> np.ndarray:
        """The IR projector's position in the camera frame (the sensor's right: −x)."""
        return np.array([-self.baseline, 0.0, 0.0])

    # ------------------------------------------------------------------ depth measurement
    @property
    def disparity_sigma_px(self) -> float:
        """Gaussian disparity noise (native px) that, with the 1/8 px rounding, gives σ_z = k·z²."""
        total = self.axial_noise_per_mm * self.native_focal * self.baseline * 1000.0
        rounding = self.disparity_step / math.sqrt(12.0)
        return math.sqrt(max(total * total - rounding * rounding, 0.0))

    def depth_step_m(self, z: float) -> float:
        """The distance between two depth levels the sensor can report at depth z (m)."""
        fb = self.native_focal * self.baseline
        d = fb / z
        k = math.floor(d / self.disparity_step)
        return fb / (k * self.disparity_step) - fb / ((k + 1) * self.disparity_step)

    def noise(self, depth_m: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Ideal depth (metres; 0, inf or NaN = nothing) -> the sensor's reading, uint16 mm.

        Disparity noise and 1/8 px rounding, then the range limits; ``rng=None`` rounds without
        noise (the quantisation alone)."""
        z = np.ascontiguousarray(depth_m, dtype=np.float32)
        gauss = (rng.standard_normal(z.shape, dtype=np.float32) * np.float32(self.disparity_sigma_px)
                 if rng is not None else np.zeros(z.shape, np.float32))
        out = np.empty(z.shape, dtype=np.uint16)
        _measure(z.ravel(), gauss.ravel(), self.native_focal * self.baseline, self.disparity_step,
                 self.min_range * 1000.0, self.max_range * 1000.0, out.ravel())
        return out


@njit(cache=True, nogil=True)
def _measure(z, gauss, fb, step, min_mm, max_mm, out):
    """Disparity f·b/z plus noise, rounded to ``step``, back to depth in whole mm (0 = none)."""
    for i in range(z.shape[0]):
        out[i] = 0
        zi = z[i]
        if not (zi > 0.0) or not np.isfinite(zi):
            continue
        k = np.rint((fb / zi + gauss[i]) / step)
        if k <= 0:
            continue
        mm = fb * 1000.0 / (k * step)
        if min_mm <= mm <= max_mm:
            out[i] = np.uint16(np.rint(mm))
