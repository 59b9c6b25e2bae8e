"""Global bone rotations from sensor points: the drift-free ``absolute`` method and the paper's.

Input: the 16 sensor points (NiTE-15 + PELVIS) already turned into the character frame.
Output: (J, 3, 3) global rotations ``G`` of every rig joint (rest = identity), such that each
driven bone's from→to landmark direction on the character equals the sensor's.

* :func:`solve_absolute` — per frame, path independent (ALGORITHMS.md §1 (b)): the root from the
  pelvis frame, the chest from TORSO→NECK and the shoulder line, each limb from its bend plane
  (upper bone), the lower bone swinging minimally from the upper (a hinge about the bend normal);
  when a limb is nearly straight
  (bend < 22°) the bend normal is blended towards the last trusted twist, which itself starts as
  the parent's swing frame — so no NaN and no flip. Spine, neck and clavicles swing minimally
  from their parent.
* :func:`solve_paper` — Ma, Xu & Liu §2.1, eq. 1–2: each bone's rotation is the previous frame's
  multiplied by the minimal rotation from the previous bone direction to the current one
  (``R_t = ΔR(a_{t-1} → a_t) · R_{t-1}``), starting from the minimal rotation out of the rest
  direction. It is the reference to compare against; it drifts in twist (path dependent).
"""

from __future__ import annotations

import numpy as np

from messages.joint_sets import J as NITE

from .plan import (BEND_HIGH_DEG, BEND_LOW_DEG, BEND_OFFSET_HIGH_M, BEND_OFFSET_LOW_M, PELVIS,
                   TWIST_RATE_MAX_DEG_S, Plan)
from .rotations import cross, dot, frame, min_rotation, rotate_min, unit

_LOW, _HIGH = np.radians(BEND_LOW_DEG), np.radians(BEND_HIGH_DEG)
_RATE = np.radians(TWIST_RATE_MAX_DEG_S)
TRUST_FRAMES = 3
# Root and chest frames: primary (PELVIS->NECK, TORSO->NECK), secondary (hip line, shoulder line).
_PRIMARY_FROM = np.array([PELVIS, NITE["TORSO"]])
_PRIMARY_TO = np.array([NITE["NECK"], NITE["NECK"]])
_SECONDARY_FROM = np.array([NITE["R_HIP"], NITE["R_SHOULDER"]])
_SECONDARY_TO = np.array([NITE["L_HIP"], NITE["L_SHOULDER"]])


class SolverState:
    """What a solver remembers between frames (per limb twist; the paper's running rotations)."""

    def __init__(self, plan: Plan):
        self.twist = np.zeros(len(plan.limbs))        # trusted twist angle vs the swing frame
        self.seen = np.zeros(len(plan.limbs), dtype=int)  # frames the twist was measured (bent limb)
        self.paper_G: np.ndarray | None = None        # (J, 3, 3) the paper's running rotations
        self.paper_dirs: np.ndarray | None = None     # (J, 3) last bone directions
        self._plan = plan
        idx = lambda key: np.array([d[key] for d in plan.limbs])  # noqa: E731
        self.la, self.lb, self.lc = idx("a"), idx("b"), idx("c")
        self.lup, self.llo, self.lref = idx("upper"), idx("lower"), idx("ref")
        self.r1 = np.array([d["r1"] for d in plan.limbs])
        self.n0 = np.array([d["n0"] for d in plan.limbs])
        self.F0uT = np.array([d["F0u"].T for d in plan.limbs])
        self.r2 = np.array([d["r2"] for d in plan.limbs])
        self.fold = np.array([d["fold"] for d in plan.limbs])
        self.twist_max = np.array([d["twist_max"] for d in plan.limbs])
        self.stages = _swing_stages(plan)
        # When the first swing stage hangs off the root and chest only, solve_absolute folds it
        # into the lower limbs' batch (the follower stages before it copy limb rotations only).
        first = next((st[1] for st in self.stages if st[0] == "swing"), None)
        self.merge_first_swing = (first if first is not None
                                  and set(first["parent"].tolist()) <= {plan.root, plan.chest} else None)

    def reset(self) -> None:
        self.twist[:] = 0.0
        self.seen[:] = 0
        self.paper_G = None
        self.paper_dirs = None


def _swing_stages(plan: Plan) -> list:
    """Swing bones grouped so that each group's parents are solved before it, interleaved with
    the followers (non-driven joints, which copy their parent's rotation)."""
    done = {plan.root, plan.chest} | {d["upper"] for d in plan.limbs} | {d["lower"] for d in plan.limbs}
    swings = list(plan.swings)
    followers = list(plan.followers)
    stages = []
    while swings or followers:
        fol = [(j, p) for j, p in followers if p in done]
        while fol:                     # followers of followers resolve level by level
            stages.append(("follow", np.array([j for j, _ in fol]), np.array([p for _, p in fol])))
            done |= {j for j, _ in fol}
            followers = [(j, p) for j, p in followers if j not in done]
            fol = [(j, p) for j, p in followers if p in done]
        ready = [d for d in swings if d["parent"] in done]
        if not ready:
            if swings or followers:
                raise RuntimeError("rig plan: joints whose parents are never solved")
            break
        stages.append(("swing", _batch(ready)))
        done |= {d["joint"] for d in ready}
        swings = [d for d in swings if d["joint"] not in done]
    return stages


def _batch(group: list) -> dict:
    return {k: np.array([d[k] for d in group]) for k in ("joint", "parent", "a", "b", "r_hat", "r_len", "o_rest")}


def _swing_directions(G: np.ndarray, P: np.ndarray, s: dict) -> np.ndarray:
    """Unit directions from each swing bone's pivot that put its 'to' landmark on the sensor ray
    from its 'from' landmark (exact when the 'from' point is off the pivot, e.g. NECK→shoulder
    from the clavicle's sternal end): solve |s·d - o| = |r| for the far root s."""
    Gp = G[s["parent"]]
    o = (Gp @ s["o_rest"][..., None])[..., 0]       # from-landmark -> pivot, current
    d, _ = unit(P[s["b"]] - P[s["a"]])
    do = dot(d, o)
    disc = np.maximum(do * do - dot(o, o) + s["r_len"] ** 2, 0.0)
    q = (do + np.sqrt(disc))[:, None] * d
    return unit(q - o)[0]


def _follow_and_swing(G: np.ndarray, P: np.ndarray, state: SolverState, skip_first_swing: bool = False) -> None:
    skipping = skip_first_swing
    for kind, *data in state.stages:
        if kind == "follow":
            G[data[0]] = G[data[1]]
            continue
        if skipping:
            skipping = False
            continue
        s = data[0]
        u = _swing_directions(G, P, s)
        Gp = G[s["parent"]]
        local_dir = np.einsum("nji,nj->ni", Gp, u)
        G[s["joint"]] = Gp @ min_rotation(s["r_hat"], local_dir)


def _ramp(x, lo, hi):
    """0 below ``lo``, 1 above ``hi``, linear between (np.clip's wrapper costs ~5 µs)."""
    return np.minimum(np.maximum((x - lo) * (1.0 / (hi - lo)), 0.0), 1.0)


def solve_absolute(plan: Plan, P: np.ndarray, state: SolverState, dt: float = 1 / 30
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3, 3) global rotations, and the (4,) bend angles of the limbs (radians). ``dt`` (s)
    bounds how far a limb's twist may turn since the last frame."""
    G = np.empty((plan.n_joints, 3, 3))
    F, _ = frame(P[_PRIMARY_TO] - P[_PRIMARY_FROM], P[_SECONDARY_TO] - P[_SECONDARY_FROM])
    G[plan.root] = F[0] @ plan.root_F0.T
    G[plan.chest] = F[1] @ plan.chest_F0.T

    v1 = P[state.lb] - P[state.la]
    v2 = P[state.lc] - P[state.lb]
    d1, len1 = unit(v1)
    d2, len2 = unit(v2)
    Pref = G[state.lref]
    r1w = (Pref @ state.r1[:, :, None])[..., 0]
    n_ref = rotate_min(r1w, d1, (Pref @ state.n0[:, :, None])[..., 0])
    n_meas, sin_b = unit(cross(d1, d2))
    bend = np.arctan2(sin_b, dot(d1, d2))
    phi_meas = np.arctan2(dot(cross(n_ref, n_meas), d1),
                          dot(n_ref, n_meas))
    folded = state.fold & (np.abs(phi_meas) > 0.5 * np.pi)      # knee bent the other way
    phi_meas = np.where(folded, phi_meas - np.copysign(np.pi, phi_meas), phi_meas)
    # Distance of the middle joint from the line through the outer two.
    offset = len1 * len2 * sin_b / np.maximum(len1 + len2, 1e-9)     # |v1 + v2| ≈ len1 + len2 here
    w = _ramp(bend, _LOW, _HIGH) * _ramp(offset, BEND_OFFSET_LOW_M, BEND_OFFSET_HIGH_M)
    delta = (phi_meas - state.twist + np.pi) % (2 * np.pi) - np.pi
    # The rate bound guards a known twist against a noisy bend plane; until a limb's twist has been
    # measured on TRUST_FRAMES bent frames (the start of a take) there is nothing to guard: take the
    # measurement (a wrong first frame is overwritten by the next ones).
    trusted = state.seen >= TRUST_FRAMES
    step = np.where(trusted, np.minimum(np.maximum(w * delta, -_RATE * dt), _RATE * dt),
                    np.where(w >= 0.5, delta, w * delta))
    state.seen += w >= 0.5
    phi = state.twist + step
    # An elbow bends one way only: a remembered twist more than 90° from a measurable bend plane
    # (a wrong frame, or a straight arm that bent while the twist could not be seen) would put the
    # bend backwards and the joint-limit cone would fold the forearm away from the sensor's: the
    # measurement wins.
    backwards = ~state.fold & (w >= 0.5) & (np.abs((phi_meas - phi + np.pi) % (2 * np.pi) - np.pi) > 0.5 * np.pi)
    phi = np.where(backwards, phi_meas, phi)
    phi = np.minimum(np.maximum(phi, -state.twist_max), state.twist_max)
    state.twist = phi
    n_used = np.cos(phi)[:, None] * n_ref + np.sin(phi)[:, None] * cross(d1, n_ref)
    Fu, _ = frame(d1, n_used, primary_is_unit=True)
    Gu = Fu @ state.F0uT
    G[state.lup] = Gu
    # The lower bone swings minimally from where the upper bone carries it: a pure hinge about
    # the bend normal when that normal is the measured one, and no spurious twist when it is not.
    lower_from = (Gu @ state.r2[:, :, None])[..., 0]
    first = state.merge_first_swing
    if first is None:
        G[state.llo] = min_rotation(lower_from, d2) @ Gu
        _follow_and_swing(G, P, state)
        return G, bend
    # The first swing stage hangs off the root and chest only: one batched minimal rotation for it
    # and the lower limbs.
    n = len(state.llo)
    Gp = G[first["parent"]]
    u = _swing_directions(G, P, first)
    local_dir = (np.swapaxes(Gp, -1, -2) @ u[:, :, None])[..., 0]
    R = min_rotation(np.concatenate([lower_from, first["r_hat"]]), np.concatenate([d2, local_dir]))
    G[state.llo] = R[:n] @ Gu
    G[first["joint"]] = Gp @ R[n:]
    _follow_and_swing(G, P, state, skip_first_swing=True)
    return G, bend


def _paper_update(G: np.ndarray, state: SolverState, joints: np.ndarray, dirs: np.ndarray,
                  rest_dirs: np.ndarray) -> None:
    """Eq. 2: G_t = ΔR(a_{t-1} → a_t) · G_{t-1}; on the first frame ΔR from the rest direction."""
    if state.paper_dirs is None:
        G[joints] = min_rotation(rest_dirs, dirs)
    else:
        G[joints] = min_rotation(state.paper_dirs[joints], dirs) @ state.paper_G[joints]


def solve_paper(plan: Plan, P: np.ndarray, state: SolverState) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3, 3) global rotations by the paper's incremental minimal rotations, and bend angles."""
    J = plan.n_joints
    G = np.empty((J, 3, 3))
    dirs = np.empty((J, 3))
    lm = plan.rig.landmarks
    hip = unit(P[NITE["L_HIP"]] - P[NITE["R_HIP"]])[0]
    neck = unit(P[NITE["NECK"]] - P[NITE["TORSO"]])[0]
    d1, _ = unit(P[state.lb] - P[state.la])
    d2, _ = unit(P[state.lc] - P[state.lb])
    joints = np.concatenate([[plan.root, plan.chest], state.lup, state.llo])
    cur = np.concatenate([hip[None], neck[None], d1, d2])
    rest = np.concatenate([
        unit(lm["L_HIP"].position - lm["R_HIP"].position)[0][None],
        unit(lm["NECK"].position - plan.rig.rest_positions[plan.chest])[0][None],
        state.r1, np.array([d["r2"] for d in plan.limbs])])
    _paper_update(G, state, joints, cur, rest)
    dirs[joints] = cur
    # Swing bones: directions depend on the parent's (paper) rotation.
    for stage in state.stages:
        if stage[0] == "follow":
            G[stage[1]] = G[stage[2]]
            continue
        s = stage[1]
        u = _swing_directions(G, P, s)
        _paper_update(G, state, s["joint"], u, s["r_hat"])
        dirs[s["joint"]] = u
    state.paper_G = G.copy()
    if state.paper_dirs is None:
        state.paper_dirs = np.zeros((J, 3))
    state.paper_dirs[:] = dirs
    bend = np.arctan2(np.linalg.norm(cross(d1, d2), axis=1), dot(d1, d2))
    return G, bend
