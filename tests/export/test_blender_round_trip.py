"""Round trip through Blender (Debian's ``blender``, headless, its own BVH and glTF importers):
the demo take exported by ``depthpuppet export``; Blender's armature joints over all frames match
depthpuppet's forward kinematics within 1 mm, its deformed GLB mesh matches the skin node's LBS
within 1 mm, and the glTF keyframes keep the take's timing."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from nodes.export.cli import chain_settings
from nodes.export.take import read_take
from nodes.rig import load_rig
from nodes.rig.forward_kinematics import global_rotations_positions, skinning_matrices
from nodes.skin.lbs import LinearBlendSkinner
from nodes.skin.rig_weights import rig_weights

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]
MM = 1e-3


@pytest.fixture(scope="module", params=[("makehuman", "heat"), ("riggedfigure", "artist")],
                ids=["makehuman-heat", "riggedfigure-artist"])
def exported(request, tmp_path_factory, repo_root):
    character, weights = request.param
    tmp = tmp_path_factory.mktemp("roundtrip")
    bvh, glb = tmp / "demo.bvh", tmp / "demo.glb"
    bag = repo_root / "launch" / "demo_take.mcap"
    rig_file = repo_root / "rigs" / character / "rig.yaml"
    r = subprocess.run([sys.executable, "-m", "nodes.cli", "export", str(bag), "--bvh", str(bvh), "--gltf", str(glb),
                        "--rig", str(rig_file), "--weights", weights, "--no-progress"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rig = load_rig(rig_file)
    stages, _ = chain_settings("launch/demo.yaml", [])
    take = read_take(bag, rig, clean=stages["clean"], retarget=stages["retarget"], filter=stages["filter"])
    _, joints = global_rotations_positions(rig.parents, rig.rest_positions, take.rotations, take.root_translations)
    return dict(bvh=bvh, glb=glb, rig=rig, take=take, joints=joints, weights=weights)


def joint_errors(doc, rig, joints) -> np.ndarray:
    idx = [doc["bones"].index(n) for n in rig.joint_names]
    return np.linalg.norm(doc["heads"][:, idx] - joints, axis=2)


def test_blender_imports_the_bvh_with_depthpuppets_joint_positions(exported, blender_import):
    doc = blender_import("bvh", exported["bvh"])
    take, rig = exported["take"], exported["rig"]
    assert len(doc["keyframes"]) == take.n_frames
    err = joint_errors(doc, rig, exported["joints"])
    print(f"BVH ({rig.name}) in Blender: {take.n_frames} frames x {rig.n_joints} joints, joint error median "
          f"{np.median(err) / MM:.4f} mm, max {err.max() / MM:.4f} mm")
    assert err.max() < 1 * MM


def test_blender_imports_the_glb_skeleton_mesh_and_timing(exported, blender_import):
    take, rig = exported["take"], exported["rig"]
    T = take.n_frames
    frames = sorted({0, T // 3, (2 * T) // 3, T - 1})
    doc = blender_import("gltf", exported["glb"], mesh_frames=frames)
    assert len(doc["keyframes"]) == T
    # original timing: keyframe k sits at (stamp_k - stamp_0) seconds
    t = (doc["keyframes"] - doc["keyframes"][0]) / doc["fps"]
    assert np.abs(t - (take.stamps - take.stamps[0])).max() < 1e-4
    err = joint_errors(doc, rig, exported["joints"])
    print(f"GLB skeleton in Blender: joint error median {np.median(err) / MM:.4f} mm, max {err.max() / MM:.4f} mm")
    assert err.max() < 1 * MM

    # the mesh: Blender keeps the vertex order of our single primitive
    sw = rig_weights(rig, exported["weights"])
    assert doc["rest_vertices"].shape == sw.vertices.shape
    assert np.abs(doc["rest_vertices"] - sw.vertices).max() < 1e-5
    skin = LinearBlendSkinner(sw.vertices.astype(np.float32), sw.indices, sw.weights, rig.n_joints)
    for k in frames:
        M = skinning_matrices(rig.parents, rig.rest_positions, take.rotations[k], take.root_translations[k])
        ours, _ = skin(M)
        e = np.linalg.norm(doc["mesh"][k] - ours, axis=1)
        moved = np.linalg.norm(ours - sw.vertices, axis=1)
        print(f"GLB mesh ({rig.name}, {exported['weights']} weights) in Blender, frame {k}: vertex error median {np.median(e) / MM:.4f} mm, max "
              f"{e.max() / MM:.4f} mm (vertices moved up to {moved.max():.3f} m from rest)")
        assert e.max() < 1 * MM


def test_blender_follows_a_cartwheel_through_every_euler_wrap(shared_data, tmp_path, blender_import):
    """CMU 05_06 on the CC rig (head below the hips, ≈4 full turns): the unwrapped Euler curves
    go far past ±180°; Blender's importer still lands every joint within 1 mm."""
    bag, bvh = tmp_path / "cartwheel.mcap", tmp_path / "cartwheel.bvh"
    for cmd in (["bag", "import", "bvh", str(shared_data / "mocap" / "cmu_ccrig" / "005_06.bvh"), "-o", str(bag)],
                ["export", str(bag), "--bvh", str(bvh), "--units", "cm", "--no-progress"]):
        r = subprocess.run([sys.executable, "-m", "nodes.cli", *cmd], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
    rig = load_rig("rigs/makehuman/rig.yaml")
    stages, _ = chain_settings("launch/demo.yaml", [])
    take = read_take(bag, rig, clean=stages["clean"], retarget=stages["retarget"], filter=stages["filter"])
    _, joints = global_rotations_positions(rig.parents, rig.rest_positions, take.rotations, take.root_translations)
    doc = blender_import("bvh", bvh)
    assert len(doc["keyframes"]) == take.n_frames
    err = joint_errors(doc, rig, joints * 100.0) / 100.0          # cm file, imported at scale 1
    angles = np.array([ln.split()[3:] for ln in bvh.read_text().split("Frame Time:")[1].splitlines()[1:]], float)
    print(f"cartwheel BVH in Blender: {take.n_frames} frames, Euler range {angles.min():.0f}..{angles.max():.0f}°, "
          f"joint error median {np.median(err) / MM:.4f} mm, max {err.max() / MM:.4f} mm")
    assert err.max() < 1 * MM
