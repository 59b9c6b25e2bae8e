"""The body and its ground truth: rig joints -> parts for the shipped rigs, the labels of the
rendered pixels sit on the matching bones, the truth skeleton falls on the body's silhouette,
left/right as in messages.joint_sets."""

from __future__ import annotations

import numpy as np
import pytest

from messages.joint_sets import J, NITE15_BONES
from nodes.depth_sim import body_parts
from nodes.depth_sim.body import Body
from nodes.depth_sim.camera import KinectV1
from nodes.depth_sim.render import Room, render_ideal
from nodes.depth_sim.simulate import Simulator
from nodes.errors import UserError

L = body_parts.LABEL


def test_parts_of_the_shipped_rigs():
    mh = dict(zip(Body("rigs/makehuman/rig.yaml").rig.joint_names, Body("rigs/makehuman/rig.yaml").joint_parts))
    assert [body_parts.LEGEND[mh[j]] for j in ("hips", "chest", "clavicle.L", "neck", "head", "upperarm.L",
                                                "lowerarm.L", "hand.L", "upperleg.R", "lowerleg.R", "foot.R")] == [
        "torso", "torso", "torso", "head", "head", "l_upper_arm", "l_lower_arm", "l_hand", "r_upper_leg",
        "r_lower_leg", "r_foot"]
    rf = Body("rigs/riggedfigure/rig.yaml")
    parts = dict(zip(rf.rig.joint_names, rf.joint_parts))
    assert body_parts.LEGEND[parts["arm_joint_R_3"]] == "r_hand"
    assert body_parts.LEGEND[parts["leg_joint_L_5"]] == "l_foot"          # toes below the foot
    assert body_parts.LEGEND[parts["neck_joint_2"]] == "head"


def test_a_body_needs_a_mesh():
    with pytest.raises(UserError, match="field 'mesh'"):
        Body("rigs/humanoid/rig.yaml")


#: The NiTE segment each part lies on (joint pairs; a single joint for hands and feet).
SEGMENTS = {"head": ("NECK", "HEAD"), "l_upper_arm": ("L_SHOULDER", "L_ELBOW"), "l_lower_arm": ("L_ELBOW", "L_HAND"),
            "r_upper_arm": ("R_SHOULDER", "R_ELBOW"), "r_lower_arm": ("R_ELBOW", "R_HAND"),
            "l_upper_leg": ("L_HIP", "L_KNEE"), "l_lower_leg": ("L_KNEE", "L_FOOT"),
            "r_upper_leg": ("R_HIP", "R_KNEE"), "r_lower_leg": ("R_KNEE", "R_FOOT"),
            "l_hand": ("L_HAND", "L_HAND"), "r_hand": ("R_HAND", "R_HAND"), "l_foot": ("L_FOOT", "L_FOOT"),
            "r_foot": ("R_FOOT", "R_FOOT")}


#: How far a part's surface may lie from its segment (m): limbs their radius, feet reach to the toes,
#: RiggedFigure's head is a 30 cm box.
RADIUS = {"head": 0.2, "foot": 0.2, "hand": 0.15}


def _segment_distance(p, a, b):
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-12), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


@pytest.mark.parametrize("rig", ["makehuman", "riggedfigure"])
def test_labelled_pixels_lie_on_their_own_bone(rig, shared_data):
    sim = Simulator(shared_data / "mocap" / "cmu" / "08_09.bvh", f"rigs/{rig}/rig.yaml", distance=2.5)
    cam = sim.camera
    for i in (5, 30, 60):
        f = sim.frame(i)
        ideal = render_ideal(f.vertices, sim.body.faces, sim.body.face_labels, cam, sim.room)
        pts = ideal.points
        joints = f.truth
        for part, (a, b) in SEGMENTS.items():
            mask = ideal.labels == L[part]
            if mask.sum() < 5:
                continue
            p = pts[mask].astype(float)
            own = _segment_distance(p, joints[J[a]], joints[J[b]])
            if part.endswith(("hand", "foot")):
                # a hand swinging by the thigh is as near the thigh's axis as its own wrist: check
                # only that it is not the other side's
                mirror = SEGMENTS[("r_" if part[0] == "l" else "l_") + part[2:]]
                others = _segment_distance(p, joints[J[mirror[0]]], joints[J[mirror[1]]])
            else:
                others = np.min([_segment_distance(p, joints[x], joints[y]) for x, y in NITE15_BONES
                                 if {x, y} & {J[a], J[b]} == set()], axis=0)
            assert np.median(own) < RADIUS.get(part.partition("_")[2] or part, 0.12), (rig, i, part, np.median(own))
            assert (own < others + 0.02).mean() > 0.7, (rig, i, part)


def test_truth_skeleton_falls_on_the_silhouette(shared_data):
    for rig in ("makehuman", "riggedfigure"):
        sim = Simulator(shared_data / "mocap" / "cmu" / "131_01.bvh" if (shared_data / "mocap/cmu/131_01.bvh").exists()
                        else sorted((shared_data / "mocap" / "cmu").glob("*.bvh"))[0], f"rigs/{rig}/rig.yaml")
        inside = []
        for i in range(0, len(sim), max(1, len(sim) // 12)):
            f = sim.frame(i)
            body = f.labels >= body_parts.BODY
            uv = np.rint(sim.camera.project(f.truth)).astype(int)
            for u, v in uv:
                if 0 <= v < body.shape[0] and 0 <= u < body.shape[1]:
                    inside.append(body[max(v - 1, 0):v + 2, max(u - 1, 0):u + 2].any())
        assert len(inside) > 100 and np.mean(inside) > 0.97, (rig, np.mean(inside))


def test_left_and_right_follow_the_camera_frame_convention():
    body = Body("rigs/makehuman/rig.yaml")
    cam = KinectV1.create("320x240")
    posed = body.to_world(body.pose(), body.world_transform((0.0, 0.0, 2.5)))
    truth = cam.to_camera(posed.joints)
    # facing the sensor, the performer's right hand is on the sensor's left (+x)
    assert truth[J["R_HAND"], 0] > truth[J["L_HAND"], 0] and truth[J["HEAD"], 1] > truth[J["TORSO"], 1]
    ideal = render_ideal(posed.vertices, body.faces, body.face_labels, cam, Room())
    v, u = np.nonzero(ideal.labels == L["l_hand"])
    v2, u2 = np.nonzero(ideal.labels == L["r_hand"])
    assert u.mean() > u2.mean()            # the sensor's left is the image's left: the right hand at small u
    assert abs(cam.project(truth[J["L_HAND"]])[0] - u.mean()) < 6
