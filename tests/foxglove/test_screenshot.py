"""A picture of the scene the reference client received, drawn by a real browser (headless Chromium):
tests/foxglove/scene_page.html draws the character's triangles, the skeleton and rig lines and the
depth image exactly as they arrived over the Foxglove WebSocket (decoded with Foxglove's schemas)."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from nodes.viewer.scene import CHARACTER, RIG_SKELETON, SENSOR_SKELETON

from .conftest import HERE
from .test_live import decode

pytestmark = pytest.mark.slow


def _stamp(entity_or_msg) -> float:
    ts = entity_or_msg.timestamp
    return ts.seconds + ts.nanos * 1e-9


def _nearest(paths, schema, stamp):
    msgs = [decode(schema, p.read_bytes()) for p in paths]
    return min(msgs, key=lambda m: abs(_stamp(m.entities[0]) - stamp))


def received_scene(run) -> dict:
    """The scene of one received /mesh frame and the skeleton, rig and transforms nearest to it, all
    in the character frame."""
    mesh = decode("foxglove.SceneUpdate", run.saved("/mesh")[-1].read_bytes()).entities[0]
    t = _stamp(mesh)
    tri = mesh.triangles[0]
    tfs = [t_ for p in run.saved("/tf") for t_ in decode("foxglove.FrameTransforms", p.read_bytes()).transforms]
    camera = [x for x in tfs if x.child_frame_id == "camera" and x.parent_frame_id == "character"][-1]
    R = Rotation.from_quat([camera.rotation.x, camera.rotation.y, camera.rotation.z, camera.rotation.w]).as_matrix()
    T = np.array([camera.translation.x, camera.translation.y, camera.translation.z])
    lines = []
    for topic, to_character in (("/skeleton", lambda p: p @ R.T + T), ("/rig", lambda p: p)):
        entity = _nearest(run.saved(topic), "foxglove.SceneUpdate", t).entities[0]
        line = entity.lines[0]
        pts = to_character(np.array([(p.x, p.y, p.z) for p in line.points]))
        lines.append({"points": pts.tolist(), "indices": list(line.indices),
                      "color": [line.color.r, line.color.g, line.color.b]})
    depth = decode("foxglove.RawImage", run.saved("/depth")[-1].read_bytes())
    return {"vertices": [(p.x, p.y, p.z) for p in tri.points], "faces": np.asarray(tri.indices).reshape(-1, 3).tolist(),
            "color": [tri.color.r, tri.color.g, tri.color.b], "lines": lines,
            "depth": {"width": depth.width, "height": depth.height,
                      "data_b64": base64.b64encode(depth.data).decode()},
            "caption": f"received over Foxglove WebSocket: /mesh ({len(tri.points)} vertices, "
                       f"{len(tri.indices) // 3} triangles), /skeleton (green), /rig (blue), /depth (inset)"}


def _pixels_near(img: np.ndarray, rgb, tol: float) -> int:
    target = np.asarray(rgb) * 255
    return int((np.abs(img[..., :3].astype(float) - target).max(axis=-1) < tol).sum())


def test_browser_draws_the_received_scene(demo_run, chromium, tmp_path):
    page = tmp_path / "scene_page.html"
    shutil.copy(HERE / "scene_page.html", page)
    (tmp_path / "scene.js").write_text("const SCENE = " + json.dumps(received_scene(demo_run)) + ";\n")
    shot = tmp_path / "foxglove_scene.png"
    r = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        "--window-size=960,720", f"--screenshot={shot}", "--virtual-time-budget=20000",
                        page.as_uri()], capture_output=True, text=True, timeout=180)
    assert shot.exists(), r.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape == (720, 960, 3)
    # the character fills a good part of the picture (its shaded orange), the stick figures are there
    character = sum(_pixels_near(img, np.asarray(CHARACTER) * s, 30) for s in (0.5, 0.7, 0.9))
    assert character > 0.03 * img.shape[0] * img.shape[1], character
    assert _pixels_near(img, SENSOR_SKELETON, 40) > 200
    assert _pixels_near(img, RIG_SKELETON, 40) > 200
    print(f"\nscreenshot: {shot}")
