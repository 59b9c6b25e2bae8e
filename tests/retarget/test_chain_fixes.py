"""The whole-chain fixes of issue 12, each on a motion whose answer is known: a tilted camera, a
confidence-0 foot that keeps walking, a jump, and walking in place for a minute."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import messages as msg
from messages.joint_sets import J
from nodes.bag import sensor_model
from nodes.retarget import Retargeter
from nodes.retarget.floor_estimate import FloorEstimator
from nodes.rig import load_rig
from tests.retarget.metrics import landmark_positions, scaled_legs
from tests.retarget.motions import jump, walk

RIG = Path(__file__).resolve().parents[2] / "rigs" / "makehuman" / "rig.yaml"
FEET = [J["L_FOOT"], J["R_FOOT"]]


@pytest.fixture(scope="module")
def rig():
    return load_rig(RIG)


def pitched(P: np.ndarray, deg: float) -> tuple[np.ndarray, np.ndarray]:
    cam = Rotation.from_euler("x", deg, degrees=True).as_matrix()
    return P @ cam.T, cam @ [0.0, 1.0, 0.0]


def run(rt, P, conf=None, flags=None):
    return [rt.step(P[t], None if conf is None else conf[t], t / 30.0,
                    joint_flags=None if flags is None else flags[t]) for t in range(len(P))]


def angle(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.mark.parametrize("deg", [-8.0, -5.0, 3.0, 8.0])
def test_tilted_camera_is_recovered_within_a_degree_from_walking(rig, deg):
    P, planted = walk(rig, 8.0, turn_at=4.0)
    sim = sensor_model.simulate(P, 30.0, seed=3, wrong_frame_rate=0.0)     # the sensor's jitter
    Pt, true_up = pitched(sim.positions.astype(np.float64), deg)
    rt = Retargeter(rig)
    res = run(rt, Pt)
    assert angle(rt.up_cam, true_up) < 1.0, (rt.up_cam, true_up)
    normal, offset, conf, source = rt.floor_plane
    assert source == "skeleton" and conf > 0.5
    # the floor really is there: the planted feet (ankles 8 cm above it) lie on it
    feet = Pt[:, FEET][planted]
    assert abs(np.median(feet @ normal + offset) - rt.ankle_height) < 0.03
    # once estimated, walking towards and away from the camera does not make the root bob: its
    # height does not trend with the distance walked (a level-camera assumption makes it trend by
    # the tilt: tan 8° = 14 cm per metre)
    up = rig.up
    distance = P[150:, J["TORSO"], 2]
    height = np.array([r.positions[rig.root] @ up for r in res[150:]])
    k = rt.plan.leg_length / (np.linalg.norm(P[0, J["L_KNEE"]] - P[0, J["L_HIP"]])
                              + np.linalg.norm(P[0, J["L_FOOT"]] - P[0, J["L_KNEE"]]))
    assert abs(np.polyfit(distance, height, 1)[0]) < k * np.tan(np.radians(1.0))
    rt0 = Retargeter(rig, camera_up=(0.0, 1.0, 0.0))
    h0 = np.array([r.positions[rig.root] @ up for r in run(rt0, Pt)[150:]])
    assert abs(np.polyfit(distance, h0, 1)[0]) > k * np.tan(np.radians(0.7 * abs(deg)))


def test_standing_still_keeps_the_given_level_and_a_depth_floor_wins(rig):
    P, _ = walk(rig, 3.0, speed=0.0, lift=0.0)
    fe = FloorEstimator()
    for p in P:
        fe.update(p, np.ones(2, bool), 1 / 30)
    assert angle(fe.up, np.array([0.0, 1.0, 0.0])) < 0.5         # no spread, no evidence: no change
    rt = Retargeter(rig)
    n = Rotation.from_euler("x", 5.0, degrees=True).apply([0.0, 1.0, 0.0])
    rt.set_floor(n, 1.2, source="depth")
    run(rt, P[:20])
    normal, offset, conf, source = rt.floor_plane
    assert source == "depth" and angle(normal, n) < 1e-6 and offset == pytest.approx(1.2)


def test_confidence_zero_foot_that_keeps_walking_is_followed(rig):
    P, _ = walk(rig, 6.0)
    conf = np.ones(P.shape[:2])
    episode = slice(60, 120)                       # 2 s of confidence 0 on the left foot
    conf[episode, J["L_FOOT"]] = 0.0
    free = run(Retargeter(rig), P)
    res = run(Retargeter(rig), P, conf)
    lm = np.array([landmark_positions(rig, r.global_rotations, r.positions) for r in res])
    ref = np.array([landmark_positions(rig, r.global_rotations, r.positions) for r in free])
    foot, ref_foot = lm[episode, J["L_FOOT"]], ref[episode, J["L_FOOT"]]
    # the character's foot keeps walking: it covers the performer's distance …
    travelled = np.linalg.norm(foot[-1] - foot[0])
    assert travelled > 0.8 * np.linalg.norm(ref_foot[-1] - ref_foot[0]) > 0.5
    # … and stays with the fully confident run (a hold would leave it metres behind)
    # (within about a frame of a swinging foot's 2 m/s: the followed joint is smoothed a little,
    # and its contact may begin a frame apart from the confident run's)
    assert np.linalg.norm(foot - ref_foot, axis=1).max() < 0.08
    flags = np.array([r.joint_flags[rig.index("lowerleg.L")] for r in res[episode]])
    assert (flags & msg.FLAG_LOW_CONFIDENCE).all() and not (flags & msg.FLAG_HELD).any()


def test_a_predicted_foot_is_never_planted(rig):
    P, _ = walk(rig, 4.0, speed=0.0, lift=0.0)     # standing: both feet would be planted
    flags = np.zeros(P.shape[:2], dtype=np.uint8)
    flags[40:80, J["L_FOOT"]] = msg.FLAG_PREDICTED | msg.FLAG_OUTLIER
    res = run(Retargeter(rig), P, flags=flags)
    contact = np.array([r.contact for r in res])
    assert contact[20:40].all() and not contact[40:80, 0].any() and contact[40:80, 1].all()
    assert contact[90:, 0].all()


def test_a_jump_releases_the_foot_lock_and_lands_where_the_performer_does(rig):
    P, flying = jump(rig, forward=0.25)
    rt = Retargeter(rig)
    res = run(rt, P)
    contact = np.array([r.contact for r in res])
    assert contact[5:30].all()                              # standing before: planted
    high = np.array([(P[t, FEET, 1] - P[0, FEET, 1]).min() > 0.06 for t in range(len(P))])
    assert high.any() and not contact[high].any()            # in the air: released
    assert contact[-20:].all()                               # planted again after landing
    lm = np.array([landmark_positions(rig, r.global_rotations, r.positions) for r in res])
    moved = np.linalg.norm((lm[-1, FEET] - lm[0, FEET])[:, [0, 2]], axis=1)
    k = rt.plan.leg_length / np.mean([np.linalg.norm(P[0, J["L_KNEE"]] - P[0, J["L_HIP"]])
                                      + np.linalg.norm(P[0, J["L_FOOT"]] - P[0, J["L_KNEE"]])])
    assert np.allclose(moved, 0.25 * k, atol=0.02), (moved, 0.25 * k)   # not pinned to the take-off


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_no_drift_after_a_minute_of_walking_in_place(rig, factor):
    """Walking in place, each step landing a little off (2 cm at random), on a character whose legs
    are not the performer's: the character's root stays over the performer's (scaled) hips."""
    target = scaled_legs(rig, factor)
    P, planted = walk(target, 60.0, speed=0.0, landing_noise=0.02, seed=4)
    P = P + sensor_model.simulate(P, 30.0, seed=5, wrong_frame_rate=0.0).positions - P.astype(np.float32)
    rt = Retargeter(target)
    res = run(rt, P)
    lm = np.array([landmark_positions(target, r.global_rotations, r.positions) for r in res])
    pelvis = lm[:, 15]
    H = np.eye(3) - np.outer(target.up, target.up)
    drift = np.linalg.norm((pelvis - pelvis[0]) @ H.T, axis=1)
    assert drift.max() < 0.03, drift.max()
    # and the planted feet still do not slide
    contact = np.array([r.contact for r in res])
    assert contact.mean() > 0.4
    for k, f in enumerate(FEET):
        foot = lm[:, f] @ H.T
        on = np.flatnonzero(contact[1:, k] & contact[:-1, k]) + 1
        assert np.percentile(np.linalg.norm(foot[on] - foot[on - 1], axis=1), 95) < 0.002
