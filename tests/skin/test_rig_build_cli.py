"""`depthpuppet rig build` as a user runs it: a real process, the cache, one-line errors."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def run(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "nodes.cli", "rig", "build", *args, "--no-progress"],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def test_build_then_cached_then_copied(tmp_path):
    for name in ("rig.yaml", "body.obj", "default_weights.mhw"):
        shutil.copy(REPO / "rigs" / "makehuman" / name, tmp_path / name)
    first = run(str(tmp_path / "rig.yaml"))
    assert first.returncode == 0, first.stderr
    assert "13380 vertices, 19 joints, heat weights computed" in first.stdout
    second = run(str(tmp_path / "rig.yaml"), "-o", str(tmp_path / "out" / "w.npz"))
    assert second.returncode == 0 and "weights cached" in second.stdout
    with np.load(tmp_path / "out" / "w.npz") as z:
        assert z["indices"].shape == (13380, 4) and z["weights"].dtype == np.float32
        np.testing.assert_allclose(z["weights"].sum(1), 1, atol=1e-5)


def test_bad_rig_is_one_line_and_exit_2(tmp_path):
    missing = run(str(tmp_path / "nope.yaml"))
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    assert missing.stderr.strip().count("\n") == 0 and "nope.yaml" in missing.stderr
    text = (REPO / "rigs" / "makehuman" / "rig.yaml").read_text()
    (tmp_path / "rig.yaml").write_text("\n".join(l for l in text.splitlines()
                                                if not l.startswith(("mesh:", "artist_weights:"))))
    no_mesh = run(str(tmp_path / "rig.yaml"))
    assert no_mesh.returncode == 2 and "Traceback" not in no_mesh.stderr, no_mesh.stderr
    assert "field 'mesh': expected a mesh file" in no_mesh.stderr


def test_mesh_in_other_units_than_the_joints_is_refused(tmp_path):
    text = (REPO / "rigs" / "makehuman" / "rig.yaml").read_text()
    (tmp_path / "rig.yaml").write_text(text.replace("mesh: body.obj", "mesh: body_dm.obj"))
    shutil.copy(REPO / "rigs" / "makehuman" / "default_weights.mhw", tmp_path)
    lines = [("v " + " ".join(f"{10 * float(x):.5f}" for x in l.split()[1:]) if l.startswith("v ") else l)
             for l in (REPO / "rigs" / "makehuman" / "body.obj").read_text().splitlines()]
    (tmp_path / "body_dm.obj").write_text("\n".join(lines))     # decimetres, like MakeHuman's own file
    res = run(str(tmp_path / "rig.yaml"))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "field 'mesh': expected the mesh in the joints' frame and units" in res.stderr


def test_mesh_units_scale_the_mesh(tmp_path):
    """A mesh in decimetres (MakeHuman's own unit) is used as it is with `mesh_units: dm`."""
    text = (REPO / "rigs" / "makehuman" / "rig.yaml").read_text()
    (tmp_path / "rig.yaml").write_text(text.replace("mesh: body.obj", "mesh: body_dm.obj\nmesh_units: dm"))
    shutil.copy(REPO / "rigs" / "makehuman" / "default_weights.mhw", tmp_path)
    lines = [("v " + " ".join(f"{10 * float(x):.5f}" for x in l.split()[1:]) if l.startswith("v ") else l)
             for l in (REPO / "rigs" / "makehuman" / "body.obj").read_text().splitlines()]
    (tmp_path / "body_dm.obj").write_text("\n".join(lines))
    res = run(str(tmp_path / "rig.yaml"), "--weights", "artist")
    assert res.returncode == 0, res.stderr
    from nodes.rig import load_rig
    from nodes.skin.rig_weights import rig_weights
    sw = rig_weights(load_rig(tmp_path / "rig.yaml"), "artist")
    assert np.ptp(sw.vertices[:, 1]) == pytest.approx(1.67, abs=0.02)        # metres again
