"""render_ideal / render_frame against geometry computed independently here: a wall, the floor,
a sphere, the MakeHuman body ray-cast by Open3D; the IR shadow's side and width; seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from nodes.depth_sim import body_parts
from nodes.depth_sim.camera import KinectV1
from nodes.depth_sim.render import Artifacts, Room, render_frame, render_ideal

NO_BODY = (np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros(0, np.uint8))
ONLY_SHADOW = Artifacts(jitter=False, shadow=True, window_native_px=0.0, edge_dropout=0.0, incidence_start_deg=90.0, incidence_end_deg=91.0,
                        hole_fraction=0.0, noise=False)


def test_wall_at_known_distance():
    cam = KinectV1.create("320x240", pitch_deg=0.0)
    ideal = render_ideal(*NO_BODY, cam, Room(floor=False, wall=3.0))
    assert np.allclose(ideal.depth, 3.0, atol=1e-5)          # a fronto-parallel wall: z = 3 everywhere
    assert (ideal.labels == body_parts.WALL).all()
    depth, labels = render_frame(*NO_BODY, cam, np.random.default_rng(0), room=Room(floor=False, wall=3.0),
                                 artifacts=Artifacts.none())
    step = 3000.0 ** 2 / (8 * 575.8 * 75.0)                   # one disparity level at 3 m: 26 mm
    assert np.abs(depth.astype(float) - 3000).max() <= step / 2 + 1


def test_floor_seen_from_a_pitched_tripod():
    h, pitch = 1.1, 12.0
    cam = KinectV1.create("320x240", height=h, pitch_deg=pitch)
    ideal = render_ideal(*NO_BODY, cam, Room(floor=True, wall=None))
    a = math.radians(pitch)
    for v, u in [(239, 0), (239, 319), (200, 160), (150, 40)]:
        ray = np.array([-(u - 160) / 286, -(v - 120) / 286, 1.0])           # camera frame, z = 1
        down = -(ray[1] * math.cos(a) - ray[2] * math.sin(a))               # world -y of the ray
        assert ideal.depth[v, u] == pytest.approx(h / down, rel=1e-5)
        assert ideal.labels[v, u] == body_parts.FLOOR
    # above the horizon there is nothing (no wall): no depth, label none
    assert not np.isfinite(ideal.depth[0, 160]) and ideal.labels[0, 160] == body_parts.NONE


def test_sphere_depth_and_silhouette():
    cam = KinectV1.create("320x240", pitch_deg=0.0)
    r, d = 0.3, 2.0
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    V = sphere.vertices + [0.0, cam.height, d]                       # on the optical axis
    labels = np.full(len(sphere.faces), body_parts.LABEL["head"], np.uint8)
    ideal = render_ideal(V, sphere.faces, labels, cam, Room(floor=False, wall=None))
    assert ideal.depth[120, 160] == pytest.approx(d - r, abs=1.5e-3)
    # z of the sphere's surface along a ray at pixel (u, v): nearest root of |t·ray - c|² = r²
    for u, v in [(180, 120), (160, 100), (140, 135)]:
        ray = np.array([-(u - 160) / 286, -(v - 120) / 286, 1.0])
        b, c2 = ray @ [0, 0, d], ray @ ray
        t = (b - math.sqrt(b * b - c2 * (d * d - r * r))) / c2
        assert ideal.depth[v, u] == pytest.approx(t, abs=2e-3)
    # silhouette: a disc of radius f·r/sqrt(d² − r²) pixels
    radius_px = 286 * r / math.sqrt(d * d - r * r)
    assert (ideal.labels == body_parts.LABEL["head"]).sum() == pytest.approx(math.pi * radius_px ** 2, rel=0.02)
    assert ((ideal.labels == body_parts.LABEL["head"]) == np.isfinite(ideal.depth)).all()


def test_rasterizer_matches_open3d_ray_casting_on_the_body():
    o3d = pytest.importorskip("open3d")
    from nodes.depth_sim.body import Body
    body = Body("rigs/makehuman/rig.yaml")
    cam = KinectV1.create("320x240", pitch_deg=5.0)
    posed = body.to_world(body.pose(), body.world_transform((0.0, 0.0, 2.2)))
    ideal = render_ideal(posed.vertices, body.faces, body.face_labels, cam, Room(floor=False, wall=None))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(cam.to_camera(posed.vertices).astype(np.float32)),
                        o3d.core.Tensor(body.faces.astype(np.uint32)))
    v, u = np.mgrid[0:240, 0:320]
    d = np.stack([-(u - 160) / 286.0, -(v - 120) / 286.0, np.ones_like(u, float)], -1)
    rays = np.concatenate([np.zeros_like(d), d], -1).reshape(-1, 6).astype(np.float32)
    t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().reshape(240, 320)   # = z, since d_z = 1
    hit_o3d, hit_ours = np.isfinite(t), np.isfinite(ideal.depth)
    assert hit_o3d.sum() > 3000
    iou = (hit_o3d & hit_ours).sum() / (hit_o3d | hit_ours).sum()
    assert iou > 0.99, iou
    both = hit_o3d & hit_ours
    assert np.percentile(np.abs(t[both] - ideal.depth[both]), 99) < 1e-3


def _plate(z, size=0.4, height=1.0):
    """A square plate facing the camera, centred on the optical axis (two triangles)."""
    s = size / 2
    V = np.array([[-s, height - s, z], [s, height - s, z], [s, height + s, z], [-s, height + s, z]])
    return V, np.array([[0, 1, 2], [0, 2, 3]], np.int32), np.full(2, body_parts.LABEL["torso"], np.uint8)


def test_ir_shadow_band_lies_left_of_the_silhouette_with_the_expected_width():
    cam = KinectV1.create("320x240", pitch_deg=0.0)
    z_plate, z_wall = 2.0, 3.0
    depth, labels = render_frame(*_plate(z_plate), cam, np.random.default_rng(0), room=Room(floor=False, wall=z_wall),
                                 artifacts=ONLY_SHADOW)
    row = depth[120]
    plate = np.flatnonzero(labels[120] == body_parts.LABEL["torso"])
    left, right = plate.min(), plate.max()
    assert (row[plate] > 0).all()
    # the projector sits at the sensor's right (x = -b): the shadow falls on the wall at the
    # sensor's left of the plate, i.e. left in the image, f·b·(1/z_plate - 1/z_wall) px wide
    width = 286 * 0.075 * (1 / z_plate - 1 / z_wall)
    gap = left - 1 - np.flatnonzero(row[:left] > 0).max()
    assert gap == pytest.approx(width, abs=1.0)
    assert (row[right + 1:] > 0).all()                     # nothing missing on the right side
    assert (depth[labels == body_parts.WALL] == 0).mean() < 0.01


def test_same_seed_same_frame_other_seed_other_noise():
    from nodes.depth_sim.body import Body
    body = Body("rigs/riggedfigure/rig.yaml")
    cam = KinectV1.create("320x240")
    posed = body.to_world(body.pose(), body.world_transform((0.0, 0.0, 2.5)))
    args = (posed.vertices, body.faces, body.face_labels, cam)
    a = render_frame(*args, np.random.default_rng(5), face_dropout=body.face_dropout)
    b = render_frame(*args, np.random.default_rng(5), face_dropout=body.face_dropout)
    c = render_frame(*args, np.random.default_rng(6), face_dropout=body.face_dropout)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert (a[0] != c[0]).mean() > 0.2


def test_kinect_artifacts_lose_edges_and_holes_but_keep_most_of_the_body():
    from nodes.depth_sim.body import Body
    body = Body("rigs/makehuman/rig.yaml")
    cam = KinectV1.create("320x240")
    posed = body.to_world(body.pose(), body.world_transform((0.0, 0.0, 2.5)))
    ideal = []
    depth, labels = render_frame(posed.vertices, body.faces, body.face_labels, cam, np.random.default_rng(2),
                                 face_dropout=body.face_dropout, ideal_out=ideal)
    on_body = labels >= body_parts.BODY
    lost = on_body & (depth == 0)
    assert 0.005 < lost.mean() / on_body.mean() < 0.2          # holes and frayed edges, most of the body kept
    from nodes.depth_sim.dropouts import depth_edges
    edges = depth_edges(ideal[0].depth)
    assert (depth[edges] == 0).mean() > 3 * (depth[~edges & on_body] == 0).mean()   # losses concentrate on edges


@pytest.mark.parametrize("rig", ["makehuman", "riggedfigure"])
def test_back_face_culling_changes_nothing_on_the_closed_bodies(rig):
    from nodes.depth_sim.body import Body
    body = Body(f"rigs/{rig}/rig.yaml")
    assert body.closed
    cam = KinectV1.create("320x240")
    posed = body.to_world(body.pose(), body.world_transform((0.3, 0.0, 2.0)))
    a = render_ideal(posed.vertices, body.faces, body.face_labels, cam, Room())
    b = render_ideal(posed.vertices, body.faces, body.face_labels, cam, Room(), cull_back_faces=True)
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.labels, b.labels) and np.array_equal(a.lit, b.lit)


def test_correlation_window_rounds_silhouettes_and_fills_isolated_losses():
    from nodes.depth_sim.correlation_window import window_median
    z = np.full((40, 40), np.inf, np.float32)
    z[10:30, 10:30] = 2.0                    # a square
    z[20, 20] = np.inf                       # one lost pixel inside: filled
    z[5, 5:35] = 1.5                         # a one-pixel-thin line: gone (no window sees it mostly)
    z[12:16, 24:28] = np.inf                 # a 4x4 hole: kept (smaller)
    out = window_median(z, 1)
    assert out[20, 20] == 2.0 and not np.isfinite(out[5, 5:35]).any()
    assert not np.isfinite(out[13:15, 25:27]).any()
    assert not np.isfinite(out[10, 10]) and out[10, 15] == 2.0     # the corner is rounded off, the side kept
