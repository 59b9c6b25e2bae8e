"""Rig files: the shipped rigs load and agree with their sources; every kind of bad file gives
one line naming the file and the field."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

import messages as msg
from nodes.rig import REQUIRED_DRIVES, load_rig
from nodes.errors import UserError

REPO = Path(__file__).resolve().parents[2]
MAKEHUMAN = REPO / "rigs" / "makehuman" / "rig.yaml"
SHIPPED = sorted((REPO / "rigs").glob("*/rig.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.parent.name)
def test_shipped_rigs_load_and_are_sensible(path):
    rig = load_rig(path)
    J = rig.n_joints
    assert rig.parents.shape == (J,) and (rig.parents < np.arange(J)).all()
    assert (rig.parents == -1).sum() == 1
    assert rig.rest_positions.shape == (J, 3) and rig.inverse_bind.shape == (J, 4, 4)
    np.testing.assert_allclose(rig.inverse_bind[:, :3, 3], -rig.rest_positions)
    # An adult-sized humanoid, upright along its up axis, its left side along up × forward.
    height = np.ptp(rig.rest_positions @ rig.up)
    assert 1.0 < height < 2.2
    lm = {k: v.position for k, v in rig.landmarks.items()}
    assert (lm["HEAD"] - lm["L_FOOT"]) @ rig.up > 1.0
    assert (lm["L_SHOULDER"] - lm["R_SHOULDER"]) @ rig.left > 0.15
    assert (lm["L_HIP"] - lm["R_HIP"]) @ rig.left > 0.1
    assert 0.45 < rig.leg_length() < 1.1      # RiggedFigure is 1.45 m tall
    if rig.mesh_path is not None:
        assert rig.mesh_path.is_file()
    m = rig.to_message()
    topic, decoded = msg.decode(msg.encode("/rig", m, seq=1, pub_time=0.0), msg.Rig)
    assert topic == "/rig" and decoded.joint_names == list(rig.joint_names)
    np.testing.assert_array_equal(decoded.parents, rig.parents)
    np.testing.assert_allclose(decoded.rest_positions, rig.rest_positions, atol=1e-6)


def test_makehuman_rig_matches_the_mhskel_it_was_built_from(shared_data):
    """Coarse joints sit where MakeHuman's own joints are (mean of their vertices), in metres."""
    src = shared_data / "meshes" / "makehuman"
    skel = json.loads((src / "default.mhskel").read_text())
    verts = []
    for line in (src / "base.obj").open():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
    verts = np.array(verts)
    rig = load_rig(MAKEHUMAN)
    for coarse, bone in [("lowerarm.L", "lowerarm01.L"), ("head", "head"), ("upperleg.R", "upperleg01.R"),
                         ("chest", "spine02"), ("foot.L", "foot.L")]:
        expected = verts[skel["joints"][skel["bones"][bone]["head"]]].mean(axis=0) * 0.1
        np.testing.assert_allclose(rig.rest_positions[rig.index(coarse)], expected, atol=1e-5)
    # Every one of the 163 artist bones follows exactly one coarse joint.
    members = [b for bones in rig.artist_bones.values() for b in bones]
    assert sorted(members) == sorted(skel["bones"]) and len(members) == 163
    assert rig.artist_weights is not None and rig.artist_weights.is_file()
    # The body mesh: the 13,380 body vertices in MakeHuman's order, in metres.
    body = [ln for ln in rig.mesh_path.open() if ln.startswith("v ")]
    assert len(body) == 13380
    np.testing.assert_allclose([float(x) for x in body[100].split()[1:]], verts[100] * 0.1, atol=1e-6)


def _doc() -> dict:
    return yaml.safe_load(MAKEHUMAN.read_text())


def _write(tmp_path, doc, name="rig.yaml") -> Path:
    doc.pop("mesh", None)
    doc.pop("artist_weights", None)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _joint(doc, name):
    return next(j for j in doc["joints"] if j["name"] == name)


def _unknown_parent(d):
    _joint(d, "hand.L")["parent"] = "forearm.L"


def _cycle(d):
    _joint(d, "hips")["parent"] = "spine"
    _joint(d, "spine")["parent"] = "chest"


def _unmapped(d):
    del d["drive"]["lowerleg.R"]


def _zero_length(d):
    _joint(d, "hand.R")["tail"] = list(_joint(d, "hand.R")["head"])


def _zero_length_drive(d):
    d["landmarks"]["L_ELBOW"] = "upperarm.L"


def _two_roots(d):
    _joint(d, "head")["parent"] = None


def _bad_head(d):
    _joint(d, "neck")["head"] = [0, "x", 1]


def _duplicate(d):
    _joint(d, "foot.R")["name"] = "foot.L"


def _unknown_sensor_joint(d):
    d["drive"]["neck"] = ["NECK", "NOSE"]


def _bad_units(d):
    d["units"] = "furlong"


def _missing_landmark(d):
    del d["landmarks"]["R_KNEE"]


def _misplaced_landmark(d):
    d["landmarks"]["L_HAND"] = "foot.L"


def _bad_axis(d):
    d["forward"] = "+y"


CASES = [
    (_unknown_parent, r"joints\[\d+\]\.parent.*unknown joint 'forearm.L'"),
    (_cycle, r"field 'joints'.*cycle"),
    (_unmapped, r"field 'drive'.*R_KNEE->R_FOOT drives no rig joint"),
    (_zero_length, r"zero-length bone 'hand.R'"),
    (_zero_length_drive, r"landmarks.L_ELBOW|zero-length"),
    (_two_roots, r"exactly one root"),
    (_bad_head, r"joints\[\d+\]\.head.*3 finite numbers"),
    (_duplicate, r"duplicate joint name 'foot.L'"),
    (_unknown_sensor_joint, r"drive.neck.*sensor joints"),
    (_bad_units, r"field 'units'.*furlong"),
    (_missing_landmark, r"landmarks.*R_KNEE.*no landmark"),
    (_misplaced_landmark, r"landmarks.L_HAND.*lowerarm.L"),
    (_bad_axis, r"field 'forward'.*perpendicular"),
]


@pytest.mark.parametrize("mutate, pattern", CASES, ids=[c[0].__name__.strip("_") for c in CASES])
def test_bad_rig_files_give_one_line_naming_file_and_field(tmp_path, mutate, pattern):
    doc = _doc()
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(UserError) as err:
        load_rig(path)
    text = str(err.value)
    assert text.startswith(str(path) + ":") and "\n" not in text
    assert re.search(pattern, text), text


def test_unmodified_copy_loads(tmp_path):
    """The mutations above are the only thing wrong with their files."""
    rig = load_rig(_write(tmp_path, _doc()))
    assert rig.n_joints == 19 and set(rig.drive.values()) >= set(REQUIRED_DRIVES)


@pytest.mark.parametrize("text, pattern", [
    ("joints: [unclosed", r"invalid YAML"),
    ("- just\n- a list\n", r"expected a mapping"),
    ("name: x\n", r"field 'joints'"),
])
def test_unreadable_rig_files(tmp_path, text, pattern):
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    with pytest.raises(UserError, match=pattern):
        load_rig(path)
    with pytest.raises(UserError, match="cannot read rig file"):
        load_rig(tmp_path / "missing.yaml")


def test_units_and_order_independence(tmp_path):
    """Joints may be listed in any order and in centimetres; the loader returns metres, parents first."""
    doc = _doc()
    for j in doc["joints"]:
        j["head"] = [100 * v for v in j["head"]]
        j["tail"] = [100 * v for v in j["tail"]]
    doc["landmarks"]["NECK"]["position"] = [100 * v for v in doc["landmarks"]["NECK"]["position"]]
    doc["units"] = "cm"
    doc["joints"].reverse()
    rig = load_rig(_write(tmp_path, doc))
    ref = load_rig(MAKEHUMAN)
    assert (rig.parents < np.arange(rig.n_joints)).all()
    for name in ref.joint_names:
        np.testing.assert_allclose(rig.rest_positions[rig.index(name)], ref.rest_positions[ref.index(name)], atol=1e-9)
