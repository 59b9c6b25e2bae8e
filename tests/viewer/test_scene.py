"""Both headless renderers — the software rasteriser and Open3D's Filament — draw a picture that
agrees with the geometry and with the camera matrices they report."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from nodes.viewer.scene import CharacterScene, RasterScene, bone_segments
from tests.viewer.helpers import character_mask, dilate, project

W, H = 320, 240


@pytest.fixture(scope="module")
def body(repo_root):
    mesh = trimesh.load(repo_root / "rigs" / "makehuman" / "body.obj", process=False)
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32)


@pytest.fixture(scope="module")
def raster_scene(body):
    s = RasterScene(W, H)
    s.set_topology(body[1], body[0])
    return s


@pytest.fixture(scope="module")
def filament_scene(body):
    # one per process: Open3D's Filament engine does not survive a second OffscreenRenderer
    s = CharacterScene(W, H)
    s.set_topology(body[1], body[0])
    return s


@pytest.fixture(params=["raster", "filament"])
def scene(request):
    return request.getfixturevalue(f"{request.param}_scene")


def test_character_fills_the_frame_and_matches_its_projection(scene, body):
    vertices, _ = body
    scene.set_vertices(vertices)
    image, view, projection = scene.render()
    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    mask = character_mask(image)
    # a 1.7 m body (about 0.3 m wide on average) seen from 3.9 m with a 40° vertical field of
    # view: 60 % of the height × 6 % of the width ≈ 3-4 % of the frame
    assert 0.02 < mask.mean() < 0.08, mask.mean()
    px = project(vertices, view, projection, W, H)
    assert ((px[:, 0] > 0) & (px[:, 0] < W) & (px[:, 1] > 0) & (px[:, 1] < H)).all()
    ys, xs = np.nonzero(mask)
    # the silhouette spans what the projected vertices span, to within a few pixels
    assert abs(ys.min() - px[:, 1].min()) < 4 and abs(ys.max() - px[:, 1].max()) < 4
    assert abs(xs.min() - px[:, 0].min()) < 4 and abs(xs.max() - px[:, 0].max()) < 4
    # nearly every projected vertex lands on (or next to) a character pixel
    inside = dilate(mask, 2)[np.clip(px[:, 1].astype(int), 0, H - 1), np.clip(px[:, 0].astype(int), 0, W - 1)]
    assert inside.mean() > 0.97


def test_moving_the_vertices_moves_the_silhouette(scene, body):
    vertices, _ = body
    scene.set_vertices(vertices)
    first, view, projection = scene.render()
    # raise the left arm: only the pixels around it may change
    moved = vertices.copy()
    arm = vertices[:, 0] > 0.2  # the character's left hand and forearm (+x is its left)
    moved[arm, 1] += 0.25
    for _ in range(12):  # let the follow camera settle (it glides after the centre)
        scene.set_vertices(moved)
        second, view2, projection2 = scene.render()
    m1, m2 = character_mask(first), character_mask(second)
    changed = m1 ^ m2
    assert changed.sum() > 150
    ys, xs = np.nonzero(changed)
    arm_px = project(np.r_[vertices[arm], moved[arm]], view2, projection2, W, H)
    # the change lies where the arm was and is, not elsewhere on the body
    near_arm = (xs > arm_px[:, 0].min() - 6) & (xs < arm_px[:, 0].max() + 6)
    assert near_arm.mean() > 0.9, near_arm.mean()


def test_stick_figures_stand_beside_the_character(scene, body):
    vertices, _ = body
    scene.set_vertices(vertices)
    parents = np.array([-1, 0, 1])
    joints = np.array([[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.7, 0.0]])
    scene.set_rig_skeleton(joints, parents)
    image, view, projection = scene.render()
    scene.set_rig_skeleton(None, None)
    blue = (image[..., 2].astype(int) - image[..., 0] > 80)
    ys, xs = np.nonzero(blue)
    assert len(xs) > 20
    mask = character_mask(image)
    # drawn to the character's right, i.e. the viewer's left (the camera faces the character)
    assert xs.max() < np.nonzero(mask)[1].min()
    assert bone_segments(parents).tolist() == [[1, 0], [2, 1]]


def test_both_renderers_draw_the_same_silhouette(body, raster_scene, filament_scene):
    """The rasteriser stands in for Filament: the same character pixels, to within its outline."""
    vertices, faces = body
    masks = []
    for s in (raster_scene, filament_scene):
        s.set_topology(faces, vertices)
        s.set_vertices(vertices)
        masks.append(character_mask(s.render()[0]))
    raster, filament = masks
    assert abs(int(raster.sum()) - int(filament.sum())) < 0.05 * filament.sum()
    # every pixel of one is on (or next to) a pixel of the other
    assert (raster & ~dilate(filament, 1)).sum() < 0.01 * filament.sum()
    assert (filament & ~dilate(raster, 1)).sum() < 0.01 * filament.sum()


def test_rasteriser_hides_what_is_behind_and_draws_the_floor_grid(body):
    vertices, faces = body
    s = RasterScene(W, H)
    s.set_topology(faces, vertices)
    s.set_vertices(vertices)
    image, view, projection = s.render()
    # the floor's grid lines are lighter than the floor between them, below the horizon only
    grey = image[..., 0].astype(int)
    bottom = grey[-20:]
    assert set(np.unique(bottom)) >= {int(round(0.38 * 255)), int(round(0.55 * 255))}
    assert (image[0] == np.round(np.array([0.15, 0.17, 0.21]) * 255)).all()  # the sky is background
    # a stick figure behind the body is hidden by it where they overlap, visible beside it
    centre = vertices.mean(0)
    behind = np.array([[centre[0] - 0.6, centre[1], centre[2] - 0.5], [centre[0] + 0.6, centre[1], centre[2] - 0.5]])
    s.set_lines("test", behind, np.array([[0, 1]]), (0.0, 0.0, 1.0))
    image, _, _ = s.render()
    blue = (image[..., 2] > 200) & (image[..., 0] < 50)
    body_px = character_mask(image)
    assert blue.sum() > 30 and not (blue & body_px).any()
    px = project(behind, view, projection, W, H)
    row = int(round(px[:, 1].mean()))
    cols = np.nonzero(body_px[row])[0]
    runs = np.split(cols, np.flatnonzero(np.diff(cols) > 1) + 1)
    torso = max(runs, key=len)  # the widest piece of the body on that row
    assert len(torso) > 10 and not blue[row - 1:row + 2, torso[0] + 2:torso[-1] - 1].any()
    band = blue[row - 1:row + 2].any(axis=0)
    assert band[:cols.min()].any() and band[cols.max() + 1:].any()  # seen on both sides
