"""Retarget + FK onto the MakeHuman rig against CMU motion capture (exact joint positions)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from messages.joint_sets import J, NITE15_BONES
from nodes.bag.bvh import bvh_positions_nite15, read_bvh
from nodes.retarget import Retargeter
from nodes.rig import load_rig
from tests.retarget.metrics import (TORSO_TRIANGLE, arm_twist_errors, bone_direction_errors,
                                    landmark_positions, planted_foot_drift, scaled_legs, source_planted)

RIG = Path(__file__).resolve().parents[2] / "rigs" / "makehuman" / "rig.yaml"
CLIPS = ["08_09", "09_01", "131_01", "131_02", "131_03"]
MATCHABLE = [k for k, b in enumerate(NITE15_BONES) if b not in TORSO_TRIANGLE]
LIMBS = [k for k, (a, b) in enumerate(NITE15_BONES)
         if {a, b} & {J["L_ELBOW"], J["R_ELBOW"], J["L_KNEE"], J["R_KNEE"]}]


@pytest.fixture(scope="module")
def rig():
    return load_rig(RIG)


@pytest.fixture(scope="module", params=CLIPS)
def clip(request, shared_data):
    c = read_bvh(shared_data / "mocap" / "cmu" / f"{request.param}.bvh")
    return c, bvh_positions_nite15(c)


def run(rig, positions, dt, **options):
    # a level camera, as the truth is: these tests measure direction and twist transfer (the
    # camera-up estimate has its own tests in test_floor_estimate.py)
    rt = Retargeter(rig, **{"camera_up": (0.0, 1.0, 0.0), **options})
    return rt, [rt.step(p, None, k * dt) for k, p in enumerate(positions)]


@pytest.fixture(scope="module")
def absolute(rig, clip):
    c, P = clip
    return run(rig, P, c.frame_time)


LEGS = [k for k, (a, b) in enumerate(NITE15_BONES) if {a, b} & {J["L_KNEE"], J["R_KNEE"]}]


def test_absolute_matches_every_bone_direction(rig, clip, absolute):
    """Default settings: directions exact but where a constraint acts — the contact fix's leg IK
    bends planted legs a little to keep the feet still (character legs differ from the performer's)."""
    c, P = clip
    rt, res = absolute
    assert all(np.isfinite(r.rotations).all() and np.isfinite(r.root_translation).all() for r in res)
    err = bone_direction_errors(rig, res, P @ rt.plan.C.T)
    assert err[:, MATCHABLE].mean() <= 1.0
    # the root follows the performer's path (no drift, bench_chain.py), so the planted leg alone
    # keeps the foot still: the legs bend a little more than when the root took up the difference
    assert err[:, LEGS].mean() < 1.5
    _, free = run(rig, P, c.frame_time, contact_fix=False, hand_constraint=False)
    err = bone_direction_errors(rig, free, P @ rt.plan.C.T)
    assert np.percentile(err[:, LIMBS], 99) < 0.5
    # The pelvis triangle keeps the character's proportions: its sides are off by the shape
    # difference only, a constant, not by motion.
    tri = err[:, [k for k in range(14) if k not in MATCHABLE]]
    assert tri.std(axis=0).max() < 1.0


def test_paper_matches_directions_too(rig, clip):
    """The paper's method also tracks directions exactly (its flaw is twist, not direction)."""
    c, P = clip
    rt, res = run(rig, P, c.frame_time, method="paper", hand_constraint=False, joint_limits=False,
                  contact_fix=False)
    err = bone_direction_errors(rig, res, P @ rt.plan.C.T)
    assert err[:, MATCHABLE].mean() <= 1.0


def test_upper_arm_twist_follows_the_bvh_when_the_elbow_is_bent(rig, clip, absolute):
    """CMU elbows are hinges: with the elbow bent the bend plane gives the upper arm's true twist."""
    c, P = clip
    rt, res = absolute
    for side in "LR":
        e = arm_twist_errors(rig, res, c, rt.plan.C, side)
        bent = e["bend"] > 25.0
        if bent.sum() > 20:
            assert np.abs(e["upper"][bent]).mean() < 1.0
            assert np.abs(e["fore"][bent]).mean() < 1.0
        # A straight arm's twist is invisible to 15 points: it is held, so errors there are
        # whatever the performer did meanwhile (bench_retarget_show.py reports them).
        assert np.isfinite(e["upper"]).all() and np.isfinite(e["fore"]).all()


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_contact_fix_keeps_planted_feet_still_on_other_leg_lengths(rig, shared_data, factor):
    c = read_bvh(shared_data / "mocap" / "cmu" / "08_09.bvh")
    P = bvh_positions_nite15(c)
    planted = source_planted(P[:, [J["L_FOOT"], J["R_FOOT"]]], c.frame_time)
    target = scaled_legs(rig, factor)
    assert target.leg_length() == pytest.approx(factor * rig.leg_length(), rel=1e-9)
    drift = {}
    for fix in (False, True):
        _, res = run(target, P, c.frame_time, contact_fix=fix)
        lm = np.array([landmark_positions(target, r.global_rotations, r.positions) for r in res])
        drift[fix] = np.concatenate([planted_foot_drift(lm[:, J[f]], planted[:, k])
                                     for k, f in enumerate(("L_FOOT", "R_FOOT"))])
    assert len(drift[True]) >= 4
    assert np.median(drift[True]) < 0.002 < np.median(drift[False])
    assert drift[True].max() < 0.01
