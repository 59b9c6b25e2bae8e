"""Run inside Blender (``blender -b --factory-startup --python THIS -- MODE IN OUT.json [FRAMES]``).

Imports a file with Blender's own importer — MODE ``bvh`` (``import_anim.bvh``) or ``gltf``
(``import_scene.gltf``) — and writes what Blender made of it as JSON, in Blender's world frame
(Z up; both importers turn +Y-up files with forward -Z into it: file (x, y, z) -> (x, -z, y)):

* ``keyframes``: the frame number of every keyframe of the armature's action (from the fcurve
  with the most keys), and ``fps``;
* ``bones``: bone names; ``heads``: for every keyframe, every pose bone's head in world space
  (the joint position), evaluated by Blender at that keyframe's (possibly fractional) frame;
* gltf only: ``rest_vertices`` (the mesh as stored) and ``mesh``: {keyframe index: world-space
  vertices of the evaluated (armature-deformed) mesh} for the keyframe indices in FRAMES
  (comma separated).

Arrays are flat lists (the script needs nothing beyond Blender).
"""

import json
import sys
from array import array

import bpy
from mathutils import Vector

argv = sys.argv[sys.argv.index("--") + 1:]
mode, src, out = argv[0], argv[1], argv[2]
mesh_frames = [int(k) for k in argv[3].split(",")] if len(argv) > 3 and argv[3] else []

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 30
scene.render.fps_base = 1.0
if mode == "bvh":
    # Debian's Blender 3.4 BVH add-on opens the file with mode 'rU', which Python 3.11 removed;
    # 'r' reads the same text (universal newlines are the default)
    import builtins

    import io_anim_bvh.import_bvh as _bvh_module
    _bvh_module.open = lambda f, mode="r", *a, **k: builtins.open(f, mode.replace("U", ""), *a, **k)
    bpy.ops.import_anim.bvh(filepath=src, global_scale=1.0, rotate_mode="NATIVE", axis_forward="-Z",
                            axis_up="Y", use_fps_scale=False, update_scene_fps=False, frame_start=1)
else:
    # Debian's Blender 3.4 glTF add-on still uses numpy's aliases np.bool etc., which numpy 1.24
    # (Debian's python3-numpy) removed; they were the builtins
    import numpy

    for _alias in ("bool", "int", "float", "object"):
        if _alias not in numpy.__dict__:
            setattr(numpy, _alias, getattr(__import__("builtins"), _alias))
    bpy.ops.import_scene.gltf(filepath=src)

arm = next(o for o in scene.objects if o.type == "ARMATURE")
action = arm.animation_data.action
curve = max(action.fcurves, key=lambda c: len(c.keyframe_points))
keyframes = [kp.co[0] for kp in curve.keyframe_points]
bones = [pb.name for pb in arm.pose.bones]


def at(frame):
    whole = int(frame // 1)
    scene.frame_set(whole, subframe=frame - whole)
    return bpy.context.evaluated_depsgraph_get()


heads = []
mesh = {}
meshes = [o for o in scene.objects if o.type == "MESH"]
for k, f in enumerate(keyframes):
    dg = at(f)
    mw = arm.matrix_world
    heads.append([c for pb in arm.pose.bones for c in (mw @ pb.head)])
    if k in mesh_frames and meshes:
        ob = meshes[0].evaluated_get(dg)
        me = ob.to_mesh()
        co = array("f", [0.0]) * (3 * len(me.vertices))
        me.vertices.foreach_get("co", co)
        m = ob.matrix_world
        pts = []
        for i in range(len(me.vertices)):
            v = m @ Vector((co[3 * i], co[3 * i + 1], co[3 * i + 2]))
            pts += [v.x, v.y, v.z]
        mesh[str(k)] = pts
        ob.to_mesh_clear()

result = {"fps": scene.render.fps / scene.render.fps_base, "keyframes": keyframes, "bones": bones,
          "heads": heads, "mesh": mesh}
if meshes:
    src_mesh = meshes[0]
    co = array("f", [0.0]) * (3 * len(src_mesh.data.vertices))
    src_mesh.data.vertices.foreach_get("co", co)
    m = src_mesh.matrix_world
    rest = []
    for i in range(len(src_mesh.data.vertices)):
        v = m @ Vector((co[3 * i], co[3 * i + 1], co[3 * i + 2]))
        rest += [v.x, v.y, v.z]
    result["rest_vertices"] = rest
with open(out, "w") as fh:
    json.dump(result, fh)
print("BLENDER_EXPORT_OK", len(keyframes), "keyframes,", len(bones), "bones")
