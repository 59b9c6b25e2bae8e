"""The tracker's algorithms on synthetic and simulated depth (no processes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from messages.joint_sets import J
from nodes.tracker.body_model import scaled_template
from nodes.tracker.segmentation import Intrinsics, back_project, fit_floor, person_segment, strided
from nodes.tracker.skeleton_tracker import SkeletonTracker

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
K = Intrinsics(286.0, 286.0, 160.0, 120.0)


def _scene(boxes, floor_y=-1.0, wall_z=5.0, h=240, w=320):
    """Depth (mm) of a floor y = floor_y, a wall at wall_z and axis-aligned boxes (x0,x1,y0,y1,z)."""
    v, u = np.mgrid[0:h, 0:w].astype(float)
    dx, dy = -(u - K.cx) / K.fx, -(v - K.cy) / K.fy
    z = np.full((h, w), wall_z)
    with np.errstate(divide="ignore"):
        z = np.minimum(z, np.where(dy < -1e-6, floor_y / dy, np.inf))
    for x0, x1, y0, y1, bz in boxes:
        inside = (dx * bz >= x0) & (dx * bz <= x1) & (dy * bz >= y0) & (dy * bz <= y1) & (bz < z)
        z[inside] = bz
    return (z * 1000).astype(np.uint16)


def test_floor_ransac_finds_the_floor_plane_and_ignores_the_wall():
    depth = _scene([(-0.2, 0.2, -1.0, 0.7, 2.5)])
    z, k = strided(depth, K, 2)
    low = np.zeros(z.shape, bool)
    low[z.shape[0] // 2:] = True
    floor = fit_floor(back_project(z, k, low & (z > 0)), np.random.default_rng(0))
    assert floor is not None
    assert floor.normal @ [0, 1, 0] > 0.999
    assert floor.offset == pytest.approx(1.0, abs=0.01)


def test_segmentation_keeps_the_nearest_person_sized_blob():
    # a person-sized box at 2.5 m, a second one behind at 3.5 m, a small box (a chair) in front
    depth = _scene([(-0.2, 0.2, -1.0, 0.75, 2.5), (0.3, 0.7, -1.0, 0.7, 3.5), (-0.9, -0.6, -1.0, -0.5, 1.8)])
    z, k = strided(depth, K, 2)
    low = np.zeros(z.shape, bool)
    low[z.shape[0] // 2:] = True
    floor = fit_floor(back_project(z, k, low & (z > 0)), np.random.default_rng(0))
    seg = person_segment(z, k, 2, floor)
    assert seg is not None
    assert np.median(seg.points[:, 2]) == pytest.approx(2.5, abs=0.01)
    assert seg.points[:, 0].min() > -0.25 and seg.points[:, 0].max() < 0.25
    assert seg.height == pytest.approx(1.75, abs=0.05)


def test_no_person_in_an_empty_room():
    tracker = SkeletonTracker()
    for _ in range(3):
        out = tracker.step(_scene([]), K.fx, K.fy, K.cx, K.cy)
    assert out.state == "no_person" and out.joints is None
    assert out.floor is not None and out.floor.offset == pytest.approx(1.0, abs=0.02)


def test_body_model_is_scaled_to_the_height():
    small, tall = scaled_template(1.5), scaled_template(1.9)
    assert small.rest[J["HEAD"], 1] / tall.rest[J["HEAD"], 1] == pytest.approx(1.5 / 1.9)
    assert np.all(small.pair_len < tall.pair_len)


@pytest.fixture(scope="module")
def sim_frames():
    clip = DATA / "mocap" / "cmu_ccrig" / "002_09.bvh"
    if not clip.exists():
        pytest.skip("../shared/data is absent")
    from nodes.depth_sim import simulate_clip
    frames = []
    for i, f in enumerate(simulate_clip(clip, "rigs/riggedfigure/rig.yaml", seed=11)):
        if i >= 20:
            break
        frames.append(f)
    return frames


def test_tracks_a_rendered_body_from_the_first_frames(sim_frames):
    """Automatic initialisation on a simulated Kinect frame; the trunk lands on the body."""
    tracker = SkeletonTracker()
    errs = []
    for f in sim_frames:
        out = tracker.step(f.depth, 286.0, 286.0, 160.0, 120.0)
        if out.joints is not None:
            errs.append(np.linalg.norm(out.joints - f.truth, axis=1))
    assert len(errs) >= 15, "tracking in most frames"
    errs = np.array(errs)
    trunk = [J["NECK"], J["TORSO"], J["L_HIP"], J["R_HIP"], J["L_SHOULDER"], J["R_SHOULDER"]]
    assert np.median(errs[:, trunk]) < 0.20
    assert out.confidence.shape == (15,) and set(np.unique(out.confidence)) <= {0.5, 1.0}


def test_recovers_after_the_person_leaves_and_returns(sim_frames):
    tracker = SkeletonTracker()
    for f in sim_frames[:5]:
        tracker.step(f.depth, 286.0, 286.0, 160.0, 120.0)
    assert tracker.state == "tracking"
    empty = _scene([], floor_y=-1.0)
    for _ in range(5):
        out = tracker.step(empty, 286.0, 286.0, 160.0, 120.0)
    assert out.state == "no_person" and tracker.X is None   # lost: the next person is a new start
    states = [tracker.step(f.depth, 286.0, 286.0, 160.0, 120.0).state for f in sim_frames[5:20]]
    assert "tracking" in states[:10]   # re-initialised within a third of a second at 30 Hz


def test_other_intrinsics_restart_the_tracker(sim_frames):
    tracker = SkeletonTracker()
    for f in sim_frames[:4]:
        tracker.step(f.depth, 286.0, 286.0, 160.0, 120.0)
    assert tracker.X is not None
    tracker.step(sim_frames[4].depth, 400.0, 400.0, 160.0, 120.0)   # another camera
    assert tracker.frame == 1
