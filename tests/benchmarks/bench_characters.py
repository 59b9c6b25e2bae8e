"""Bring-your-own-character benchmark: every character in ../shared/data/meshes imported with
``rig import``, its heat weights side by side with Blender's bone heat (same mesh, same bones),
against the artist's weights; skeleton embedding vs the artist's skeleton; cold start.

    .venv/bin/python tests/benchmarks/bench_characters.py [--no-blender] [--stride 40] [--repeats 3]

Per character with artist weights: L1 vs artist (mean / p95 per vertex), share of vertices whose
dominant bone differs, deformation vs the artist's weights over mocap poses (every CMU clip in
../shared/data/mocap/cmu retargeted onto the rig, every ``stride``-th frame; LBS, 4 influences;
mean / p95 mm and % of the character's height), on the body and on accessory pieces (the pieces
:mod:`nodes.skin.accessories` calls layer or rigid) separately, and the largest edge stretch on
accessory pieces in any pose (target ≤ ×2). Blender 3.4 (Debian ``blender``, headless) runs
``parent_set(type="ARMATURE_AUTO")`` on the same arrays; ``--no-blender`` or no Blender skips
its columns. Embedding: the 15 sensor-joint positions of the embedded skeleton vs the artist's.
Timing: cold ``rig build --force`` of the 13k-vertex MakeHuman body (whole process, median of
``repeats``) and skin node start → first /mesh with a cached rig. The machine is shared (2 cores):
the load average is printed with every timing.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests" / "benchmarks"))
DATA = (REPO / ".." / "shared" / "data").resolve()
MESHES = DATA / "meshes"

CHARACTERS = [   # (rig name, source file)
    ("makehuman", "makehuman/base.obj"),
    ("riggedfigure", "riggedfigure/RiggedFigure.glb"),
    ("witch", "quaternius_witch/Witch.gltf"),
    ("male_base_mesh", "male_base_mesh/male_base_mesh.glb"),
    ("pinocchio", "pinocchio/test.obj"),
    ("opengameart_female", "opengameart/human_female.obj"),
    ("opengameart_male", "opengameart/human_male.obj"),
]
SENSOR_15 = ("HEAD", "NECK", "TORSO", "L_SHOULDER", "L_ELBOW", "L_HAND", "R_SHOULDER", "R_ELBOW", "R_HAND",
             "L_HIP", "L_KNEE", "L_FOOT", "R_HIP", "R_KNEE", "R_FOOT")


def load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


def accessory_mask(V, F, heads, tails):
    from nodes.skin.accessories import piece_roles
    from nodes.skin.mesh_cleanup import face_components, weld_vertices
    Vw, Fw, inv = weld_vertices(V, F)
    n, comp = face_components(len(Vw), Fw)
    if n <= 1:
        return np.zeros(len(V), dtype=bool), Fw, inv
    roles = piece_roles(Vw, Fw, comp, n, heads, tails)
    return (roles[comp] != "body")[inv], Fw, inv


def posed(V, W, mats):
    from nodes.skin.bone_heat import top_influences
    from nodes.skin.lbs import LinearBlendSkinner
    s = LinearBlendSkinner(V, *top_influences(W), W.shape[1])
    return np.stack([s(M)[0] for M in mats])


def max_stretch(V, F, poses, mask):
    """Largest ratio posed/rest edge length over the accessory faces and all poses."""
    fm = mask[F].all(1)
    if not fm.any():
        return float("nan")
    E = np.unique(np.sort(np.concatenate([F[fm][:, [0, 1]], F[fm][:, [1, 2]], F[fm][:, [2, 0]]]), 1), axis=0)
    rest = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    ok = rest > 1e-6
    ratio = np.linalg.norm(poses[:, E[ok, 0]] - poses[:, E[ok, 1]], axis=2) / rest[ok]
    return float(ratio.max())


def weight_rows(rig, V, F, mats, weights: dict, artist):
    from bench_skin import height
    H = height(rig, V)
    acc, _, _ = accessory_mask(V, F, rig.rest_positions, rig.rest_tails)
    ref = posed(V, artist, mats)
    rows = []
    for label, W in weights.items():
        d = np.abs(W - artist).sum(1)
        dom = (W.argmax(1) != artist.argmax(1)).mean()
        P = posed(V, W, mats)
        dist = np.linalg.norm(P - ref, axis=2)            # (poses, V)
        row = [label, f"{d.mean():.3f} / {np.percentile(d, 95):.3f}", f"{100 * dom:.1f} %"]
        for part in (~acc, acc):
            if part.any():
                x = dist[:, part]
                row.append(f"{1e3 * x.mean():.2f} / {1e3 * np.percentile(x, 95):.2f} mm "
                           f"({100 * x.mean() / H:.2f} / {100 * np.percentile(x, 95) / H:.2f} %)")
            else:
                row.append("—")
        row.append(f"×{max_stretch(V, F, P, acc):.2f}" if acc.any() else "—")
        rows.append(row)
    rows.append(["artist", "0", "0", "0", "0" if acc.any() else "—",
                 f"×{max_stretch(V, F, ref, acc):.2f}" if acc.any() else "—"])
    return rows, int(acc.sum())


def embedding_rows(rig, V, F):
    """15 sensor-joint positions of the embedded skeleton vs the artist's (cm)."""
    from nodes.rig.embedding import embed_skeleton
    J = embed_skeleton(V, F, rig.up, rig.forward, name=rig.name)
    heads = {k: h for k, (h, _) in J.items()}
    emb = {"HEAD": 0.5 * (J["head"][0] + J["head"][1]),
           "NECK": 0.5 * (heads["upperarm.L"] + heads["upperarm.R"]), "TORSO": heads["chest"]}
    for s in ("L", "R"):
        emb.update({f"{s}_SHOULDER": heads[f"upperarm.{s}"], f"{s}_ELBOW": heads[f"lowerarm.{s}"],
                    f"{s}_HAND": heads[f"hand.{s}"], f"{s}_HIP": heads[f"upperleg.{s}"],
                    f"{s}_KNEE": heads[f"lowerleg.{s}"], f"{s}_FOOT": heads[f"foot.{s}"]})
    err = {k: float(np.linalg.norm(emb[k] - rig.landmarks[k].position)) for k in SENSOR_15}
    worst = max(err, key=err.get)
    return np.mean(list(err.values())), err[worst], worst, J


def embedded_deformation(rig, V, artist, mats, J, stride, tmp):
    """The mesh driven by the embedded skeleton (its own heat weights, the same mocap retargeted
    onto it) vs driven by the artist's skeleton and weights: (mean, p95) metres per vertex."""
    from bench_skin import mocap_poses
    from nodes.rig import load_rig
    from nodes.rig.importer import _write_rig
    from nodes.skin.rig_weights import rig_weights
    out = Path(tmp) / f"{rig.name}_embedded"
    out.mkdir(exist_ok=True)
    f = _write_rig(out, f"{rig.name}_embedded", ["embedded skeleton (benchmark)"], J,
                   [f"mesh: {Path(rig.mesh_path).resolve()}", f"mesh_units: {rig.mesh_scale}"],
                   np.asarray(rig.up, float), np.asarray(rig.forward, float))
    erig = load_rig(f)
    W = rig_weights(erig, "heat").dense.astype(float)
    emats = mocap_poses(erig, stride)[0]
    diff = posed(V, W, emats) - posed(V, artist, mats)
    d = np.linalg.norm(diff, axis=2)
    c = np.linalg.norm(diff - diff.mean(1, keepdims=True), axis=2)
    return d.mean(), np.percentile(d, 95), c.mean(), np.percentile(c, 95)


def cold_start(repeats):
    from nodes.runtime.testing import TopicProbe, TopicPublisher, spawn
    import messages as msg
    from nodes.rig import load_rig
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "makehuman"
        d.mkdir()
        for n in ("rig.yaml", "body.obj", "default_weights.mhw"):
            shutil.copy(REPO / "rigs" / "makehuman" / n, d / n)
        build = []
        for _ in range(repeats):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "nodes.cli", "rig", "build", str(d / "rig.yaml"), "--force",
                            "--no-progress"], check=True, capture_output=True, cwd=REPO)
            build.append(time.perf_counter() - t)
        print(f"\ncold `rig build --force` (13,380 vertices, whole process): median {np.median(build):.2f} s, "
              f"min–max {min(build):.2f}–{max(build):.2f} s ({load()})")
        rig = load_rig(d / "rig.yaml")
        q = np.tile(np.array([1, 0, 0, 0], np.float32), (rig.n_joints, 1))
        starts = []
        for k in range(repeats):
            with TopicProbe("/mesh", msg.MeshVertices) as mesh, TopicPublisher("/pose", msg.Pose) as pub:
                t = time.perf_counter()
                with spawn(["depthpuppet", "run", "skin", "--param", f"rig={d / 'rig.yaml'}"]):
                    deadline = time.monotonic() + 60
                    while not mesh.received and time.monotonic() < deadline:
                        pub.publish(msg.Pose(rig=rig.name, rotations=q, root_translation=np.zeros(3, np.float32),
                                             joint_flags=np.zeros(rig.n_joints, np.uint8), flags=0, stamp=float(k)))
                        time.sleep(0.005)
                    starts.append(time.perf_counter() - t)
        print(f"skin node start → first /mesh (cached rig, whole process): median {np.median(starts):.2f} s, "
              f"min–max {min(starts):.2f}–{max(starts):.2f} s ({load()})")


def ensure_blender() -> bool:
    """Debian's blender (headless) for the side-by-side columns: installed here when we are root
    and apt works (apt-get update first; ~300 MB), else those columns are skipped."""
    if shutil.which("blender"):
        return True
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return False
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for cmd in (["apt-get", "update", "-qq"], ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "blender"]):
        if subprocess.run(cmd, env=env, capture_output=True).returncode != 0:
            return False
    return shutil.which("blender") is not None


def main(argv=None) -> int:
    from bench_skin import blender_weights, height, machine, mocap_poses, table
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-blender", dest="blender", action="store_false")
    ap.add_argument("--stride", type=int, default=40, help="every n-th mocap frame (120 Hz clips)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", nargs="*", help="character names")
    args = ap.parse_args(argv)
    if not MESHES.is_dir():
        print(f"skipped: {MESHES} not found")
        return 0
    blender = args.blender and ensure_blender()
    print(machine())
    print(f"Blender: {'yes' if blender else 'no (skipped)'}")
    from nodes.rig import load_rig
    from nodes.rig.importer import import_character
    from nodes.skin.rig_weights import rig_weights
    emb = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, rel in CHARACTERS:
            if args.only and name not in args.only:
                continue
            t = time.perf_counter()
            res = import_character(MESHES / rel, Path(tmp) / name)
            print(f"\n# {name}: `rig import {rel}` → {res.kind}, {time.perf_counter() - t:.1f} s ({load()})")
            rig = load_rig(res.rig_file)
            heat = rig_weights(rig, "heat")
            V, F = heat.vertices, heat.faces
            print(f"{len(V)} vertices, {len(F)} triangles, {height(rig, V):.2f} m")
            if rig.artist_weights is None:
                continue
            artist = rig_weights(rig, "artist").dense.astype(float)
            mats = mocap_poses(rig, args.stride)[0]
            weights = {"ours (heat)": heat.dense.astype(float)}
            if blender:
                t = time.perf_counter()
                Wb, secs, wall, empty = blender_weights(V, F, rig.rest_positions, rig.rest_tails, rig.parents)
                Wb[Wb.sum(1) <= 0, rig.root] = 1.0
                weights["Blender bone heat"] = Wb
                print(f"Blender: {secs:.1f} s for the weights ({wall:.1f} s process), {empty} vertices left unweighted "
                      f"(given the root for the comparison)")
            rows, n_acc = weight_rows(rig, V, F, mats, weights, artist)
            table(f"{name}: vs the artist's weights over {len(mats)} poses ({n_acc} accessory vertices)",
                  ["weights", "L1 mean / p95", "dominant bone differs", "body: deformation mean / p95",
                   "accessories: deformation mean / p95", "accessory max edge stretch"], rows)
            e = embedding_rows(rig, V, F)
            dm, dp, cm, cp = embedded_deformation(rig, V, artist, mats, e[3], args.stride, tmp)
            H = height(rig, V)
            emb.append([name, f"{100 * e[0]:.1f}", f"{100 * e[1]:.1f} ({e[2]})",
                        f"{1e3 * dm:.0f} / {1e3 * dp:.0f} mm ({100 * dm / H:.1f} / {100 * dp / H:.1f} %)",
                        f"{1e3 * cm:.0f} / {1e3 * cp:.0f} mm ({100 * cm / H:.1f} / {100 * cp / H:.1f} %)"])
    if emb:
        table("embedding: 15 sensor joints of the embedded skeleton vs the artist's (cm); the mesh driven "
              "by the embedded skeleton + heat weights vs by the artist's skeleton + weights (raw; and with "
              "each pose's mean offset removed: the root sits elsewhere)",
              ["character", "joint error mean", "max (joint)", "deformation mean / p95", "offset removed"], emb)
    cold_start(args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
