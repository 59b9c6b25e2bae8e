"""Accessories: a rigid piece beside the body moves with one bone, a sleeve takes the body's
weights, the body keeps its heat weights — on synthetic meshes built here, and on the Witch."""

from __future__ import annotations

import numpy as np
import trimesh

from nodes.skin.bone_heat import bone_heat_weights


def arm_with_pieces():
    """A closed tube (the arm) along x around two bones, a small box floating above the elbow
    (a shoulder pad / pouch) and a looser open tube around the forearm (a sleeve)."""
    arm = trimesh.creation.cylinder(radius=0.05, height=0.6, sections=24)
    arm.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    arm = arm.subdivide().subdivide()
    pad = trimesh.creation.box([0.12, 0.02, 0.08])
    pad.apply_translation([0.0, 0.075, 0])                            # above the elbow, across it
    sleeve = trimesh.creation.cylinder(radius=0.07, height=0.2, sections=24)
    sleeve.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    sleeve.apply_translation([0.18, 0, 0])
    sleeve = sleeve.subdivide().subdivide()
    keep = np.abs(sleeve.face_normals[:, 0]) < 0.5                       # open ends
    sleeve = trimesh.Trimesh(sleeve.vertices, sleeve.faces[keep], process=False)
    parts = [arm, pad, sleeve]
    V = np.concatenate([p.vertices for p in parts])
    offs = np.cumsum([0] + [len(p.vertices) for p in parts])
    F = np.concatenate([p.faces + o for p, o in zip(parts, offs)])
    heads = np.array([[-0.3, 0, 0], [0.0, 0, 0]])
    tails = np.array([[0.0, 0, 0], [0.3, 0, 0]])
    return V, F, heads, tails, [np.arange(offs[k], offs[k + 1]) for k in range(3)]


def test_rigid_piece_on_one_bone_and_sleeve_follows_the_body():
    V, F, heads, tails, (arm, pad, sleeve) = arm_with_pieces()
    W = bone_heat_weights(V, F, heads, tails)
    # the pad spans the elbow: without accessories its heat weights split it between both bones
    W0 = bone_heat_weights(V, F, heads, tails, accessories=False)
    assert (W0[pad].max(1) < 0.99).any()
    assert np.all(W[pad].max(1) == 1.0) and len(np.unique(W[pad].argmax(1))) == 1
    # the sleeve takes the weights of the nearest arm vertex
    near = np.argmin(np.linalg.norm(V[sleeve][:, None] - V[arm][None], axis=2), axis=1)
    np.testing.assert_allclose(W[sleeve], W[arm][near], atol=0.03)       # (ties between equidistant vertices)
    # the arm itself keeps its heat weights
    np.testing.assert_allclose(W[arm], W0[arm], atol=1e-12)


def test_witch_hair_and_eyes_rigid_on_the_head(shared_data):
    from nodes.rig.bone_map import RIG_JOINTS
    from nodes.rig.gltf import load_skinned
    from nodes.skin.mesh_cleanup import face_components, weld_vertices
    m = load_skinned(shared_data / "meshes" / "quaternius_witch" / "Witch.gltf")
    rig_heads = {"head": m.joint_heads[m.joint_names.index("Head")], "neck": m.joint_heads[m.joint_names.index("Neck")],
                 "chest": m.joint_heads[m.joint_names.index("Chest")]}
    heads = np.array([rig_heads["chest"], rig_heads["neck"], rig_heads["head"]])
    tails = np.array([rig_heads["neck"], rig_heads["head"], rig_heads["head"] + [0, 0.45, 0]])
    # the head and its hair only (the vertices above the chest joint), three bones
    keep = m.vertices[:, 1] > rig_heads["chest"][1]
    fk = keep[m.faces].all(1)
    ids = np.flatnonzero(keep)
    remap = np.full(len(m.vertices), -1)
    remap[ids] = np.arange(len(ids))
    V, F = m.vertices[ids], remap[m.faces[fk]]
    W = bone_heat_weights(V, F, heads, tails)
    Vw, Fw, inv = weld_vertices(V, F)
    n, comp = face_components(len(Vw), Fw)
    comp = comp[inv]
    sizes = np.bincount(comp)
    for c in np.flatnonzero((sizes > 20) & (sizes < 200)):            # hair strands, eyes
        w = W[comp == c]
        assert len(np.unique(w.argmax(1))) == 1 and np.all(w.max(1) == 1.0)
