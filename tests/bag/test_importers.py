"""Importers on every real dataset file: frame counts match the source (counted here independently),
bone lengths are plausible in metres, the joint mapping and the handedness hold on known poses."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import messages as msg
from messages.joint_sets import J, NITE15_BONES, NITE15_JOINTS
from nodes.bag.bagfile import BagReader
from nodes.bag.datasets import read_cad60, read_msr3d, read_utkinect
from nodes.bag.importers import import_file
from nodes.bag.joint_mapping import SDK20_JOINTS, sdk20_to_nite15
from nodes.errors import UserError

#: plausible adult bone lengths (m): (min, max) of the median over a take
PLAUSIBLE = {
    ("TORSO", "NECK"): (0.15, 0.40), ("NECK", "HEAD"): (0.08, 0.35),
    ("NECK", "L_SHOULDER"): (0.10, 0.28), ("NECK", "R_SHOULDER"): (0.10, 0.28),
    ("L_SHOULDER", "L_ELBOW"): (0.18, 0.38), ("R_SHOULDER", "R_ELBOW"): (0.18, 0.38),
    ("L_ELBOW", "L_HAND"): (0.15, 0.42), ("R_ELBOW", "R_HAND"): (0.15, 0.42),
    ("TORSO", "L_HIP"): (0.10, 0.40), ("TORSO", "R_HIP"): (0.10, 0.40),
    # MSR Action3D's thighs measure 0.49-0.63 m: its pre-release tracker puts the hips high
    ("L_HIP", "L_KNEE"): (0.28, 0.65), ("R_HIP", "R_KNEE"): (0.28, 0.65),
    ("L_KNEE", "L_FOOT"): (0.25, 0.55), ("R_KNEE", "R_FOOT"): (0.25, 0.55),
}


def bone_medians(P: np.ndarray) -> dict:
    return {(NITE15_JOINTS[p], NITE15_JOINTS[c]): float(np.median(np.linalg.norm(P[:, c] - P[:, p], axis=1)))
            for p, c in NITE15_BONES}


def check_canonical_layout(P: np.ndarray, where: str, upright_fraction: float = 0.8) -> None:
    """Metres, in front of the sensor, upright, facing it: the canonical frame of messages.joint_sets."""
    bones = bone_medians(P)
    for bone, (lo, hi) in PLAUSIBLE.items():
        assert lo <= bones[bone] <= hi, f"{where}: {bone} median {bones[bone]:.3f} m not in [{lo}, {hi}]"
    assert np.median(P[:, :, 2]) > 1.0, f"{where}: performer should be metres in front of the sensor (+z)"
    up = P[:, J["HEAD"]] - 0.5 * (P[:, J["L_HIP"]] + P[:, J["R_HIP"]])
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    assert np.mean(up[:, 1] > 0.5) >= upright_fraction, f"{where}: hip centre -> head should be +y"
    # facing the sensor: the performer's right is at +x (the sensor's left), so
    # (R_SHOULDER - L_SHOULDER) x up points away from the sensor (+z) and up x (R - L) towards it
    across = P[:, J["R_SHOULDER"]] - P[:, J["L_SHOULDER"]]
    towards = np.cross([0.0, 1.0, 0.0], across)
    assert np.median(towards[:, 2]) < 0, f"{where}: the performer should face the sensor (-z)"
    assert np.median(across[:, 0]) > 0, f"{where}: x(R_SHOULDER) > x(L_SHOULDER)"


def read_bag_skeletons(path, topic="/skeleton"):
    ms = [m.decode() for m in BagReader(path).messages([topic])]
    return np.stack([m.positions for m in ms]), np.array([m.stamp for m in ms]), ms


# ------------------------------------------------------------------ CAD-60

def cad60_files(root):
    return sorted((root / "kinect" / "CAD60").glob("[0-9]*.txt"))


def test_cad60_every_file(shared_data, tmp_path):
    files = cad60_files(shared_data)
    assert len(files) >= 6
    for f in files:
        rows = [line for line in f.read_text().splitlines() if line.strip() and line.strip() != "END"]
        out = tmp_path / (f.stem + ".mcap")
        import_file("cad60", f, out)
        P, stamps, ms = read_bag_skeletons(out)
        assert len(P) == len(rows), f.name
        ids = np.array([int(r.split(",")[0]) for r in rows])
        np.testing.assert_allclose(stamps, (ids - ids[0]) / 30.0, atol=1e-9)
        # metres: the raw HEAD x, y, z in mm of the first row, divided by 1000 (columns 11-13)
        first = [float(v) for v in rows[0].split(",")[11:14]]
        np.testing.assert_allclose(P[0, J["HEAD"]], np.array(first) / 1000, atol=1e-6)
        conf = np.stack([m.confidence for m in ms])
        assert set(np.unique(conf)) <= {0.0, 1.0}
        check_canonical_layout(P.astype(float), f.name, upright_fraction=0.6)


def test_cad60_joint_order_on_raw_columns(shared_data):
    f = cad60_files(shared_data)[0]
    raw = [float(v) for v in f.read_text().splitlines()[0].rstrip().rstrip(",").split(",")]
    take = read_cad60(f)
    # file order: HEAD NECK TORSO L_SHOULDER L_ELBOW R_SHOULDER R_ELBOW L_HIP L_KNEE R_HIP R_KNEE (with
    # orientation, 14 values from column 1) then L_HAND R_HAND L_FOOT R_FOOT (4 values from column 155)
    col = {"HEAD": 11, "TORSO": 2 * 14 + 11, "R_ELBOW": 6 * 14 + 11, "R_KNEE": 10 * 14 + 11,
           "L_HAND": 155, "R_FOOT": 155 + 12}
    for name, c in col.items():
        np.testing.assert_allclose(take.positions[0, J[name]], np.array(raw[c:c + 3]) / 1000, atol=1e-6)
    mirrored = read_cad60(f, mirror=True)
    np.testing.assert_allclose(mirrored.positions[0, J["L_HAND"]] * [-1, 1, 1], take.positions[0, J["R_HAND"]])


# ------------------------------------------------------------------ UTKinect

def test_utkinect_every_file(shared_data, tmp_path):
    files = sorted((shared_data / "kinect" / "UTKinect").glob("joints_*.txt"))
    assert len(files) >= 5
    for f in files:
        ids = [int(line.split()[0]) for line in f.read_text().splitlines() if line.strip()]
        unique = sorted(set(ids))
        out = tmp_path / (f.stem + ".mcap")
        summary = import_file("utkinect", f, out)
        P, stamps, _ = read_bag_skeletons(out)
        assert len(P) == len(unique) and int(summary["duplicates"]) == len(ids) - len(unique), f.name
        np.testing.assert_allclose(stamps, (np.array(unique) - unique[0]) / 30.0, atol=1e-9)
        assert np.all(np.diff(stamps) > 0)
        check_canonical_layout(P.astype(float), f.name, upright_fraction=0.6)


def test_utkinect_throw_is_done_with_the_right_hand(shared_data):
    """Handedness check on a known action: in every take the throwing hand is labelled R."""
    labels = (shared_data / "kinect" / "UTKinect" / "actionLabel.txt").read_text().split("\n")
    for f in sorted((shared_data / "kinect" / "UTKinect").glob("joints_*.txt")):
        take_name = f.stem.replace("joints_", "")
        i = labels.index(take_name)
        throw = next(line for line in labels[i + 1:i + 11] if line.startswith("throw"))
        lo, hi = map(int, throw.split()[1:3])
        take = read_utkinect(f)
        sel = (take.frame_ids >= lo) & (take.frame_ids <= hi)
        P = take.positions[sel]
        travel = lambda j: np.linalg.norm(np.diff(P[:, j], axis=0), axis=1).sum()
        assert travel(J["R_HAND"]) > travel(J["L_HAND"]), take_name


def test_utkinect_duplicates_and_out_of_order_ids(tmp_path):
    rows = {7: 0.7, 3: 0.3, 5: 0.5}
    lines = []
    for fid, v in [(5, 0.5), (3, 0.3), (3, 9.9), (7, 0.7)]:   # 3 twice (keep the first), 5 before 3
        lines.append(" ".join([str(fid)] + [f"{v:.3f}"] * 60))
    f = tmp_path / "joints.txt"
    f.write_text("\n".join(lines) + "\n")
    take = read_utkinect(f)
    assert take.frame_ids.tolist() == [3, 5, 7] and take.duplicates == 1 and take.reordered
    np.testing.assert_allclose(take.stamps, [0.0, 2 / 30, 4 / 30])
    np.testing.assert_allclose(take.positions[:, J["HEAD"], 0], [rows[3], rows[5], rows[7]], atol=1e-6)


# ------------------------------------------------------------------ MSR Action3D

def test_msr3d_every_file(shared_data, tmp_path):
    files = sorted((shared_data / "kinect" / "MSRAction3D").glob("a*_skeleton3D.txt"))
    assert len(files) >= 30
    skipped_total = 0
    for f in files:
        values = np.array([[float(v) for v in line.split()] for line in f.read_text().splitlines() if line.strip()])
        frames = values.reshape(-1, 20, 4)
        zero = np.all(frames[:, :, :3] == 0, axis=(1, 2))
        out = tmp_path / (f.stem + ".mcap")
        summary = import_file("msr3d", f, out)
        P, stamps, ms = read_bag_skeletons(out)
        assert len(P) == int((~zero).sum()) and summary["source_frames"] == str(len(frames)), f.name
        np.testing.assert_allclose(stamps, np.flatnonzero(~zero) / 15.0 - np.flatnonzero(~zero)[0] / 15.0, atol=1e-9)
        skipped_total += int(zero.sum())
        # HEAD is the 20th line of a frame, its 4th value the confidence
        first = frames[~zero][0]
        np.testing.assert_allclose(P[0, J["HEAD"]], first[19, :3], atol=1e-6)
        assert ms[0].confidence[J["HEAD"]] == pytest.approx(first[19, 3])
        check_canonical_layout(P.astype(float), f.name, upright_fraction=0.5)
    assert skipped_total > 0   # the dataset has all-zero frames (a13_s06_e01)


def test_msr3d_one_armed_actions_use_the_right_arm(shared_data):
    """MSR's subjects used their right arm for one-armed actions: the R_HAND is the one that moves."""
    files = sorted((shared_data / "kinect" / "MSRAction3D").glob("a0[1-9]_*_skeleton3D.txt"))
    assert files
    for f in files:
        P = read_msr3d(f).positions
        assert np.ptp(P[:, J["R_HAND"], 1]) > 2 * np.ptp(P[:, J["L_HAND"], 1]), f.name


def test_sdk20_to_nite15_mapping_on_a_constructed_pose():
    names = SDK20_JOINTS
    P = np.zeros((1, 20, 3))
    for i in range(20):
        P[0, i] = [i, 10 * i, 100 * i]
    conf = np.linspace(0.05, 1.0, 20)[None]
    out, c = sdk20_to_nite15(P, conf)
    src = {"HEAD": "HEAD", "NECK": "SHOULDER_CENTER", "L_SHOULDER": "SHOULDER_L", "R_SHOULDER": "SHOULDER_R",
           "L_ELBOW": "ELBOW_L", "R_ELBOW": "ELBOW_R", "L_HAND": "HAND_L", "R_HAND": "HAND_R",
           "L_HIP": "HIP_L", "R_HIP": "HIP_R", "L_KNEE": "KNEE_L", "R_KNEE": "KNEE_R",
           "L_FOOT": "ANKLE_L", "R_FOOT": "ANKLE_R"}
    for nite, sdk in src.items():
        np.testing.assert_array_equal(out[0, J[nite]], P[0, names.index(sdk)])
        assert c[0, J[nite]] == conf[0, names.index(sdk)]
    sc, hl, hr = (names.index(n) for n in ("SHOULDER_CENTER", "HIP_L", "HIP_R"))
    np.testing.assert_allclose(out[0, J["TORSO"]], [(2 * sc + hl + hr) / 4 * k for k in (1, 10, 100)])
    assert c[0, J["TORSO"]] == min(conf[0, sc], conf[0, hl], conf[0, hr])
    wrist, _ = sdk20_to_nite15(P, hand="wrist", foot="foot")
    np.testing.assert_array_equal(wrist[0, J["L_HAND"]], P[0, names.index("WRIST_L")])
    np.testing.assert_array_equal(wrist[0, J["R_FOOT"]], P[0, names.index("FOOT_R")])


def test_nite_torso_is_the_neck_hip_midpoint_in_real_nite_data(shared_data):
    """The reason TORSO is built as it is from 20-joint sets (joint_mapping's docstring)."""
    P = read_cad60(cad60_files(shared_data)[0]).positions.astype(float)
    mid = 0.5 * P[:, J["NECK"]] + 0.25 * (P[:, J["L_HIP"]] + P[:, J["R_HIP"]])
    assert np.median(np.linalg.norm(P[:, J["TORSO"]] - mid, axis=1)) < 0.005


# ------------------------------------------------------------------ BVH

def bvh_frames_declared(path) -> int:
    for line in path.read_text().splitlines():
        if line.strip().startswith("Frames:"):
            return int(line.split(":")[1])
    raise AssertionError("no Frames: line")


@pytest.mark.parametrize("name,reference", [("08_09", 1), ("09_01", 1), ("131_01", 0), ("131_02", 0), ("131_03", 0)])
def test_bvh_import_cmu(shared_data, tmp_path, name, reference):
    src = shared_data / "mocap" / "cmu" / f"{name}.bvh"
    out = tmp_path / "b.mcap"
    meta = import_file("bvh", src, out, seed=3, wrong_frame_rate=0.05)
    performance = bvh_frames_declared(src) - reference   # 08_09 / 09_01 start with a T-pose reference
    expected = math.ceil(performance / 4)                # 120 fps -> 30 Hz keeps every 4th frame
    truth, t_stamps, _ = read_bag_skeletons(out, "/skeleton/truth")
    seen, s_stamps, _ = read_bag_skeletons(out, "/skeleton")
    labels = [m.decode() for m in BagReader(out).messages(["/skeleton/label"])]
    assert len(truth) == len(seen) == len(labels) == expected
    assert meta["reference_frames_skipped"] == str(reference)
    np.testing.assert_array_equal(t_stamps, s_stamps)
    np.testing.assert_array_equal([m.stamp for m in labels], s_stamps)
    np.testing.assert_allclose(np.diff(s_stamps), 4 / 120, rtol=1e-3)
    check_canonical_layout(truth.astype(float), name, upright_fraction=0.95)
    err = np.linalg.norm(seen - truth, axis=2)   # (T, 15)
    ok = np.array([m.kind == "ok" for m in labels])
    # ok frames: jitter and bone wobble only (the wobble adds up down the limbs)
    assert np.median(err[ok]) < 0.05 and np.percentile(err[ok], 99) < 0.25
    wrong = [(m, e) for m, e in zip(labels, err) if m.kind != "ok"]
    assert wrong and all(len(m.joints) > 0 for m, _ in wrong)
    # a labelled frame is visibly wrong on its joints (a swap of joints that happen to be close is not)
    assert np.mean([e[m.joints].max() > 0.08 for m, e in wrong]) >= 0.75


def bvh_frame_time_declared(path) -> float:
    for line in path.read_text().splitlines():
        if line.strip().startswith("Frame Time:"):
            return float(line.split(":")[1])
    raise AssertionError("no Frame Time: line")


#: the CC rig's limbs (m), wider apart than PLAUSIBLE's: (min, max) of every frame's length
CC_LIMBS = {("L_SHOULDER", "L_ELBOW"): (0.2, 0.4), ("R_SHOULDER", "R_ELBOW"): (0.2, 0.4),
            ("L_ELBOW", "L_HAND"): (0.2, 0.35), ("R_ELBOW", "R_HAND"): (0.2, 0.35),
            ("L_HIP", "L_KNEE"): (0.3, 0.55), ("R_HIP", "R_KNEE"): (0.3, 0.55),
            ("L_KNEE", "L_FOOT"): (0.3, 0.55), ("R_KNEE", "R_FOOT"): (0.3, 0.55),
            ("NECK", "HEAD"): (0.12, 0.28), ("TORSO", "NECK"): (0.15, 0.32)}


@pytest.mark.parametrize("name", ["002_01", "002_03", "005_03", "006_14"])
def test_bvh_import_ccrig_clips(shared_data, tmp_path, name):
    """CMU motion retargeted to the 100-joint CC game rig (centimetres, 60 fps): metres, 30 Hz,
    a performer of the right size facing the sensor, left and right not swapped."""
    src = shared_data / "mocap" / "cmu_ccrig" / f"{name}.bvh"
    out = tmp_path / "c.mcap"
    meta = import_file("bvh", src, out, seed=1)
    frame_time = bvh_frame_time_declared(src)
    assert frame_time == pytest.approx(1 / 60, rel=1e-3)
    step = 2                                                 # 60 fps -> 30 Hz keeps every 2nd frame
    expected = math.ceil(bvh_frames_declared(src) / step)    # these clips have no T-pose reference frame
    truth, t_stamps, _ = read_bag_skeletons(out, "/skeleton/truth")
    seen, s_stamps, _ = read_bag_skeletons(out, "/skeleton")
    labels = list(BagReader(out).messages(["/skeleton/label"]))
    assert len(truth) == len(seen) == len(labels) == expected
    assert meta["downsample_step"] == "2" and meta["reference_frames_skipped"] == "0"
    np.testing.assert_allclose(np.diff(t_stamps), step * frame_time, rtol=1e-6)
    np.testing.assert_array_equal(t_stamps, s_stamps)
    assert np.isfinite(truth).all() and np.isfinite(seen).all()
    P = truth.astype(float)
    for (a, b), (lo, hi) in CC_LIMBS.items():
        length = np.linalg.norm(P[:, J[a]] - P[:, J[b]], axis=1)
        assert lo <= length.min() and length.max() <= hi, f"{name}: {a}-{b} {length.min():.3f}-{length.max():.3f} m"
    hip_centre = 0.5 * (P[:, J["L_HIP"]] + P[:, J["R_HIP"]])
    assert 0.85 < np.median(hip_centre[:, 1] - P[:, [J["L_FOOT"], J["R_FOOT"]], 1].min(axis=1)) < 1.1
    across = P[:, J["R_SHOULDER"]] - P[:, J["L_SHOULDER"]]
    towards = np.cross([0.0, 1.0, 0.0], across)
    towards /= np.linalg.norm(towards, axis=1, keepdims=True)
    # facing the sensor at the start (the placement turns the first frame to face it), and x(R) > x(L)
    first = slice(0, 5)    # 1/6 s
    assert np.all(towards[first, 2] < -0.8) and np.all(across[first, 0] > 0), name
    if name == "005_03":   # the dancer turns her back to the sensor: 165 degrees over the clip
        heading = np.degrees(np.arctan2(towards[:, 0], -towards[:, 2]))
        assert np.ptp(np.unwrap(heading, period=360)) > 120
        check_canonical_layout(P[first], name)
        return
    check_canonical_layout(P, name, upright_fraction=0.95)
    if name in ("002_01", "002_03"):
        # walking and running forward, towards the sensor: with L/R swapped the performer would
        # face the way they came from, and the turn to face the sensor would make them walk away
        travel = hip_centre[-1] - hip_centre[0]
        assert travel[2] < -3.0 and np.dot(travel, towards.mean(axis=0)) > 0.9 * np.linalg.norm(travel)


# ------------------------------------------------------------------ bad input

def test_wrong_format_and_empty_files_are_one_line_errors(shared_data, tmp_path, capsys):
    from nodes.cli import main
    ut = sorted((shared_data / "kinect" / "UTKinect").glob("joints_*.txt"))[0]
    cad = cad60_files(shared_data)[0]
    empty = tmp_path / "empty.txt"
    empty.write_text("")
    binary = tmp_path / "binary.bvh"
    binary.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)))
    cases = [("cad60", ut, "line 1"), ("utkinect", cad, "line 1"), ("msr3d", cad, "line 1"),
             ("cad60", empty, "line 1"), ("bvh", cad, "line"), ("bvh", empty, ""), ("bvh", binary, "line 1"),
             ("msr3d", binary, "line 1")]
    for fmt, path, where in cases:   # the CLI's own entry point, in this process
        code = main(["bag", "import", fmt, str(path), "-o", str(tmp_path / "x.mcap")])
        err = capsys.readouterr().err
        assert code == 2, (fmt, path, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, err
        assert str(path) in lines[0] and where in lines[0], lines[0]
    # and once as a real process, as a user runs it
    r = subprocess.run([sys.executable, "-m", "nodes.cli", "bag", "import", "cad60", str(ut), "-o",
                        str(tmp_path / "x.mcap")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_truncated_msr_file_names_the_line(tmp_path, shared_data):
    src = sorted((shared_data / "kinect" / "MSRAction3D").glob("a01*_skeleton3D.txt"))[0]
    lines = src.read_text().splitlines()
    cut = tmp_path / "cut.txt"
    cut.write_text("\n".join(lines[:47]) + "\n")
    with pytest.raises(UserError, match=r"line 47: 47 joint lines"):
        read_msr3d(cut)
    bad = tmp_path / "bad.txt"
    bad.write_text("\n".join(lines[:3] + ["0.1 0.2 nan? 1"] + lines[4:20]) + "\n")
    with pytest.raises(UserError, match=r"line 4: 'nan\?' is not a number"):
        read_msr3d(bad)


def test_skeleton_messages_are_canonical(tmp_path, shared_data):
    out = tmp_path / "m.mcap"
    import_file("msr3d", sorted((shared_data / "kinect" / "MSRAction3D").glob("a01*_skeleton3D.txt"))[0], out)
    m = next(iter(BagReader(out).messages())).decode()
    assert isinstance(m, msg.Skeleton) and m.joint_set == "nite15" and m.positions.shape == (15, 3)
