"""The message types of the depthpuppet graph — the one place they are declared.

Bump a type's ``version`` whenever its fields change; decoders reject other versions.
Quaternions are unit quaternions in **w, x, y, z** order (scipy's ``Rotation.as_quat`` is x, y, z, w:
use ``scalar_first=True``). Units are metres and seconds everywhere inside the graph.
"""

from __future__ import annotations

from .spec import Array, Scalar, declare

# Per-joint flags in Pose.joint_flags and frame flags in Pose.flags (bit masks).
FLAG_PREDICTED = 1      # value predicted (joint missing, low confidence or frame rejected)
FLAG_OUTLIER = 2        # the input for this joint/frame was rejected as an outlier
FLAG_HELD = 4           # value held from the last good frame
FLAG_CONSTRAINED = 8    # changed by a constraint (joint limit, body collision)
FLAG_LOW_CONFIDENCE = 16  # the sensor's confidence was below threshold
FLAG_CONTACT = 32       # foot joint planted on the floor (contact fix active)
FLAG_INVALID_INPUT = 64  # the input was malformed (NaN, non-unit quaternion, time backwards, …)
FLAG_GAP = 128          # one or more input frames were missing before this one

DepthImage = declare("DepthImage", 1, [
    Array("depth", "uint16", ("H", "W"), doc="depth in millimetres, 0 = no reading"),
    Scalar("fx", "float", doc="focal length in pixels"),
    Scalar("fy", "float"),
    Scalar("cx", "float", doc="principal point in pixels"),
    Scalar("cy", "float"),
    Scalar("frame_id", "str", "camera"),
], doc="A depth frame from the sensor (pinhole intrinsics).")

ColorImage = declare("ColorImage", 1, [
    Array("rgb", "uint8", ("H", "W", 3)),
    Scalar("fx", "float"),
    Scalar("fy", "float"),
    Scalar("cx", "float"),
    Scalar("cy", "float"),
    Scalar("frame_id", "str", "camera"),
], doc="A colour frame from the sensor.")

Skeleton = declare("Skeleton", 2, [
    Scalar("joint_set", "str", "nite15", doc="see messages.joint_sets"),
    Scalar("user_id", "int", 0),
    Array("positions", "float32", ("N", 3), doc="metres, camera frame (messages.joint_sets)"),
    Array("confidence", "float32", ("N",), doc="0..1 per joint"),
    Array("joint_flags", "uint8", ("N",), optional=True,
          doc="FLAG_* per joint: what a filter did (rejected = FLAG_OUTLIER, FLAG_PREDICTED, "
              "FLAG_LOW_CONFIDENCE); absent = nothing (sensors, importers). v2; v1 had no flags"),
], doc="Joint positions of one tracked user.")

FrameLabel = declare("FrameLabel", 1, [
    Scalar("kind", "str", doc="ok | swap | snap | garbage | … (what a sensor model did to the frame)"),
    Array("joints", "int32", ("K",), doc="indices of the joints affected"),
], doc="Ground-truth label of a simulated sensor frame; its stamp equals the Skeleton's.")

FloorPlane = declare("FloorPlane", 1, [
    Array("normal", "float32", (3,), doc="unit up direction (floor normal), camera frame"),
    Scalar("offset", "float", doc="d in normal·p + d = 0 for points p on the floor, metres"),
    Scalar("confidence", "float", 0.0, doc="0..1; 0 = no estimate yet"),
    Scalar("source", "str", "", doc="depth | skeleton | parameter: what the estimate came from"),
    Scalar("frame_id", "str", "camera"),
], doc="The floor plane in the camera frame (latched on /floor; re-published when it changes).")

LabelImage = declare("LabelImage", 1, [
    Array("labels", "uint8", ("H", "W"), doc="class index per pixel, aligned with the DepthImage of the same stamp"),
    Scalar("legend", "str_list", doc="class name of each index (e.g. none, floor, wall, head, torso, …)"),
    Scalar("frame_id", "str", "camera"),
], doc="Per-pixel labels of a depth frame (the depth simulator's body parts, on /depth/labels).")

Pose = declare("Pose", 1, [
    Scalar("rig", "str"),
    Array("rotations", "float32", ("J", 4), doc="local joint rotations, unit quaternions w,x,y,z"),
    Array("root_translation", "float32", (3,), doc="metres, character frame"),
    Array("joint_flags", "uint8", ("J",), doc="FLAG_* per joint"),
    Scalar("flags", "int", 0, doc="FLAG_* for the whole frame"),
], doc="Joint rotations of a rig, in the rig's joint order.")

Rig = declare("Rig", 1, [
    Scalar("name", "str"),
    Scalar("joint_names", "str_list"),
    Array("parents", "int32", ("J",), doc="parent index, -1 for the root"),
    Array("rest_positions", "float32", ("J", 3), doc="global rest positions, metres, character frame"),
], doc="A character's skeleton (latched).")

MeshTopology = declare("MeshTopology", 1, [
    Scalar("rig", "str"),
    Array("faces", "int32", ("F", 3)),
    Array("rest_vertices", "float32", ("V", 3), doc="metres, character frame"),
], doc="A character mesh's triangles and rest shape (latched).")

MeshVertices = declare("MeshVertices", 1, [
    Array("vertices", "float32", ("V", 3), doc="deformed vertices, metres, character frame"),
    Array("normals", "float32", ("V", 3), optional=True, doc="unit vertex normals"),
], doc="One deformed mesh frame; stamp is the source sensor frame's.")

Diagnostics = declare("Diagnostics", 1, [
    Scalar("node", "str"),
    Scalar("pid", "int"),
    Scalar("uptime", "float", doc="seconds"),
    Scalar("stats", "json", doc=(
        "{'published': {topic: {count, rate_hz}}, 'subscribed': {topic: {count, rate_hz, missed, "
        "rejected, latency_ms: {median, p99}}}, …}")),
], doc="Periodic health report of one node (on /diagnostics).")

#: Every declared type by name.
TYPES = {cls.spec.name: cls for cls in (
    DepthImage, ColorImage, Skeleton, FrameLabel, FloorPlane, LabelImage, Pose, Rig, MeshTopology, MeshVertices, Diagnostics)}
