"""The Kinect v1 camera model: intrinsics, tripod pose, depth quantisation and axial noise
against the published figures (ALGORITHMS.md §5), range limits, bad values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nodes.depth_sim.camera import KinectV1
from nodes.errors import UserError


def test_intrinsics_of_both_resolutions():
    small, large = KinectV1.create("320x240"), KinectV1.create("640x480")
    assert (small.width, small.height_px, large.width, large.height_px) == (320, 240, 640, 480)
    assert small.fx == pytest.approx(286, abs=1) and small.fy == small.fx
    assert 572 <= large.fx <= 580
    assert (small.cx, small.cy, large.cx, large.cy) == (160, 120, 320, 240)


@pytest.mark.parametrize("bad, what", [({"resolution": "800x600"}, "resolution"), ({"height": -1.0}, "camera_height"),
                                       ({"pitch_deg": 95.0}, "camera_pitch"), ({"height": math.nan}, "camera_height")])
def test_bad_camera_values_are_one_line_errors(bad, what):
    kw = {"resolution": "320x240", **bad}
    with pytest.raises(UserError) as e:
        KinectV1.create(kw.pop("resolution"), **kw)
    assert what in str(e.value) and "\n" not in str(e.value)


def test_projection_follows_the_sensor_convention():
    cam = KinectV1.create("320x240", pitch_deg=0.0)
    # +x is the sensor's left: a point there appears left of centre... in the *sensor's* view, i.e.
    # at u < cx in the image (nodes/sensor/device.py: x = -(u - cx) z / fx)
    u, v = cam.project(np.array([0.5, 0.25, 2.0]))
    assert u == pytest.approx(160 - 286 * 0.25) and v == pytest.approx(120 - 286 * 0.125)
    depth = np.full((240, 320), 2.0)
    p = cam.back_project(depth)
    assert np.allclose(cam.project(p[37, 211]), (211, 37))


def test_tripod_pose_and_floor_plane():
    cam = KinectV1.create("320x240", height=1.2, pitch_deg=10.0)
    # the optical axis points down by the pitch
    axis = cam.to_world(np.array([0.0, 0.0, 1.0])) - cam.to_world(np.zeros(3))
    assert math.degrees(math.atan2(-axis[1], axis[2])) == pytest.approx(10.0)
    assert np.allclose(cam.to_world(np.zeros(3)), [0, 1.2, 0])
    n, d = cam.floor_plane()
    assert np.linalg.norm(n) == pytest.approx(1.0) and d == pytest.approx(1.2)
    for p_world in ([0.3, 0.0, 2.0], [-1.0, 0.0, 4.5]):
        p = cam.to_camera(np.array(p_world))
        assert n @ p + d == pytest.approx(0.0, abs=1e-12)
    assert n @ cam.to_camera(np.array([0.0, 0.5, 3.0])) + d == pytest.approx(0.5)   # 0.5 m above


def _levels(z_mm, fb_px_mm):
    """Depths (mm) the sensor can report near z: f·b / (k/8) for integer k (independent of the code)."""
    k = np.arange(int(8 * fb_px_mm / (z_mm * 1.2)), int(8 * fb_px_mm / (z_mm * 0.8)) + 1)
    return np.rint(fb_px_mm / (k / 8.0))


@pytest.mark.parametrize("z", [1.0, 2.0, 4.0])
def test_quantisation_to_eighth_pixel_disparity(z):
    cam = KinectV1.create("320x240")
    fb = 575.8 * 75.0               # native focal (px) × baseline (mm)
    ramp = np.linspace(z * 0.97, z * 1.03, 20000)
    out = cam.noise(ramp, None).astype(float)
    levels = np.unique(out)
    allowed = set(_levels(z * 1000, fb))
    assert set(levels) <= allowed
    step = np.median(np.diff(levels))
    assert step == pytest.approx((z * 1000) ** 2 / (8 * fb), rel=0.08)    # 1 m: 2.9 mm, 2 m: 11.6, 4 m: 46
    assert np.abs(out - ramp * 1000).max() <= 0.5 * step * 1.1 + 0.5


@pytest.mark.parametrize("z, sigma_mm", [(2.0, 5.6), (4.0, 22.4)])
def test_axial_noise_sigma_is_1_4e_6_z_squared(z, sigma_mm):
    cam = KinectV1.create("320x240")
    rng = np.random.default_rng(1)
    truth = rng.uniform(z - 0.01, z + 0.01, 400_000)          # all phases of the quantisation grid
    err = cam.noise(truth, rng).astype(float) - truth * 1000
    assert np.std(err) == pytest.approx(sigma_mm, rel=0.1)
    assert abs(np.mean(err)) < 0.1 * sigma_mm


def test_range_limits_and_missing_depth():
    cam = KinectV1.create("320x240")
    out = cam.noise(np.array([0.3, 7.0, np.inf, np.nan, 0.0, 2.0]), np.random.default_rng(0))
    assert out.dtype == np.uint16
    assert out[:5].tolist() == [0, 0, 0, 0, 0] and 1950 < out[5] < 2050
