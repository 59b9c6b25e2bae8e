"""The tracker on the 12 real Kinect v1 frames of Skeltrack (upper body, background removed).

Set ``DEPTHPUPPET_TRACKER_PICTURES=<folder>`` to also write a PNG of each frame with the
skeleton drawn (for looking at, not committed).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from messages.joint_sets import J, NITE15_BONES
from nodes.tracker.skeleton_tracker import SkeletonTracker

FOLDER = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "depth" / "skeltrack"
FILES = sorted(FOLDER.glob("depth-data-*")) if FOLDER.exists() else []
# No intrinsics are stored; the usual Kinect v1 depth intrinsics at 640x480 (see the folder's README)
FX = FY = 575.8
CX, CY = 320.0, 240.0
UPPER = [J[n] for n in ("HEAD", "NECK", "L_SHOULDER", "R_SHOULDER", "L_ELBOW", "R_ELBOW", "L_HAND", "R_HAND")]


def _track(depth: np.ndarray):
    tracker = SkeletonTracker()
    out = None
    for _ in range(6):      # a still frame, seen for 0.2 s: initialisation, then tracking refines
        out = tracker.step(depth, FX, FY, CX, CY)
    return out


def _draw(depth, joints, path):
    from PIL import Image, ImageDraw
    d = depth.astype(float)
    valid = d > 0
    img = np.zeros(d.shape + (3,), np.uint8)
    lo, hi = np.percentile(d[valid], [1, 99])
    g = (230 - 180 * np.clip((d - lo) / max(hi - lo, 1), 0, 1)).astype(np.uint8)
    img[valid] = np.stack([g[valid]] * 3, axis=1)
    im = Image.fromarray(img)
    if joints is not None:
        dr = ImageDraw.Draw(im)
        u = CX - FX * joints[:, 0] / joints[:, 2]
        v = CY - FY * joints[:, 1] / joints[:, 2]
        for a, b in NITE15_BONES:
            dr.line([(u[a], v[a]), (u[b], v[b])], fill=(255, 60, 40), width=3)
        for j in range(15):
            col = (40, 120, 255) if "L_" in str(j) else (255, 220, 0)
            dr.ellipse([u[j] - 5, v[j] - 5, u[j] + 5, v[j] + 5], outline=col, width=2)
    im.save(path)


def _check(depth: np.ndarray, out) -> str | None:
    """Why the tracked skeleton is implausible on this frame, or None."""
    if out.state != "tracking" or out.joints is None:
        return f"not tracking ({out.state})"
    X = out.joints
    u = np.round(CX - FX * X[:, 0] / X[:, 2]).astype(int)
    v = np.round(CY - FY * X[:, 1] / X[:, 2]).astype(int)
    # the subject only (the person behind, at 1.9-2 m, is someone else)
    near = (depth > 0) & (depth < np.median(depth[depth > 0]) + 400)
    silhouette = ndimage.binary_dilation(near, iterations=6)     # ~1 cm at 1.2 m per pixel
    off = [n for n, j in zip(("HEAD", "NECK", "L_SHOULDER", "R_SHOULDER", "L_ELBOW", "R_ELBOW", "L_HAND", "R_HAND"), UPPER)
           if not (0 <= u[j] < 640 and 0 <= v[j] < 480 and silhouette[v[j], u[j]])]
    if len(off) > 1:   # one of the eight may miss (a hand at the image edge, a fist on a hole)
        return f"off the silhouette: {off}"
    bone = lambda a, b: float(np.linalg.norm(X[J[a]] - X[J[b]]))
    checks = [("shoulder width", bone("L_SHOULDER", "R_SHOULDER"), 0.22, 0.50)]
    for side in ("L_", "R_"):
        checks += [(side + "upper arm", bone(side + "SHOULDER", side + "ELBOW"), 0.18, 0.40),
                   (side + "forearm", bone(side + "ELBOW", side + "HAND"), 0.15, 0.40)]
    bad = [f"{name} {length:.2f} m" for name, length, lo, hi in checks if not lo <= length <= hi]
    return f"implausible bones: {bad}" if bad else None


@pytest.mark.skipif(not FILES, reason="../shared/data/depth/skeltrack is absent")
def test_upper_body_joints_on_the_silhouette_with_plausible_bones():
    """Every upper-body joint on the subject's silhouette and arm/shoulder bones of adult size in
    at least 8 of the 12 frames (at most one of the eight joints off; measured: 8; the misses are listed on failure)."""
    pictures = os.environ.get("DEPTHPUPPET_TRACKER_PICTURES")
    problems = {}
    for path in FILES:
        depth = np.fromfile(path, "<u2").reshape(480, 640)
        out = _track(depth)
        if pictures:
            Path(pictures).mkdir(parents=True, exist_ok=True)
            _draw(depth, out.joints, Path(pictures) / f"{path.name}.png")
        why = _check(depth, out)
        if why:
            problems[path.name] = why
    assert len(FILES) == 12
    assert len(problems) <= 4, problems
