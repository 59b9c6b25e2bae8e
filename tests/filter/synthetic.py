"""Synthetic streams with known truth for the filter tests (not a sensor model: deterministic
corruptions placed by each test where it wants them)."""

import numpy as np
from scipy.spatial.transform import Rotation

from messages.joint_sets import J, NITE15_BONES

# A standing body in the camera frame (m): performer facing the sensor, 2.5 m away.
REST = np.zeros((15, 3))
for name, p in {
    "HEAD": (0, 0.65, 0), "NECK": (0, 0.45, 0), "TORSO": (0, 0.15, 0),
    "L_SHOULDER": (-0.18, 0.42, 0), "R_SHOULDER": (0.18, 0.42, 0),
    "L_ELBOW": (-0.22, 0.14, 0), "R_ELBOW": (0.22, 0.14, 0),
    "L_HAND": (-0.24, -0.12, 0), "R_HAND": (0.24, -0.12, 0),
    "L_HIP": (-0.1, -0.1, 0), "R_HIP": (0.1, -0.1, 0),
    "L_KNEE": (-0.11, -0.52, 0), "R_KNEE": (0.11, -0.52, 0),
    "L_FOOT": (-0.12, -0.92, 0), "R_FOOT": (0.12, -0.92, 0),
}.items():
    REST[J[name]] = p
REST += (0.0, 0.0, 2.5)


def moving_skeleton(frames: int, rate_hz: float = 30.0, seed: int = 0) -> np.ndarray:
    """(T, 15, 3): a kinematic chain (bone lengths kept) whose joints swing at 0.4–1.2 Hz by up to
    ±0.6 rad, the whole body drifting sideways by ±0.2 m."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / rate_hz
    out = np.empty((frames, 15, 3))
    root = J["TORSO"]
    out[:, root] = REST[root] + np.c_[0.2 * np.sin(2 * np.pi * 0.2 * t), 0 * t, 0 * t]
    glob = {root: Rotation.identity(frames)}
    for parent, child in NITE15_BONES:  # parents come first
        amp = rng.uniform(0.0, 0.35, size=3)
        freq = rng.uniform(0.3, 1.0, size=3)
        phase = rng.uniform(0, 2 * np.pi, size=3)
        local = Rotation.from_rotvec(amp * np.sin(2 * np.pi * freq * t[:, None] + phase))
        glob[child] = glob[parent] * local
        out[:, child] = out[:, parent] + glob[child].apply(REST[child] - REST[parent])
    return out


def rotating_joints(frames: int, n_joints: int = 5, rate_hz: float = 30.0, seed: int = 0) -> np.ndarray:
    """(T, J, 4) w,x,y,z: each joint spinning about its own axis, some through several full turns."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / rate_hz
    out = np.empty((frames, n_joints, 4))
    for j in range(n_joints):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rate = rng.uniform(1.0, 6.0)             # rad/s, up to ~1 turn/s
        wobble = 0.4 * np.sin(2 * np.pi * rng.uniform(0.3, 1.0) * t)
        base = Rotation.random(random_state=seed * 100 + j)
        r = base * Rotation.from_rotvec((rate * t + wobble)[:, None] * axis)
        out[:, j] = r.as_quat(scalar_first=True)
    return out


def angle_between(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between unit quaternion arrays (scipy, precise near 0)."""
    q1, q2 = np.broadcast_arrays(np.asarray(q1, float), np.asarray(q2, float))
    r1 = Rotation.from_quat(q1.reshape(-1, 4), scalar_first=True)
    r2 = Rotation.from_quat(q2.reshape(-1, 4), scalar_first=True)
    return (r1.inv() * r2).magnitude().reshape(q1.shape[:-1])
