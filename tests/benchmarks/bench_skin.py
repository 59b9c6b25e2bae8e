"""Skinning benchmark: bone-weight quality and speed (against the artist's weights and Blender's
bone heat), skinning cost per frame, DQS vs LBS under twist, robustness on every mesh.

    .venv/bin/python tests/benchmarks/bench_skin.py [--repeats 5] [--no-blender] [--stride 8]
    .venv/bin/python tests/benchmarks/bench_skin.py --speed [--baseline ../base]   # skinning cost only

Needs ../shared/data (meshes, CMU mocap) and, for the Blender columns, Debian's ``blender``
(``apt-get install blender``; 3.4 runs headless). Poses come from the CMU clips retargeted onto
the rig by the project's retargeter. Both weight sets are compared through the same skinning
(LBS, 4 influences), so a distance is what a viewer would see. Numbers on a shared 2-core machine
are noisy: medians with the 5–95 % spread (or min–max for few repeats) are printed. ``--speed``
runs only the per-frame skinning table on the MakeHuman body; with ``--baseline DIR`` the skinners
of a checkout of the code before a change are timed too, on the same poses, in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
DATA = (REPO / ".." / "shared" / "data").resolve()

BLENDER_SCRIPT = r"""
import bpy, sys, time, json
args = sys.argv[sys.argv.index("--") + 1:]
d = json.load(open(args[0]))
bpy.ops.wm.read_factory_settings(use_empty=True)
me = bpy.data.meshes.new("body"); me.from_pydata(d["V"], [], d["F"]); me.update()
ob = bpy.data.objects.new("body", me); bpy.context.scene.collection.objects.link(ob)
arm = bpy.data.armatures.new("rig"); ao = bpy.data.objects.new("rig", arm)
bpy.context.scene.collection.objects.link(ao)
bpy.context.view_layer.objects.active = ao
bpy.ops.object.mode_set(mode="EDIT")
bones = []
for j, (h, t) in enumerate(zip(d["heads"], d["tails"])):
    b = arm.edit_bones.new("j%d" % j); b.head = h; b.tail = t; bones.append(b)
for j, p in enumerate(d["parents"]):
    if p >= 0:
        bones[j].parent = bones[p]
bpy.ops.object.mode_set(mode="OBJECT")
ob.select_set(True); ao.select_set(True); bpy.context.view_layer.objects.active = ao
t = time.perf_counter()
bpy.ops.object.parent_set(type="ARMATURE_AUTO")
elapsed = time.perf_counter() - t
index = {vg.index: int(vg.name[1:]) for vg in ob.vertex_groups}
W = [[v.index, index[g.group], g.weight] for v in me.vertices for g in v.groups]
json.dump({"W": W, "seconds": elapsed}, open(args[1], "w"))
"""


# ----------------------------------------------------------------------------- helpers

def machine() -> str:
    cpu = "?"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    load = os.getloadavg()
    return (f"{platform.node()}: {cpu}, {os.cpu_count()} cores (shared with other work: load "
            f"{load[0]:.1f}), Python {platform.python_version()}, numpy {np.__version__}")


def spread(values, unit_scale=1.0, fmt="{:.2f}") -> str:
    v = np.asarray(values, dtype=float) * unit_scale
    if len(v) >= 20:
        lo, hi = np.percentile(v, [5, 95])
        tag = "p5–p95"
    else:
        lo, hi = v.min(), v.max()
        tag = "min–max"
    return f"{fmt.format(np.median(v))} ({tag} {fmt.format(lo)}–{fmt.format(hi)}, n={len(v)})"


def table(title, header, rows):
    print(f"\n## {title}\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")


def l1(A, B):
    d = np.abs(np.asarray(A, float) - np.asarray(B, float)).sum(1)
    return d.mean(), np.percentile(d, 95)


def blender_weights(V, F, heads, tails, parents, scale=1.0):
    """Blender's bone heat on exactly these arrays (times ``scale``): (weights (V,J) renormalised,
    seconds for the weights alone, seconds for the process, vertices Blender left without weight)."""
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "in.json", Path(tmp) / "out.json"
        src.write_text(json.dumps({"V": (scale * np.asarray(V)).tolist(), "F": np.asarray(F).tolist(),
                                   "heads": (scale * np.asarray(heads)).tolist(),
                                   "tails": (scale * np.asarray(tails)).tolist(),
                                   "parents": [int(p) for p in parents]}))
        wall = time.perf_counter()
        subprocess.run(["blender", "-b", "--factory-startup", "--python-expr", BLENDER_SCRIPT, "--",
                        str(src), str(out)], check=True, capture_output=True, timeout=1800)
        wall = time.perf_counter() - wall
        res = json.loads(out.read_text())
    W = np.zeros((len(V), len(heads)))
    if res["W"]:
        t = np.asarray(res["W"])
        W[t[:, 0].astype(int), t[:, 1].astype(int)] = t[:, 2]
    s = W.sum(1)
    empty = int((s == 0).sum())
    W[s > 0] /= s[s > 0, None]
    return W, res["seconds"], wall, empty


def mocap_poses(rig, stride):
    """Retargeted poses from every CMU clip: (list of skinning matrices (J,3,4), clip names)."""
    from nodes.bag.bvh import bvh_positions_nite15, read_bvh
    from nodes.rig.forward_kinematics import skinning_matrices
    from nodes.retarget.retargeter import retarget_sequence
    mats, names = [], []
    for bvh in sorted((DATA / "mocap" / "cmu").glob("*.bvh")):
        P = bvh_positions_nite15(read_bvh(bvh))[::stride]
        for r in retarget_sequence(rig, P, stamps=np.arange(len(P)) * stride / 120.0):
            mats.append(skinning_matrices(rig.parents, rig.rest_positions, r.rotations, r.root_translation))
        names.append(f"{bvh.stem} ({len(P)})")
    return np.stack(mats), names


def deformation_distance(V, W_a, W_b, mats):
    """Per-vertex distance between the mesh skinned (LBS, top 4) with W_a and with W_b, all poses."""
    from nodes.skin.bone_heat import top_influences
    from nodes.skin.lbs import LinearBlendSkinner
    J = W_a.shape[1]
    sa = LinearBlendSkinner(V, *top_influences(W_a), J)
    sb = LinearBlendSkinner(V, *top_influences(W_b), J)
    d = np.stack([np.linalg.norm(sa(M)[0] - sb(M)[0], axis=1) for M in mats])
    return d


def height(rig, V):
    h = V @ np.asarray(rig.up, float)
    return float(h.max() - h.min())


# ----------------------------------------------------------------------------- sections

def bench_weights(args, rig, V, F, mats):
    from nodes.skin.bone_heat import bone_heat_weights
    from nodes.skin.rig_weights import rig_weights
    heads, tails = rig.rest_positions, rig.rest_tails
    artist = rig_weights(rig, "artist", use_cache=False).dense.astype(float)
    times = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        ours = bone_heat_weights(V, F, heads, tails, n_bones=rig.n_joints)
        times.append(time.perf_counter() - t)
    # the whole command, as a user runs it (process start, imports, mesh parse, cache write)
    cli_times = []
    with tempfile.TemporaryDirectory() as tmp:
        rig_dir = Path(tmp) / "rig"
        shutil.copytree(Path(rig.path).parent, rig_dir, ignore=shutil.ignore_patterns("weights.*"))
        for _ in range(max(2, args.repeats // 2)):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "nodes.cli", "rig", "build", str(rig_dir / "rig.yaml"),
                            "--force", "--no-progress"], check=True, capture_output=True, cwd=REPO)
            cli_times.append(time.perf_counter() - t)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "nodes.cli", "rig", "build", str(rig_dir / "rig.yaml"),
                        "--no-progress"], check=True, capture_output=True, cwd=REPO)
        cached_cli = time.perf_counter() - t

    blender = None
    if args.blender:
        runs = [blender_weights(V, F, heads, tails, rig.parents) for _ in range(max(1, args.repeats // 2))]
        blender = runs[0][0]
        if runs[0][3]:
            print(f"\nBlender left {runs[0][3]} vertices of the body without weights")
        b_times = [r[1] for r in runs]
        b_wall = [r[2] for r in runs]

    H = height(rig, V)
    rows = []
    for name, W in [("ours (heat)", ours)] + ([("Blender 3.4 bone heat", blender)] if blender is not None else []):
        m, p = l1(W, artist)
        d = deformation_distance(V, W, artist, mats)
        rows.append([name, f"{m:.3f}", f"{p:.3f}", f"{d.mean() * 1e3:.1f}", f"{np.percentile(d, 95) * 1e3:.1f}",
                     f"{d.mean() / H * 100:.2f} / {np.percentile(d, 95) / H * 100:.2f}"])
    if blender is not None:
        m, p = l1(ours, blender)
        d = deformation_distance(V, ours, blender, mats)
        rows.append(["ours vs Blender", f"{m:.3f}", f"{p:.3f}", f"{d.mean() * 1e3:.1f}",
                     f"{np.percentile(d, 95) * 1e3:.1f}", f"{d.mean() / H * 100:.2f} / {np.percentile(d, 95) / H * 100:.2f}"])
    table(f"Weight quality, MakeHuman body ({len(V)} vertices, {rig.n_joints} joints, height {H:.2f} m) "
          f"vs the artist's weights coarsened to the same joints; {len(mats)} mocap poses",
          ["weights", "L1 mean", "L1 p95", "deform mean mm", "deform p95 mm", "mean / p95 % of height"], rows)

    rows = [["ours: bone_heat_weights()", spread(times), "—"],
            ["ours: `depthpuppet rig build --force` (whole process)", spread(cli_times), "—"],
            ["ours: `depthpuppet rig build` (cache hit, whole process)", f"{cached_cli:.2f}", "—"]]
    if blender is not None:
        rows.append(["Blender: parent_set ARMATURE_AUTO (weights only)", spread(b_times),
                     f"ours / Blender = {np.median(times) / np.median(b_times):.2f}"])
        rows.append(["Blender: whole `blender -b` process", spread(b_wall), "—"])
    table(f"Bone weights speed, MakeHuman body {len(V)} vertices (s; target ≤ 2 s)", ["what", "seconds", "ratio"], rows)
    return ours


def bench_50k(args, rig, V, F):
    import trimesh
    from nodes.skin.bone_heat import bone_heat_weights
    m = trimesh.Trimesh(V, F, process=False).subdivide()
    V2, F2 = np.asarray(m.vertices), np.asarray(m.faces)
    times = []
    for _ in range(max(1, args.repeats // 2)):
        t = time.perf_counter()
        ours = bone_heat_weights(V2, F2, rig.rest_positions, rig.rest_tails, n_bones=rig.n_joints)
        times.append(time.perf_counter() - t)
    rows = [["ours", spread(times), "—", "—"]]
    if args.blender:
        # Blender's bone heat has absolute tolerances: on this mesh in metres (edges ≈ 3 mm) it
        # reports "failed to find solution for one or more bones"; ten times larger, it solves
        for scale in (1.0, 10.0):
            W, secs, wall, empty = blender_weights(V2, F2, rig.rest_positions, rig.rest_tails, rig.parents, scale)
            m_, p_ = l1(ours, W)
            what = (f"L1 ours vs Blender {m_:.3f} (p95 {p_:.3f})" if not empty else
                    f"FAILED: {empty} of {len(V2)} vertices without any weight")
            rows.append([f"Blender 3.4, mesh × {scale:g}", f"{secs:.2f} (process {wall:.1f})",
                         f"ours / Blender = {np.median(times) / secs:.2f}", what])
    table(f"Bone weights speed, midpoint subdivision of the body: {len(V2)} vertices (s)",
          ["who", "seconds", "ratio", "weights"], rows)
    return V2, F2, ours


def bench_riggedfigure(args):
    from nodes.rig import load_rig
    from nodes.skin.bone_heat import bone_heat_weights
    from nodes.skin.mesh_cleanup import weld_vertices
    from nodes.skin.rig_weights import rig_weights
    rig = load_rig(REPO / "rigs" / "riggedfigure" / "rig.yaml")
    sw = rig_weights(rig, "heat", use_cache=False)
    V_all, F_all = sw.vertices, sw.faces
    artist_all = rig_weights(rig, "artist", use_cache=False).dense.astype(float)
    mats, _ = mocap_poses(rig, args.stride)
    V, F, inverse = weld_vertices(V_all, F_all)            # seam-split copies merged
    rep = np.empty(len(V), dtype=np.int64)
    rep[inverse] = np.arange(len(V_all))
    artist = artist_all[rep]
    ours = bone_heat_weights(V, F, rig.rest_positions, rig.rest_tails, n_bones=rig.n_joints)
    H = height(rig, V)
    candidates = [("ours (heat)", ours)]
    if args.blender:
        W, secs, _, empty = blender_weights(V, F, rig.rest_positions, rig.rest_tails, rig.parents)
        candidates.append((f"Blender 3.4 bone heat{'' if not empty else f' ({empty} vertices left empty)'}", W))
    rows = []
    for name, W in candidates:
        m, p = l1(W, artist)
        d = deformation_distance(V, W, artist, mats)
        rows.append([name, f"{m:.3f}", f"{p:.3f}", f"{d.mean() * 1e3:.1f}", f"{np.percentile(d, 95) * 1e3:.1f}",
                     f"{d.mean() / H * 100:.2f} / {np.percentile(d, 95) / H * 100:.2f}"])
    table(f"Weight quality, RiggedFigure ({len(V_all)} vertices, {len(V)} after merging seams, "
          f"{rig.n_joints} joints, height {H:.2f} m) vs its artist weights; {len(mats)} mocap poses",
          ["weights", "L1 mean", "L1 p95", "deform mean mm", "deform p95 mm", "mean / p95 % of height"], rows)


BASELINE_TIMER = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from threadpoolctl import threadpool_limits
from nodes.skin.dqs import DualQuaternionSkinner
from nodes.skin.lbs import LinearBlendSkinner
d = np.load(sys.argv[2])
rows = {}
with threadpool_limits(1):
    for name, cls in (("LBS", LinearBlendSkinner), ("DQS", DualQuaternionSkinner)):
        sk = cls(d["V"], d["idx"], d["w"], int(d["J"]), rest_normals=d["N"])
        for with_normals in (False, True):
            times = []
            for i in range(int(d["frames"])):
                M = d["mats"][i % len(d["mats"])]
                t = time.perf_counter()
                sk(M, normals=with_normals)
                times.append(time.perf_counter() - t)
            rows[name + (" + normals" if with_normals else "")] = times
print(json.dumps(rows))
"""


def baseline_skinning(baseline: Path, V, idx, w, J, normals, mats, frames) -> dict:
    """Per-frame times of a baseline checkout's skinners on the same mesh and poses."""
    with tempfile.TemporaryDirectory(prefix="bench_skin_") as tmp:
        path = Path(tmp) / "case.npz"
        np.savez(path, V=V, idx=idx, w=w, J=J, N=normals, mats=mats, frames=frames)
        out = subprocess.run([sys.executable, "-c", BASELINE_TIMER, str(baseline), str(path)],
                             capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_skinning(rig, meshes, mats, frames=600, baseline: Path | None = None):
    import trimesh
    from threadpoolctl import threadpool_limits
    from nodes.rig.forward_kinematics import skinning_matrices
    from nodes.skin.bone_heat import top_influences
    from nodes.skin.dqs import DualQuaternionSkinner
    from nodes.skin.lbs import LinearBlendSkinner
    rows = []
    with threadpool_limits(1):   # as in the skin node (see nodes/skin/node.py)
        q = np.tile([1.0, 0, 0, 0], (rig.n_joints, 1))
        fk = []
        for _ in range(frames):
            t = time.perf_counter()
            skinning_matrices(rig.parents, rig.rest_positions, q, np.zeros(3))
            fk.append(time.perf_counter() - t)
        rows.append(["forward kinematics (skinning matrices)", rig.n_joints, "—", spread(fk, 1e3, "{:.3f}"), "—"])
        for V, F, W in meshes:
            idx, w = top_influences(W)
            normals = trimesh.Trimesh(V, F, process=False).vertex_normals
            before = (baseline_skinning(baseline, V.astype(np.float32), idx, w, rig.n_joints, normals, mats, frames)
                      if baseline is not None else {})
            for name, cls in (("LBS", LinearBlendSkinner), ("DQS", DualQuaternionSkinner)):
                sk = cls(V.astype(np.float32), idx, w, rig.n_joints, rest_normals=normals)
                sk(mats[0])  # compiled kernels: the first call loads them
                for with_normals in (False, True):
                    times = []
                    for i in range(frames):
                        M = mats[i % len(mats)]
                        t = time.perf_counter()
                        sk(M, normals=with_normals)
                        times.append(time.perf_counter() - t)
                    target = {("LBS", 13380): "≤ 1 ms", ("DQS", 13380): "≤ 0.7 ms"}.get((name, len(V)), "—")
                    label = name + (" + normals" if with_normals else "")
                    if label in before:
                        rows.append([label + " (before)", len(V), "4", spread(before[label], 1e3, "{:.3f}"), target])
                    rows.append([label, len(V), "4", spread(times, 1e3, "{:.3f}"), target])
    table("Skinning per frame (ms, float32, one BLAS thread, mocap poses)",
          ["what", "vertices", "influences", "ms", "target"], rows)


def bench_twist(rig, V, F, W):
    import trimesh
    from scipy.spatial.transform import Rotation
    from nodes.rig.forward_kinematics import skinning_matrices
    from nodes.skin.bone_heat import top_influences
    from nodes.skin.dqs import DualQuaternionSkinner
    from nodes.skin.lbs import LinearBlendSkinner
    fore, hand = rig.index("lowerarm.L"), rig.index("hand.L")
    axis = rig.rest_tails[fore] - rig.rest_positions[fore]
    axis /= np.linalg.norm(axis)
    wrist = rig.rest_positions[hand]
    q = np.tile([1.0, 0, 0, 0], (rig.n_joints, 1))
    q[hand] = Rotation.from_rotvec(np.radians(90) * axis).as_quat(scalar_first=True)
    M = skinning_matrices(rig.parents, rig.rest_positions, q, np.zeros(3))
    rel = V - wrist
    along = rel @ axis
    radial = np.linalg.norm(rel - along[:, None] * axis, axis=1)
    ring = (np.abs(along) < 0.02) & (radial < 0.06)          # the wrist, ±2 cm along the forearm
    rest_vol = trimesh.Trimesh(V, F, process=False).volume

    def measure(P):
        r = P - wrist
        a = r @ axis
        rad = np.linalg.norm(r - a[:, None] * axis, axis=1)
        return rad[ring].mean() / radial[ring].mean(), (rad[ring] / radial[ring]).min(), \
            trimesh.Trimesh(P, F, process=False).volume - rest_vol

    rows = []
    for name, cls in (("LBS", LinearBlendSkinner), ("DQS", DualQuaternionSkinner)):
        P = cls(V.astype(np.float32), *top_influences(W), rig.n_joints)(M)[0].astype(float)
        mean_r, min_r, dvol = measure(P)
        rows.append([name, f"{mean_r * 100:.1f} %", f"{min_r * 100:.1f} %", f"{dvol * 1e6:+.1f} cm³"])
    table(f"90° forearm twist (hand.L about the forearm axis), MakeHuman, heat weights: {ring.sum()} wrist "
          f"vertices within ±2 cm of the wrist; body volume {rest_vol * 1e3:.1f} l",
          ["skinning", "wrist radius (mean, of rest)", "wrist radius (min vertex)", "volume change"], rows)


def bench_robustness(rig, V, F):
    import trimesh
    from nodes.skin.bone_heat import bone_heat_weights
    from nodes.skin.mesh_cleanup import face_components, weld_vertices
    from nodes.skin.rig_weights import load_mesh
    rows = []

    def run(name, V_, F_, heads, tails):
        t = time.perf_counter()
        try:
            W = bone_heat_weights(V_, F_, heads, tails, n_bones=rig.n_joints)
            ok = np.isfinite(W).all() and np.allclose(W.sum(1), 1)
            verdict = "finite, rows sum to 1" if ok else "INVALID"
        except Exception as e:   # the benchmark reports, it does not stop
            verdict = f"error: {type(e).__name__}: {e}"
        Vw, Fw, _ = weld_vertices(V_, F_)
        used = np.unique(Fw)
        n_pieces = len(np.unique(face_components(len(Vw), Fw)[1][used]))
        rows.append([name, len(V_), n_pieces, f"{time.perf_counter() - t:.2f}", verdict])

    lo, hi = V.min(0), V.max(0)
    for path in sorted((DATA / "meshes").rglob("*")):
        if path.suffix.lower() not in (".obj", ".glb"):
            continue
        Vm, Fm = load_mesh(path)
        s = (Vm.max(0) - Vm.min(0)) / (hi - lo)           # the rig's bones stretched onto the mesh
        fit = lambda P: (P - lo) * s + Vm.min(0)
        run(str(path.relative_to(DATA)), Vm, Fm, fit(rig.rest_positions), fit(rig.rest_tails))
    heads, tails = rig.rest_positions, rig.rest_tails
    centre = V[np.argmax(V[:, 2])]                          # a hole in the front of the body
    hole = np.linalg.norm(V[F].mean(1) - centre, axis=1) > 0.03
    run("body with a hole (6 cm)", V, F[hole], heads, tails)
    ball = trimesh.creation.icosphere(3, radius=0.05)
    Vb = np.vstack([V, np.asarray(ball.vertices) + [0.0, 1.2, 0.0]])
    run("body + a loose ball above the head (2 pieces)", Vb, np.vstack([F, np.asarray(ball.faces) + len(V)]), heads, tails)
    a, b = F[0, 0], F[0, 1]
    Vd = np.vstack([V, (V[a] + V[b]) / 2])
    run("body + a degenerate (zero-area) triangle", Vd, np.vstack([F, [[a, b, len(V)]]]), heads, tails)
    Vn = np.vstack([V, (V[a] + V[b]) / 2 + [0.05, 0, 0]])
    run("body + a fin on an edge (non-manifold)", Vn, np.vstack([F, [[a, b, len(V)]]]), heads, tails)
    table("Robustness (bones of the MakeHuman rig, stretched onto meshes that have none)",
          ["mesh", "vertices", "pieces (welded)", "s", "weights"], rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stride", type=int, default=8, help="mocap frames: every n-th (120 fps clips)")
    ap.add_argument("--no-blender", dest="blender", action="store_false")
    ap.add_argument("--speed", action="store_true", help="only the per-frame skinning cost (MakeHuman body)")
    ap.add_argument("--baseline", type=Path, default=None, help="with --speed: also time this checkout's skinners")
    args = ap.parse_args(argv)
    if args.blender and shutil.which("blender") is None:
        print("blender not found (apt-get install blender): Blender columns skipped")
        args.blender = False
    from nodes.rig import load_rig
    from nodes.skin.rig_weights import load_mesh
    print(f"# bench_skin — {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}\n\n{machine()}")
    rig = load_rig(REPO / "rigs" / "makehuman" / "rig.yaml")
    V, F = load_mesh(rig.mesh_path)
    mats, clips = mocap_poses(rig, args.stride)
    print(f"\nposes: {len(mats)} from CMU clips {', '.join(clips)} (every {args.stride}th frame)")
    if args.speed:
        from nodes.skin.rig_weights import rig_weights
        sw = rig_weights(rig, "heat")
        W = np.zeros((len(sw.vertices), rig.n_joints))
        np.add.at(W, (np.repeat(np.arange(len(sw.vertices)), sw.indices.shape[1]), sw.indices.ravel()),
                  sw.weights.ravel())
        bench_skinning(rig, [(sw.vertices, sw.faces, W)], mats, baseline=args.baseline)
        print(f"\nload average {os.getloadavg()[0]:.1f} after the run")
        return 0
    ours = bench_weights(args, rig, V, F, mats)
    V2, F2, ours2 = bench_50k(args, rig, V, F)
    bench_riggedfigure(args)
    bench_skinning(rig, [(V, F, ours), (V2, F2, ours2)], mats)
    bench_twist(rig, V, F, ours)
    bench_robustness(rig, V, F)
    return 0


if __name__ == "__main__":
    sys.exit(main())
