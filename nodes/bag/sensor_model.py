"""A model of a depth-camera skeleton tracker, to turn exact joint positions into realistic ones.

``simulate(truth, rate_hz, seed)`` adds, in this order:

1. **Bone-length wobble** like the Kinect SDK's: every bone of ``NITE15_BONES`` is scaled by a
   slowly varying factor (an AR(1) process with standard deviation :data:`BONE_STD_M` per bone,
   correlation time :data:`BONE_TAU_S`), applied down the tree from TORSO so that each child
   moves with its parent. The numbers are fitted to UTKinect (Kinect SDK v1): bone lengths there
   have a standard deviation of 1–6 cm within a take and a lag-one correlation of ≈ 0.88 at its
   ≈ 0.15 s sample spacing (τ ≈ 1.2 s). ``bone_wobble=0`` gives NiTE-like fixed bones.
2. **Jitter** fitted to the real sensor: per joint and axis an AR(1) process
   ``n[t] = ρ n[t-1] + sqrt(1-ρ²) σ ε[t]`` with Student-t innovations (ν = :data:`JITTER_DOF`,
   scaled to unit variance; real jitter has heavier tails than a Gaussian). σ and ρ
   (:data:`JITTER_SIGMA_M`, :data:`JITTER_RHO`, at 30 Hz) are what :func:`fit_jitter` finds on the
   CAD-60 still take ``0512172825`` (subject standing still, NiTE): residuals about a 31-frame
   moving mean. Its frame-to-frame motion is median 2–3.5 mm, p99 ≈ 10 mm per joint; the model
   reproduces both within 30 % (``tests/bag/test_sensor_model.py``). At another ``rate_hz`` the
   correlation is converted (ρ^(30/rate)).
3. **Wrong frames** at ``wrong_frame_rate`` (fraction of frames), in bursts of 1 to
   ``max_burst`` consecutive frames, each burst of one kind drawn uniformly from ``kinds``:

   * ``swap`` — the tracker confuses left and right: the L/R pairs of the arms (elbow, hand), of
     the legs (knee, foot) or of the whole body exchange positions;
   * ``snap`` — one limb (elbow+hand or knee+foot) is snapped to a wrong place: rotated about its
     shoulder/hip by 60–150° about a random axis (bone lengths kept);
   * ``garbage`` — the whole skeleton is garbage: joints scattered uniformly in the body's
     bounding box grown by 0.3 m, and half of them reported with confidence 0.

4. **What real trackers do besides** (all off by default; :data:`REAL_TRACKER` turns them on, as
   the whole-chain benchmark does):

   * ``pitch_deg`` — the camera is pitched (a tripod is never level): every output point is turned
     about the camera's x axis, so the camera's y is no longer up; ``SimulatedTake.camera`` holds
     the rotation (``p_sensor = camera @ p_world``) and ``clean``/``positions`` are in the sensor's
     frame, the truth is not;
   * ``dropout_rate`` — confidence-0 episodes (0.3–2 s) on a limb's end (elbow+hand or knee+foot,
     or just the hand/foot): the tracker keeps reporting the joint, which keeps moving with the
     performer plus a slowly wandering error of :data:`DROPOUT_SIGMA_M` (CAD-60's confidence-0
     joints move 12 mm/frame median — they are not frozen);
   * ``occlusion`` — performers turning away: an elbow, hand, knee or foot that the torso hides
     from the camera (behind the torso's depth, inside its silhouette) is reported at confidence 0
     with the same wandering error.

   These draw from a second random stream (seeded by ``seed``), so the first three steps give the
   same take for a seed whether they are on or not.

Everything is seeded (``numpy.random.default_rng(seed)``), so a seed reproduces the take exactly.
Labels (``SimulatedTake.kinds``/``.joints``) say which frames are wrong and which joints; the BVH
importer writes them as ``messages.FrameLabel`` on ``/skeleton/label`` with the skeleton's stamp,
and the truth on ``/skeleton/truth``.

This module is a stable API used by the filter benchmarks: ``simulate`` and ``SimulatedTake``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from messages.joint_sets import J, NITE15_BONES, NITE15_MIRROR

KINDS = ("swap", "snap", "garbage")
FIT_RATE_HZ = 30.0

#: Per-joint, per-axis jitter σ in metres (NiTE-15 order, x y z), fitted on CAD-60 0512172825.
JITTER_SIGMA_M = np.array([
    [3.4, 2.2, 4.7], [3.4, 2.2, 2.6], [3.4, 2.4, 3.7], [3.4, 2.4, 3.3], [4.5, 5.2, 4.2],
    [4.4, 3.6, 4.9], [10.3, 5.6, 8.6], [8.7, 4.1, 12.0], [3.9, 2.2, 1.7], [4.8, 2.3, 3.0],
    [4.8, 2.2, 3.3], [2.7, 2.2, 3.7], [2.8, 2.2, 3.1], [0.8, 2.2, 1.1], [1.5, 1.9, 1.4],
]) * 1e-3
#: Per-joint, per-axis lag-one correlation of the jitter at 30 Hz (same fit).
JITTER_RHO = np.array([
    [0.95, 0.61, 0.68], [0.96, 0.61, 0.76], [0.96, 0.65, 0.75], [0.96, 0.65, 0.76], [0.92, 0.80, 0.91],
    [0.93, 0.71, 0.95], [0.97, 0.85, 0.93], [0.96, 0.78, 0.97], [0.94, 0.61, 0.88], [0.92, 0.62, 0.74],
    [0.92, 0.63, 0.76], [0.90, 0.62, 0.73], [0.88, 0.61, 0.65], [0.67, 0.46, 0.52], [0.82, 0.44, 0.56],
])
#: Degrees of freedom of the Student-t innovations (tails of the real jitter).
JITTER_DOF = 4.0
#: Bone-length standard deviation (m) per bone of NITE15_BONES, mean over the UTKinect takes.
BONE_STD_M = np.array([1.5, 1.6, 3.0, 2.7, 3.8, 2.9, 3.2, 3.8, 1.6, 5.4, 5.2, 1.6, 5.5, 4.4]) * 1e-2
#: Correlation time of the bone-length wobble (s).
BONE_TAU_S = 1.2
#: Error of a joint the tracker reports at confidence 0 (σ per axis, m) and its correlation time (s).
DROPOUT_SIGMA_M, DROPOUT_TAU_S = 0.025, 0.3
#: The tracker's imperfections the whole-chain benchmark uses (``simulate(..., **REAL_TRACKER)``);
#: ``pitch_deg`` there is the bound: :func:`tracker_pitch` draws the take's pitch within ±8°.
REAL_TRACKER = dict(wrong_frame_rate=0.02, max_burst=3, dropout_rate=0.03, occlusion=True)
MAX_PITCH_DEG = 8.0
_DROPOUT_GROUPS = ([J["L_ELBOW"], J["L_HAND"]], [J["R_ELBOW"], J["R_HAND"]], [J["L_KNEE"], J["L_FOOT"]],
                   [J["R_KNEE"], J["R_FOOT"]], [J["L_HAND"]], [J["R_HAND"]], [J["L_FOOT"]], [J["R_FOOT"]])
_OCCLUDABLE = [J[n] for n in ("L_ELBOW", "R_ELBOW", "L_HAND", "R_HAND", "L_KNEE", "R_KNEE", "L_FOOT", "R_FOOT")]

_SWAP_GROUPS = {
    "arms": [J["L_ELBOW"], J["R_ELBOW"], J["L_HAND"], J["R_HAND"]],
    "legs": [J["L_KNEE"], J["R_KNEE"], J["L_FOOT"], J["R_FOOT"]],
    "all": [j for j in range(15) if NITE15_MIRROR[j] != j],
}
_LIMBS = (  # (root, joints moved with it)
    (J["L_SHOULDER"], [J["L_ELBOW"], J["L_HAND"]]), (J["R_SHOULDER"], [J["R_ELBOW"], J["R_HAND"]]),
    (J["L_HIP"], [J["L_KNEE"], J["L_FOOT"]]), (J["R_HIP"], [J["R_KNEE"], J["R_FOOT"]]),
)


@dataclass
class SimulatedTake:
    """Output of :func:`simulate`. ``kinds[t]`` is ``"ok"`` or the wrong-frame kind of frame t;
    ``joints[t]`` the joint indices it affected (empty for ``"ok"``)."""
    positions: np.ndarray       # (T, 15, 3) float32, metres, camera frame
    confidence: np.ndarray      # (T, 15) float32
    kinds: list[str]
    joints: list[np.ndarray]
    clean: np.ndarray           # (T, 15, 3) float32: truth + wobble + jitter, before wrong frames
    seed: int
    params: dict = field(default_factory=dict)
    camera: np.ndarray = field(default_factory=lambda: np.eye(3))  # p_sensor = camera @ p_world
    low_confidence: np.ndarray | None = None   # (T, 15) bool: reported at confidence 0 but moving

    @property
    def labels(self) -> list[tuple[str, np.ndarray]]:
        """Per frame: (kind, affected joint indices) — what ``/skeleton/label`` carries."""
        return list(zip(self.kinds, self.joints))

    @property
    def wrong(self) -> np.ndarray:
        """(T,) bool: frames a filter should reject."""
        return np.array([k != "ok" for k in self.kinds])


def fit_jitter(positions: np.ndarray, window: int = 31) -> tuple[np.ndarray, np.ndarray]:
    """(σ, ρ), each (15, 3): jitter of a still take about its ``window``-frame moving mean."""
    from scipy.ndimage import uniform_filter1d
    P = np.asarray(positions, dtype=np.float64)
    R = P - uniform_filter1d(P, window, axis=0, mode="nearest")
    sigma = R.std(axis=0)
    rho = (R[1:] * R[:-1]).sum(axis=0) / (R ** 2).sum(axis=0)
    return sigma, rho


def _ar1(rng: np.random.Generator, shape: tuple, sigma: np.ndarray, rho: np.ndarray, dof: float | None) -> np.ndarray:
    T = shape[0]
    if dof is None:
        e = rng.standard_normal(shape)
    else:
        e = rng.standard_t(dof, shape) / np.sqrt(dof / (dof - 2.0))
    out = np.empty(shape)
    out[0] = sigma * e[0]
    gain = np.sqrt(1.0 - rho ** 2) * sigma
    for t in range(1, T):
        out[t] = rho * out[t - 1] + gain * e[t]
    return out


def _wobble_bones(truth: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Positions with every bone vector scaled by ``1 + scale[:, b]`` (bones parent-first)."""
    out = truth.copy()
    for b, (p, c) in enumerate(NITE15_BONES):  # NITE15_BONES lists parents before children
        out[:, c] = out[:, p] + (truth[:, c] - truth[:, p]) * (1.0 + scale[:, b, None])
    return out


def tracker_pitch(seed: int) -> float:
    """The camera pitch (degrees, within ±:data:`MAX_PITCH_DEG`) of take ``seed`` in the benchmark."""
    return float(np.random.default_rng([seed, 7]).uniform(-MAX_PITCH_DEG, MAX_PITCH_DEG))


def simulate(truth: np.ndarray, rate_hz: float, seed: int = 0, *, wrong_frame_rate: float = 0.02,
             kinds: tuple[str, ...] = KINDS, max_burst: int = 3, jitter: float = 1.0,
             bone_wobble: float = 1.0, pitch_deg: float = 0.0, dropout_rate: float = 0.0,
             occlusion: bool = False) -> SimulatedTake:
    """Turn exact (T, 15, 3) NiTE-15 positions (metres, camera frame) into a sensor's output.

    ``jitter`` and ``bone_wobble`` scale the fitted noise levels (0 turns them off);
    ``wrong_frame_rate`` is the expected fraction of wrong frames, ``kinds`` the kinds allowed;
    ``pitch_deg``, ``dropout_rate`` (expected fraction of frames with a confidence-0 episode) and
    ``occlusion`` as in the module's step 4.
    """
    truth = np.asarray(truth, dtype=np.float64)
    if truth.ndim != 3 or truth.shape[1:] != (15, 3):
        raise ValueError(f"truth: expected shape (T, 15, 3), got {truth.shape}")
    unknown = set(kinds) - set(KINDS)
    if unknown or (wrong_frame_rate > 0 and not kinds):
        raise ValueError(f"kinds: expected a non-empty subset of {KINDS}, got {kinds}")
    if not 0.0 <= wrong_frame_rate < 1.0:
        raise ValueError(f"wrong_frame_rate: expected 0 <= rate < 1, got {wrong_frame_rate}")
    T = truth.shape[0]
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz

    bone_rho = np.exp(-dt / BONE_TAU_S)
    # relative wobble per bone; a zero-length bone (degenerate input) stays zero
    lengths = np.maximum(_bone_lengths(truth), 1e-6)
    scale = _ar1(rng, (T, len(NITE15_BONES)), bone_wobble * BONE_STD_M / lengths, bone_rho, None)
    P = _wobble_bones(truth, scale) if bone_wobble else truth.copy()
    rho = JITTER_RHO ** (FIT_RATE_HZ / rate_hz)
    P += _ar1(rng, (T, 15, 3), jitter * JITTER_SIGMA_M, rho, JITTER_DOF)
    conf = np.ones((T, 15))
    low = None
    if dropout_rate > 0 or occlusion:
        low = _low_confidence(np.random.default_rng([seed, 1]), truth, rate_hz, dropout_rate, occlusion)
        err = _ar1(np.random.default_rng([seed, 2]), (T, 15, 3), np.full((15, 3), DROPOUT_SIGMA_M),
                   np.full((15, 3), np.exp(-dt / DROPOUT_TAU_S)), None)
        P = np.where(low[..., None], P + err, P)
        conf[low] = 0.0
    camera = np.eye(3)
    if pitch_deg:
        camera = Rotation.from_euler("x", pitch_deg, degrees=True).as_matrix()
        P = P @ camera.T
    clean = P.copy()

    kinds_out = ["ok"] * T
    joints_out = [np.zeros(0, dtype=np.int32) for _ in range(T)]
    mean_burst = (1 + max_burst) / 2
    p_start = wrong_frame_rate / mean_burst
    t = 0
    while t < T:
        if wrong_frame_rate > 0 and rng.random() < p_start:
            kind = kinds[rng.integers(len(kinds))]
            n = int(rng.integers(1, max_burst + 1))
            event = _event(rng, kind)
            for u in range(t, min(T, t + n)):
                affected = _apply(rng, kind, event, P, conf, u)
                kinds_out[u] = kind
                joints_out[u] = np.asarray(sorted(affected), dtype=np.int32)
            t += n
        else:
            t += 1
    return SimulatedTake(P.astype(np.float32), conf.astype(np.float32), kinds_out, joints_out,
                         clean.astype(np.float32), seed,
                         dict(rate_hz=rate_hz, wrong_frame_rate=wrong_frame_rate, kinds=list(kinds),
                              max_burst=max_burst, jitter=jitter, bone_wobble=bone_wobble,
                              pitch_deg=pitch_deg, dropout_rate=dropout_rate, occlusion=occlusion),
                         camera, low)


def _low_confidence(rng: np.random.Generator, truth: np.ndarray, rate_hz: float, dropout_rate: float,
                    occlusion: bool) -> np.ndarray:
    """(T, 15) bool: joints the tracker reports at confidence 0 (episodes, and hidden by the torso)."""
    T = len(truth)
    low = np.zeros((T, 15), dtype=bool)
    if dropout_rate > 0:
        mean_len = 1.15 * rate_hz                      # episodes of 0.3–2 s
        p_start = dropout_rate / mean_len
        t = 0
        while t < T:
            if rng.random() < p_start:
                n = int(rng.uniform(0.3, 2.0) * rate_hz)
                low[t:t + n, _DROPOUT_GROUPS[rng.integers(len(_DROPOUT_GROUPS))]] = True
                t += n
            else:
                t += 1
    if occlusion:
        # Hidden: behind the torso's front (camera z grows away from the sensor) and inside its
        # silhouette (between the shoulders/hips sideways, between the hips and the neck).
        body = truth[:, [J["L_SHOULDER"], J["R_SHOULDER"], J["L_HIP"], J["R_HIP"]]]
        x0, x1 = body[..., 0].min(axis=1), body[..., 0].max(axis=1)
        y0, y1 = body[:, 2:, 1].mean(axis=1), truth[:, J["NECK"], 1]
        z = truth[:, J["TORSO"], 2]
        p = truth[:, _OCCLUDABLE]
        hidden = ((p[..., 0] > x0[:, None] + 0.03) & (p[..., 0] < x1[:, None] - 0.03)
                  & (p[..., 1] > y0[:, None]) & (p[..., 1] < y1[:, None]) & (p[..., 2] > z[:, None] + 0.05))
        low[:, _OCCLUDABLE] |= hidden
    return low


def _bone_lengths(truth: np.ndarray) -> np.ndarray:
    return np.array([np.median(np.linalg.norm(truth[:, c] - truth[:, p], axis=1)) for p, c in NITE15_BONES])


def _event(rng: np.random.Generator, kind: str) -> dict:
    """What stays the same over a burst (which group, limb, rotation)."""
    if kind == "swap":
        return {"group": list(_SWAP_GROUPS)[rng.integers(3)]}
    if kind == "snap":
        axis = rng.standard_normal(3)
        angle = np.deg2rad(rng.uniform(60.0, 150.0))
        return {"limb": _LIMBS[rng.integers(len(_LIMBS))],
                "rot": Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()}
    return {}


def _apply(rng: np.random.Generator, kind: str, event: dict, P: np.ndarray, conf: np.ndarray, t: int) -> list[int]:
    if kind == "swap":
        idx = _SWAP_GROUPS[event["group"]]
        P[t, idx] = P[t, [NITE15_MIRROR[j] for j in idx]]
        return idx
    if kind == "snap":
        root, moved = event["limb"]
        P[t, moved] = (P[t, moved] - P[t, root]) @ event["rot"].T + P[t, root]
        return moved
    lo, hi = P[t].min(axis=0) - 0.3, P[t].max(axis=0) + 0.3
    P[t] = rng.uniform(lo, hi, size=(15, 3))
    conf[t, rng.permutation(15)[:8]] = 0.0
    return list(range(15))
