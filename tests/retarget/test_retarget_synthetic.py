"""The retarget on hand-made motions whose answer is known from geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import messages as msg
from messages.joint_sets import J
from nodes.retarget import Retargeter
from nodes.rig import load_rig

RIG = Path(__file__).resolve().parents[2] / "rigs" / "makehuman" / "rig.yaml"


@pytest.fixture(scope="module")
def rig():
    return load_rig(RIG)


def standing(rig) -> np.ndarray:
    """The rig's own rest landmarks, placed in the camera frame facing the sensor 2.5 m away."""
    from nodes.retarget.plan import camera_to_character
    C = camera_to_character(rig)
    pts = np.array([rig.landmarks[n].position for n in msg.joint_sets.NITE15_JOINTS])
    return pts @ C + [0.0, 0.0, 2.5]          # C is orthogonal: C.T maps character -> camera


def arm_cone_loop(rig, half_angle_deg: float, n: int = 360) -> np.ndarray:
    """Frames where the left upper arm (with its bent forearm rigidly attached) sweeps a cone of
    ``half_angle_deg`` around its rest direction and comes back."""
    base = standing(rig)
    sh, el, ha = J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"]
    axis = base[el] - base[sh]
    axis /= np.linalg.norm(axis)
    perp = np.cross(axis, [0.0, 0.0, 1.0])
    perp /= np.linalg.norm(perp)
    frames = []
    for k in range(n + 1):
        tilt = Rotation.from_rotvec(np.radians(half_angle_deg) * perp)
        spin = Rotation.from_rotvec(2 * np.pi * k / n * axis)
        # Rotate the arm by spin·tilt·spin⁻¹ : its direction goes round the cone, no own twist.
        R = spin * tilt * spin.inv()
        p = base.copy()
        p[el] = base[sh] + R.apply(base[el] - base[sh])
        p[ha] = base[sh] + R.apply(base[ha] - base[sh])
        frames.append(p)
    return np.array(frames)


def upper_arm_twist_change(rig, results) -> float:
    """Degrees the left upper arm's global rotation differs between the first and last frame."""
    j = rig.index("upperarm.L")
    rel = results[-1].global_rotations[j] @ results[0].global_rotations[j].T
    return float(np.degrees(Rotation.from_matrix(rel).magnitude()))


@pytest.mark.parametrize("half_angle, expected_drift", [(10.0, 5.5), (30.0, 48.2), (60.0, 180.0)])
def test_paper_method_drifts_by_the_solid_angle_and_absolute_does_not(rig, half_angle, expected_drift):
    """After a closed cone loop the paper's accumulated minimal rotations leave a twist equal to
    the enclosed solid angle 2π(1 − cos θ) (ALGORITHMS.md §1: 10° → 5.5°, 30° → 48°, 60° → 180°)."""
    frames = arm_cone_loop(rig, half_angle)
    out = {}
    for method in ("paper", "absolute"):
        rt = Retargeter(rig, method, hand_constraint=False, joint_limits=False, contact_fix=False)
        out[method] = [rt.step(p, None, k / 30) for k, p in enumerate(frames)]
    solid = np.degrees(2 * np.pi * (1 - np.cos(np.radians(half_angle))))
    assert solid == pytest.approx(expected_drift, abs=0.5)
    assert upper_arm_twist_change(rig, out["paper"]) == pytest.approx(min(solid, 360 - solid), abs=1.5)
    assert upper_arm_twist_change(rig, out["absolute"]) < 1e-6


def test_straightening_and_rebending_the_arm_never_flips_or_nans(rig):
    """The elbow goes from bent to exactly straight (and a little past) and back, with sensor
    noise (2 mm): the upper arm never jumps (a flip would be ~180°; noise alone moves the bend
    normal up to ~10° per frame while the bend is 8–22°) and its twist returns to where it was."""
    base = standing(rig)
    sh, el, ha = J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"]
    upper = base[el] - base[sh]
    fore_len = np.linalg.norm(base[ha] - base[el])
    bent_dir = (base[ha] - base[el]) / fore_len
    straight_dir = upper / np.linalg.norm(upper)
    rng = np.random.default_rng(0)
    frames = []
    for s in np.concatenate([np.linspace(0, 1.1, 60), np.full(30, 1.0), np.linspace(1.1, 0, 60)]):
        d = (1 - s) * bent_dir + s * straight_dir
        p = base.copy()
        p[ha] = base[el] + fore_len * d / np.linalg.norm(d)
        frames.append(p + rng.normal(scale=0.002, size=p.shape))
    rt = Retargeter(rig, hand_constraint=False, joint_limits=False, contact_fix=False)
    res = [rt.step(p, None, k / 30) for k, p in enumerate(frames)]
    G = np.array([r.global_rotations[rig.index("upperarm.L")] for r in res])
    assert np.isfinite(G).all() and all(np.isfinite(r.rotations).all() for r in res)
    steps = np.degrees(Rotation.from_matrix(G[1:] @ np.swapaxes(G[:-1], 1, 2)).magnitude())
    assert steps.max() < 15.0, f"upper arm jumped {steps.max():.1f}° in one frame"
    back = np.degrees(Rotation.from_matrix(G[-1] @ G[0].T).magnitude())
    assert back < 3.0


def test_exactly_straight_and_antiparallel_limbs_give_finite_rotations(rig):
    base = standing(rig)
    p = base.copy()
    # Left arm exactly straight; right forearm folded back onto the upper arm (180°).
    p[J["L_HAND"]] = p[J["L_ELBOW"]] + (p[J["L_ELBOW"]] - p[J["L_SHOULDER"]])
    p[J["R_HAND"]] = p[J["R_SHOULDER"]]
    # Legs straight down, then the right one folded up to the hip.
    p[J["L_FOOT"]] = p[J["L_KNEE"]] + (p[J["L_KNEE"]] - p[J["L_HIP"]])
    rt = Retargeter(rig)
    r = rt.step(p, None, 0.0)
    assert np.isfinite(r.rotations).all() and np.isfinite(r.root_translation).all()
    np.testing.assert_allclose(np.linalg.norm(r.rotations, axis=1), 1.0, atol=1e-5)


def test_rest_landmarks_give_the_rest_pose(rig):
    """Feeding the character's own rest pose yields identity rotations and no root offset."""
    rt = Retargeter(rig, contact_fix=False, floor_height=float(standing(rig)[[J["L_FOOT"], J["R_FOOT"]], 1].min() - 0.08))
    r = rt.step(standing(rig), np.ones(15), 0.0)
    np.testing.assert_allclose(np.abs(r.rotations[:, 0]), 1.0, atol=1e-6)
    np.testing.assert_allclose(r.root_translation, 0.0, atol=1e-6)
    np.testing.assert_allclose(r.positions, rig.rest_positions, atol=1e-6)
    assert r.flags == 0 and not r.joint_flags.any()


def test_camera_frame_handedness(rig):
    """The performer's left hand raised (camera -x side, facing the sensor) raises the
    character's left hand (its +left side), never the right: nothing is mirrored."""
    p = standing(rig)
    sh, el, ha = J["L_SHOULDER"], J["L_ELBOW"], J["L_HAND"]
    up = np.array([0.0, 1.0, 0.0])
    p[el] = p[sh] + 0.3 * up
    p[ha] = p[el] + 0.25 * up
    assert p[ha, 0] < p[J["R_HAND"], 0]       # the camera frame puts the performer's left at -x
    r = Retargeter(rig, contact_fix=False).step(p, None, 0.0)
    from tests.retarget.metrics import landmark_positions
    lm = landmark_positions(rig, r.global_rotations, r.positions)
    assert lm[ha] @ rig.up > lm[J["HEAD"]] @ rig.up - 0.1
    assert lm[J["R_HAND"]] @ rig.up < lm[J["R_SHOULDER"]] @ rig.up
    assert (lm[ha] - lm[J["R_HAND"]]) @ rig.left > 0
