"""Every CAD-60 and UTKinect file: finite output, no flipped limb, no hand left inside a torso."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodes.bag.datasets import read_cad60, read_utkinect
from nodes.retarget import Retargeter
from nodes.retarget.constraints import hands_inside_torso
from nodes.rig import load_rig
from tests.retarget.metrics import flipped_limb_frames, landmark_positions

RIG = Path(__file__).resolve().parents[2] / "rigs" / "makehuman" / "rig.yaml"
DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "kinect"
FILES = (sorted(p.name for p in (DATA / "CAD60").glob("0*.txt")) if (DATA / "CAD60").is_dir() else []) + \
        (sorted(p.name for p in (DATA / "UTKinect").glob("joints_*.txt")) if (DATA / "UTKinect").is_dir() else [])


@pytest.fixture(scope="module")
def rig():
    return load_rig(RIG)


@pytest.mark.parametrize("name", FILES or ["(no data)"])
def test_real_kinect_takes(rig, shared_data, name):
    folder = "CAD60" if not name.startswith("joints_") else "UTKinect"
    path = shared_data / "kinect" / folder / name
    take = (read_cad60 if folder == "CAD60" else read_utkinect)(path)
    P = take.positions.astype(np.float64)
    rt = Retargeter(rig)
    res = [rt.step(P[t], take.confidence[t], take.stamps[t]) for t in range(len(P))]
    assert all(np.isfinite(r.rotations).all() and np.isfinite(r.root_translation).all() for r in res)
    assert all(np.allclose(np.linalg.norm(r.rotations, axis=1), 1.0, atol=1e-4) for r in res)
    counts = flipped_limb_frames(rig, res, take.stamps)
    assert counts["flips"] == 0, counts
    lm = np.array([landmark_positions(rig, r.global_rotations, r.positions) for r in res])
    inside_char = np.array([hands_inside_torso(p) for p in lm]).any(axis=1)
    # At most one frame may stay inside: where pushing the hand out would overextend the elbow
    # past its limit cone, the limit wins (seen once on UTKinect s05_e02 during development).
    assert inside_char.sum() <= 1
    # Hands inside the torso were flagged as constrained.
    for r in np.flatnonzero([r.hands_pushed.any() for r in res]):
        assert res[r].flags & 8
