"""Hand-made performer motions whose answer is known: walking (towards the camera, or in place) and
a jump, as NiTE-15 positions in the camera frame (y up, the performer facing the sensor)."""

from __future__ import annotations

import numpy as np

import messages as msg
from messages.joint_sets import J

UPPER = [J[n] for n in ("HEAD", "NECK", "TORSO", "L_SHOULDER", "R_SHOULDER", "L_ELBOW", "R_ELBOW",
                        "L_HAND", "R_HAND", "L_HIP", "R_HIP")]


def standing(rig, distance: float = 2.5) -> np.ndarray:
    """The rig's own rest landmarks in the camera frame, facing the sensor ``distance`` m away."""
    from nodes.retarget.plan import camera_to_character
    C = camera_to_character(rig)
    pts = np.array([rig.landmarks[n].position for n in msg.joint_sets.NITE15_JOINTS])
    return pts @ C + [0.0, 0.0, distance]


def _knee(hip: np.ndarray, foot: np.ndarray, thigh: float, shin: float, forward: np.ndarray) -> np.ndarray:
    """Knee of a two-bone leg from hip to foot, bending towards ``forward``."""
    d = foot - hip
    dist = min(np.linalg.norm(d), thigh + shin - 1e-6)
    e = d / np.linalg.norm(d)
    a = (thigh ** 2 - shin ** 2 + dist ** 2) / (2 * dist)
    h = np.sqrt(max(thigh ** 2 - a ** 2, 0.0))
    p = forward - (forward @ e) * e
    return hip + a * e + h * p / np.linalg.norm(p)


def walk(rig, seconds: float, *, rate: float = 30.0, speed: float = 0.6, step_time: float = 0.5,
         lift: float = 0.08, start_distance: float = 4.0, turn_at: float | None = None,
         landing_noise: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Walking towards the camera (−z) at ``speed`` m/s (0: in place), back and forth if
    ``turn_at`` (s) is given (walking backwards after it). Returns (positions (T, 15, 3), planted
    (T, 2) truth). ``landing_noise`` (m): each step lands that far off at random."""
    rng = np.random.default_rng(seed)
    base = standing(rig, start_distance)
    # the performer stands with the knees a little bent, so a stepping leg can reach
    base[UPPER] -= [0.0, 0.03, 0.0]
    thigh = np.linalg.norm(base[J["L_KNEE"]] - (base[J["L_HIP"]] + [0, 0.03, 0]))
    shin = np.linalg.norm(base[J["L_FOOT"]] - base[J["L_KNEE"]])
    fwd = np.array([0.0, 0.0, -1.0])
    T = int(seconds * rate)
    out = np.repeat(base[None], T, axis=0)
    planted = np.zeros((T, 2), dtype=bool)
    feet0 = base[[J["L_FOOT"], J["R_FOOT"]]].copy()
    stance = feet0.copy()                      # where each foot stands (or last stood)
    swing_from = feet0.copy()
    swing_to = feet0.copy()
    current = -1
    legs = ((J["L_FOOT"], J["L_KNEE"], J["L_HIP"]), (J["R_FOOT"], J["R_KNEE"], J["R_HIP"]))
    for t in range(T):
        time = t / rate
        backwards = turn_at is not None and time >= turn_at
        travelled = speed * time if not backwards else speed * (2 * turn_at - time)
        shift = fwd * travelled
        out[t, UPPER] += shift
        k_step = int(time / step_time)
        phase = time / step_time - k_step
        k = k_step % 2                         # the foot that swings during this step
        if current != k_step:                  # a new step: the swing foot lifts off
            current = k_step
            swing_from[k] = stance[k]
            # land where the hip will be half a step later, beside it
            ahead = speed * (k_step + 1.5) * step_time * (1.0 if not backwards else 1.0)
            if backwards:
                ahead = speed * (2 * turn_at - (k_step + 1.5) * step_time)
            land = feet0[k] + fwd * ahead
            if landing_noise:
                land[[0, 2]] += rng.normal(0.0, landing_noise, 2)
            swing_to[k] = land
        for f in range(2):
            if f == k and phase < 0.6:         # swing: 60 % of the step
                s = phase / 0.6
                p = swing_from[f] + (swing_to[f] - swing_from[f]) * (0.5 - 0.5 * np.cos(np.pi * s))
                p = p + [0.0, lift * np.sin(np.pi * s), 0.0]
            else:
                if f == k:
                    stance[f] = swing_to[f]
                p = stance[f]
                planted[t, f] = True
            foot_j, knee_j, hip_j = legs[f]
            out[t, foot_j] = p
            out[t, knee_j] = _knee(out[t, hip_j], p, thigh, shin, fwd)
    return out, planted


def jump(rig, *, rate: float = 30.0, height: float = 0.25, forward: float = 0.2, start: float = 1.0,
         flight: float = 0.5, seconds: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Standing, a jump of ``height`` m that lands ``forward`` m closer to the camera, standing.
    Returns (positions, in_flight (T,) bool)."""
    base = standing(rig)
    T = int(seconds * rate)
    out = np.repeat(base[None], T, axis=0)
    flying = np.zeros(T, dtype=bool)
    for t in range(T):
        s = (t / rate - start) / flight
        if s <= 0:
            continue
        s = min(s, 1.0)
        out[t] += [0.0, 4 * height * s * (1 - s), -forward * s]
        flying[t] = 0 < s < 1
    return out, flying
