"""NiTE2 skeletons: joint conversion (mirror and non-mirror), confidences, user selection — as plain
functions, and through the node with the NiTE2 stand-in (tests/sensor/nite2_standin.py) on the
real Dummy device and real recordings."""

from __future__ import annotations

import numpy as np
import pytest

import messages as msg
from messages.joint_sets import J, NITE15_JOINTS
from nodes.sensor import nite
from nodes.runtime.testing import TopicProbe, spin_node, wait_until
from nodes.sensor.node import SensorOpenNI2Node
from tests.sensor import nite2_standin


def performer(z: float, dx: float = 0.0) -> np.ndarray:
    """A person facing the sensor at depth ``z`` m, right hand raised (canonical frame: their
    right side is on the sensor's left, +x)."""
    p = np.zeros((15, 3))
    side = {"L_": -1.0, "R_": 1.0}
    for name, (x, y) in {
        "HEAD": (0.0, 0.75), "NECK": (0.0, 0.5), "TORSO": (0.0, 0.2),
        "L_SHOULDER": (0.2, 0.5), "L_ELBOW": (0.45, 0.3), "L_HAND": (0.5, 0.05),
        "R_SHOULDER": (0.2, 0.5), "R_ELBOW": (0.35, 0.75), "R_HAND": (0.3, 1.0),
        "L_HIP": (0.12, -0.1), "L_KNEE": (0.14, -0.55), "L_FOOT": (0.15, -0.95),
        "R_HIP": (0.12, -0.1), "R_KNEE": (0.13, -0.55), "R_FOOT": (0.16, -0.95),
    }.items():
        s = side.get(name[:2], 0.0)
        p[J[name]] = (dx + (s * x if s else x), y, z + (-0.25 if name == "R_HAND" else 0.0))
    return p


CONFIDENCE = np.array([1, 1, 1, 0.5, 1, 0.5, 0, 1, 1, 1, 1, 0.5, 1, 1, 0], float)  # canonical order


# ----------------------------------------------------------------------------- plain functions
def test_joint_table_matches_the_bindings_enum():
    from openni._nite2 import NiteJointType
    for cname, value in NiteJointType._names_.items():
        short = cname.removeprefix("NITE_JOINT_").replace("LEFT_", "L_").replace("RIGHT_", "R_")
        assert nite.NITE_JOINT_NAMES[value] == short
    assert tuple(nite.NITE_JOINT_NAMES[i] for i in range(15)) == NITE15_JOINTS


def test_mirrored_nite_joints_are_canonical_already():
    mm = np.arange(45, dtype=float).reshape(15, 3) * 10
    pos, conf = nite.to_canonical(mm, CONFIDENCE, mirrored=True)
    assert pos.dtype == np.float32 and conf.dtype == np.float32
    assert pos == pytest.approx(mm / 1000)
    assert conf == pytest.approx(CONFIDENCE)


def test_non_mirrored_nite_joints_are_negated_and_renamed():
    """Mirroring off: NiTE's x points to the sensor's right and it calls the performer's right
    hand LEFT_HAND. Written out by hand for one joint pair."""
    mm = np.zeros((15, 3))
    conf = np.ones(15)
    mm[6] = (-300.0, 1000.0, 2750.0)   # NiTE LEFT_HAND: image-left of a non-mirrored image
    mm[7] = (500.0, 50.0, 3000.0)      # NiTE RIGHT_HAND
    conf[6], conf[7] = 1.0, 0.5
    pos, c = nite.to_canonical(mm, conf, mirrored=False)
    assert pos[J["R_HAND"]] == pytest.approx((0.3, 1.0, 2.75))
    assert pos[J["L_HAND"]] == pytest.approx((-0.5, 0.05, 3.0))
    assert pos[J["R_HAND"], 0] > pos[J["L_HAND"], 0]  # performer facing the sensor
    assert (c[J["R_HAND"]], c[J["L_HAND"]]) == (1.0, 0.5)


def test_confidences_are_clipped_and_nan_is_zero():
    _, c = nite.to_canonical(np.zeros((15, 3)), [np.nan, 1.5, -0.2, 0.5] + [1.0] * 11, mirrored=True)
    assert list(c[:4]) == [0.0, 1.0, 0.0, 0.5]


@pytest.mark.parametrize("candidates, current, expected", [
    ([], None, None),
    ([(1, 3000.0), (2, 2000.0)], None, 2),            # nearest
    ([(1, 2100.0), (2, 2000.0)], 1, 1),               # current stays within the margin
    ([(1, 2600.0), (2, 2000.0)], 1, 2),               # a clearly nearer user takes over
    ([(1, 3000.0)], 2, 1),                            # the current one is gone
    ([(1, 0.0), (2, float("nan")), (3, 4000.0)], None, 3),  # no centre of mass: not a candidate
])
def test_select_user(candidates, current, expected):
    assert nite.select_user(candidates, current) == expected


def test_find_install(tmp_path):
    redist = tmp_path / "Redist"
    redist.mkdir()
    assert "not set" in nite.find_install({}, tmp_path)[1]
    assert "has no libNiTE2.so" in nite.find_install({"NITE2_REDIST64": str(redist)}, tmp_path)[1]
    (redist / "libNiTE2.so").write_bytes(b"")
    assert "data folder 'NiTE2' not found" in nite.find_install({"NITE2_REDIST64": str(redist)}, tmp_path)[1]
    (tmp_path / "work" / "NiTE2").mkdir(parents=True)
    found, _ = nite.find_install({"NITE2_REDIST": str(redist)}, tmp_path / "work")
    assert found == nite.NiteInstall(redist, tmp_path / "work")  # the working directory comes first
    (redist / "NiTE2").mkdir()
    found, _ = nite.find_install({"NITE2_REDIST64": str(redist)}, tmp_path)
    assert found == nite.NiteInstall(redist, redist)


def test_standin_keeps_the_bindings_api():
    """The stand-in offers what the bindings' nite2 module offers (names and call signatures)."""
    import inspect
    from openni import nite2 as real
    for name in ("initialize", "is_initialized", "unload", "get_version", "UserTracker", "UserTrackerFrame",
                 "UserTrackerListener", "UserData", "Skeleton", "PoseData", "JointType", "SkeletonState",
                 "UserState", "Point3f", "HandTracker"):
        assert hasattr(nite2_standin, name), name
    for cls in ("UserTracker", "UserTrackerListener"):
        for meth, fn in vars(getattr(real, cls)).items():
            if callable(fn) and not meth.startswith("__"):
                mine = getattr(getattr(nite2_standin, cls), meth)
                assert list(inspect.signature(mine).parameters) == list(inspect.signature(fn).parameters), meth
    assert nite2_standin.UserData is real.UserData and nite2_standin.Skeleton is real.Skeleton


# ----------------------------------------------------------------------------- through the node
def _scene(*users) -> None:
    nite2_standin.SCENE.users[:] = list(users)


def test_node_publishes_the_nearest_tracked_user(nite_install):
    far, near = performer(3.0, dx=0.6), performer(2.0, dx=-0.4)
    _scene(nite2_standin.ScriptedUser(1, far), nite2_standin.ScriptedUser(2, near, CONFIDENCE, last=25))
    with TopicProbe("/skeleton", msg.Skeleton) as skel, TopicProbe("/depth", msg.DepthImage) as depth, \
            spin_node(SensorOpenNI2Node, uri="dummy") as node:
        first = skel.wait_for(5, timeout=10)
        wait_until(lambda: any(m.user_id == 1 for m in skel.received), timeout=10, message="switch to user 1")
        depths = depth.wait_for(40, timeout=10)
    assert node.diagnostics_extra["skeleton"] == "nite2"
    m = first[0]
    assert (m.joint_set, m.user_id) == ("nite15", 2)
    assert m.positions.dtype == np.float32 and m.positions.shape == (15, 3)
    assert m.positions == pytest.approx(near, abs=1e-5)
    assert m.confidence == pytest.approx(CONFIDENCE)
    assert m.positions[J["R_HAND"], 0] > m.positions[J["L_HAND"], 0]
    assert m.stamp in {d.stamp for d in depths}  # the skeleton shares its depth frame's stamp
    # user 2 leaves after frame 25: the node switches to user 1
    after = [s for s in skel.received if s.user_id == 1]
    assert after[0].positions == pytest.approx(far, abs=1e-5)
    assert after[0].confidence == pytest.approx(np.ones(15))


def test_users_are_not_published_before_nite_tracks_them(nite_install):
    _scene(nite2_standin.ScriptedUser(7, performer(2.5), first=10))
    with TopicProbe("/skeleton", msg.Skeleton) as skel, TopicProbe("/depth", msg.DepthImage) as depth, \
            spin_node(SensorOpenNI2Node, uri="dummy"):
        got = skel.wait_for(1, timeout=10)
        n_depth_before = sum(1 for d in depth.received if d.stamp < got[0].stamp)
    # appears at tracker frame 10, tracked CALIBRATION_FRAMES later (after the node asked NiTE to)
    assert n_depth_before >= 10 + nite2_standin.CALIBRATION_FRAMES - 3  # the probe may miss a few first frames


@pytest.mark.parametrize("mirrored", [False, True])
def test_mirroring_is_undone_for_skeleton_and_depth(nite_install, recording, mirrored_recording, mirrored):
    """The same recording, declared mirrored or not: NiTE reports in either convention; the node
    publishes the same true skeleton, and the depth image as the camera sees it."""
    path, live = mirrored_recording if mirrored else recording
    truth = performer(2.2)
    _scene(nite2_standin.ScriptedUser(3, truth, CONFIDENCE))
    with TopicProbe("/skeleton", msg.Skeleton) as skel, TopicProbe("/depth", msg.DepthImage) as depth, \
            spin_node(SensorOpenNI2Node, uri=str(path), wait_for=["/depth", "/skeleton"]) as node:
        got = skel.wait_for(5, timeout=10)
        depths = depth.wait_for(20, timeout=10)
        assert node.sensor.mirrored is mirrored
    assert got[0].positions == pytest.approx(truth, abs=1e-5)
    assert got[0].confidence == pytest.approx(CONFIDENCE)
    # the file holds the same pixels either way; declared mirrored, they are flipped back
    expected = [np.fliplr(img) for img in live] if mirrored else live
    first = next(k for k, img in enumerate(expected) if np.array_equal(img, depths[0].depth))
    assert all(np.array_equal(d.depth, expected[first + k]) for k, d in enumerate(depths))


def test_skeleton_off_never_loads_nite(nite_install):
    _scene(nite2_standin.ScriptedUser(1, performer(2.0)))
    with spin_node(SensorOpenNI2Node, uri="dummy", skeleton="off") as node:
        wait_until(lambda: node.counts["depth"] >= 3, timeout=10, message="depth frames")
        assert "/skeleton" not in node._publishers and not nite2_standin.is_initialized()
