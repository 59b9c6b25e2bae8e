"""depthpuppet messages -> Foxglove's own message schemas (protobuf), as plain functions.

Implements the mapping the ``foxglove`` node publishes live and ``bag export --foxglove`` writes to
MCAP, so that Foxglove (or Lichtblick) shows the graph with its stock panels. The schemas are
Foxglove's (https://docs.foxglove.dev/docs/visualization/message-schemas), protobuf-encoded; the
schema definitions come from the ``foxglove-sdk`` package (``foxglove.messages.*.get_schema()``).

======================  ==========================  ==============================================
Foxglove topic          schema                      from
======================  ==========================  ==============================================
``/skeleton`` (and any  ``foxglove.SceneUpdate``    ``Skeleton``: joints as spheres, NiTE bones as
other Skeleton topic)                               a line list, frame ``camera``
``/rig``                ``foxglove.SceneUpdate``    ``Rig`` + ``Pose`` (forward kinematics): joints
                                                    and bones, frame ``character``, drawn beside
``/mesh``               ``foxglove.SceneUpdate``    ``MeshTopology`` + ``MeshVertices``: one
                                                    indexed triangle list, frame ``character``
``/tf``                 ``foxglove.FrameTransforms`` ``world`` -> ``character`` -> ``camera``, and
                                                    every rig joint (``rig/<joint>``) from ``Pose``
``/depth``              ``foxglove.RawImage``       ``DepthImage`` (``16UC1``, millimetres)
``/depth/calibration``  ``foxglove.CameraCalibration`` its pinhole intrinsics
``/depth/points``       ``foxglove.PointCloud``     the depth back-projected (every 2nd pixel)
``/color``              ``foxglove.RawImage``       ``ColorImage`` (``rgb8``)
``/diagnostics``        JSON (schema below)         ``Diagnostics``, flattened for the Plot panel
======================  ==========================  ==============================================

Frames: ``world`` is z-up (Foxglove's and ROS's convention); ``character`` is the rig's frame (y up,
+z towards the sensor), turned a quarter turn about x into ``world``; ``camera`` is the sensor frame
(y up, z away from the camera), a half turn about y from ``character`` (the performer faces the
sensor, the character faces the viewer) and placed so the tracked skeleton stands beside the
character (:func:`camera_beside`). The character's floor (its lowest vertex in the first /mesh frame, else in
the rest pose) is world z = 0,
where Foxglove draws its grid.

The character mesh is the heavy message (13k vertices). A SceneUpdate entity always replaces the
previous one with the same id whole — the schema has no way to update only the vertices of a
triangle list — so every /mesh frame carries the indices again: 12 bytes per face on top of the
29 bytes per vertex (``Point3`` is three doubles). :class:`MeshSceneEncoder` therefore encodes the
indices once per topology and writes the per-frame vertices with numpy straight into protobuf's
wire format (each ``Point3`` is a fixed 29-byte record), and splices them into the small parts that
the SDK encodes (protobuf messages concatenate field by field, which is what makes this valid).
"""

from __future__ import annotations

import math

import numpy as np
from foxglove import Schema
from foxglove import messages as fm

import messages as msg
from nodes.rig.forward_kinematics import global_rotations_positions
from nodes.viewer.scene import CHARACTER, NITE15_BONES, RIG_SKELETON, SENSOR_SKELETON, SIDE_OFFSET, bone_segments

WORLD_FRAME = "world"
CHARACTER_FRAME = "character"
CAMERA_FRAME = "camera"
JOINT_FRAME_PREFIX = "rig/"

#: JSON schema of the /diagnostics channel (see :func:`diagnostics_json`)
DIAGNOSTICS_JSON_SCHEMA = {
    "title": "depthpuppet.Diagnostics",
    "description": "Periodic health report of one depthpuppet node, flattened for Foxglove's Plot panel: "
                   "e.g. /diagnostics{node==\"skin\"}.subscribed[:]{topic==\"/pose\"}.latency_ms_median",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "node": {"type": "string"}, "pid": {"type": "integer"}, "uptime": {"type": "number"},
        "cpu_s": {"type": "number"}, "rss_mb": {"type": "number"},
        "published": {"type": "array", "items": {"type": "object", "properties": {
            "topic": {"type": "string"}, "count": {"type": "integer"}, "rate_hz": {"type": "number"},
            "subscribers": {"type": "integer"}}}},
        "subscribed": {"type": "array", "items": {"type": "object", "properties": {
            "topic": {"type": "string"}, "count": {"type": "integer"}, "rate_hz": {"type": "number"},
            "missed": {"type": "integer"}, "rejected": {"type": "integer"},
            "latency_ms_median": {"type": "number"}, "latency_ms_p99": {"type": "number"},
            "hop_ms_median": {"type": "number"}, "hop_ms_p99": {"type": "number"}}}},
        "extra": {"type": "object", "description": "node-specific values (numbers flattened with '_')"},
    },
}

SKELETON_COLOURS = {"/skeleton": SENSOR_SKELETON, "/skeleton/filtered": (0.95, 0.85, 0.25)}
JOINT_SIZE = 0.05       # sphere diameter (m)
LINE_THICKNESS = 0.015  # m


def schema(name: str) -> Schema:
    """The SDK's protobuf schema of a Foxglove message type (``"SceneUpdate"``, ``"RawImage"``, …)."""
    return getattr(fm, name).get_schema()


def timestamp(stamp: float) -> fm.Timestamp:
    """Seconds since the epoch -> Foxglove Timestamp (NaN -> 0)."""
    if not math.isfinite(stamp):
        return fm.Timestamp(sec=0, nsec=0)
    return fm.Timestamp.from_epoch_secs(stamp)


def stamp_ns(stamp: float) -> int:
    return int(round(stamp * 1e9)) if math.isfinite(stamp) else 0


def _colour(rgb, a: float = 1.0) -> fm.Color:
    return fm.Color(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(a))


_IDENTITY = fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.0), orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


# ------------------------------------------------------------------ protobuf wire format helpers
def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _length_delimited(field: int, payload_len: int) -> bytes:
    """Tag and length of a length-delimited field (embedded message, bytes, packed repeated)."""
    return _varint(field << 3 | 2) + _varint(payload_len)


# Point3 inside a repeated message field: tag, length 27, then x, y, z as tagged doubles
_POINT3_RECORD = np.dtype([("tag", "u1"), ("len", "u1"), ("tx", "u1"), ("x", "<f8"), ("ty", "u1"), ("y", "<f8"),
                           ("tz", "u1"), ("z", "<f8")])
assert _POINT3_RECORD.itemsize == 29


def encode_points(field: int, points: np.ndarray) -> bytes:
    """A repeated ``foxglove.Point3`` field (number ``field``) holding (N, 3) ``points``, in protobuf
    wire format, vectorised (every record is 29 bytes: explicit zeros are valid protobuf)."""
    p = np.asarray(points)
    rec = np.empty(len(p), _POINT3_RECORD)
    rec["tag"] = field << 3 | 2
    rec["len"] = 27
    rec["tx"], rec["ty"], rec["tz"] = 0x09, 0x11, 0x19   # fields 1, 2, 3 of type double
    rec["x"], rec["y"], rec["z"] = p[:, 0], p[:, 1], p[:, 2]
    return rec.tobytes()


def encode_fixed32(field: int, values: np.ndarray) -> bytes:
    """A packed repeated fixed32 field."""
    data = np.ascontiguousarray(values, dtype="<u4").tobytes()
    return _length_delimited(field, len(data)) + data


def _scene_update(entities: list[bytes]) -> bytes:
    """SceneUpdate bytes from encoded SceneEntity messages (field 2, repeated)."""
    return b"".join(_length_delimited(2, len(e)) + e for e in entities)


# ------------------------------------------------------------------ skeletons and rig
def _stick_figure(points: np.ndarray, bones: np.ndarray, colour, *, alpha: np.ndarray | None = None,
                  entity_id: str, frame_id: str, stamp: float) -> fm.SceneEntity:
    """Joints as spheres and bones (index pairs) as one line list."""
    a = np.ones(len(points)) if alpha is None else alpha
    xyz = points.tolist()
    spheres = [fm.SpherePrimitive(pose=fm.Pose(position=fm.Vector3(x=x, y=y, z=z),
                                               orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                                  size=fm.Vector3(x=JOINT_SIZE, y=JOINT_SIZE, z=JOINT_SIZE),
                                  color=_colour(colour, ai))
               for (x, y, z), ai in zip(xyz, a.tolist())]
    line = fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineList, pose=_IDENTITY, thickness=LINE_THICKNESS,
                            scale_invariant=False, points=[fm.Point3(x=x, y=y, z=z) for x, y, z in xyz],
                            color=_colour(colour), indices=[int(i) for i in bones.reshape(-1)])
    return fm.SceneEntity(timestamp=timestamp(stamp), frame_id=frame_id, id=entity_id, frame_locked=True,
                          spheres=spheres, lines=[line])


def skeleton_scene(skeleton: msg.Skeleton, topic: str = "/skeleton") -> bytes:
    """SceneUpdate of a tracked skeleton in the camera frame: one sphere per joint (transparent in
    proportion to low confidence), the NiTE-15 bones as a line list. Entity id ``TOPIC/user``."""
    pts = np.asarray(skeleton.positions, dtype=np.float64)
    bones = NITE15_BONES if len(pts) == 15 else np.empty((0, 2), np.int32)
    alpha = 0.25 + 0.75 * np.clip(np.asarray(skeleton.confidence, dtype=np.float64), 0.0, 1.0)
    entity = _stick_figure(pts, bones, SKELETON_COLOURS.get(topic, SENSOR_SKELETON), alpha=alpha,
                           entity_id=f"{topic}/{skeleton.user_id}", frame_id=CAMERA_FRAME, stamp=skeleton.stamp)
    return fm.SceneUpdate(entities=[entity]).encode()


def rig_joint_positions(rig: msg.Rig, pose: msg.Pose) -> np.ndarray:
    """(J, 3) global joint positions of ``rig`` posed by ``pose`` (character frame)."""
    _, positions = global_rotations_positions(rig.parents, rig.rest_positions, pose.rotations, pose.root_translation)
    return positions


def rig_scene(rig: msg.Rig, pose: msg.Pose, side_offset: float = SIDE_OFFSET) -> bytes:
    """SceneUpdate of the posed rig (character frame), ``side_offset`` m to the character's right
    (the sensor skeleton stands on its left), as the Open3D viewer draws it."""
    positions = rig_joint_positions(rig, pose) - np.array([side_offset, 0.0, 0.0])
    entity = _stick_figure(positions, bone_segments(rig.parents), RIG_SKELETON, entity_id="rig",
                           frame_id=CHARACTER_FRAME, stamp=pose.stamp)
    return fm.SceneUpdate(entities=[entity]).encode()


# ------------------------------------------------------------------ frames
#: world (z up) <- character (y up): a quarter turn about x, (x, y, z, w)
CHARACTER_ROTATION_IN_WORLD = (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))
#: character <- camera: a half turn about y (camera x, z = character -x, -z)
CAMERA_ROTATION_IN_CHARACTER = (0.0, 1.0, 0.0, 0.0)


def camera_beside(skeleton: msg.Skeleton, side_offset: float = SIDE_OFFSET, floor_y: float = 0.0,
                  anchor=(0.0, 0.0)) -> tuple[float, float, float]:
    """Where to put the camera frame in the character frame so that this (first) skeleton stands
    ``side_offset`` m to the left of ``anchor`` (the character's rest root, x and z) with its lowest
    foot on the floor (``floor_y``): the sensor skeleton then walks beside the character, as the
    Open3D viewer draws it."""
    p = np.asarray(skeleton.positions, dtype=np.float64) * np.array([-1.0, 1.0, -1.0])   # half turn about y
    good = np.isfinite(p).all(axis=1)
    if len(p) == 15 and good[[9, 10, 13, 14]].all():
        pelvis, lowest = 0.5 * (p[9] + p[10]), min(p[13, 1], p[14, 1])
    elif good.any():
        pelvis, lowest = p[good].mean(axis=0), p[good, 1].min()
    else:
        raise ValueError("skeleton has no finite joint")
    return (float(anchor[0] + side_offset - pelvis[0]), float(floor_y - lowest), float(anchor[1] - pelvis[2]))


def _transform(parent: str, child: str, translation, rotation_xyzw, stamp: float) -> fm.FrameTransform:
    t, q = translation, rotation_xyzw
    return fm.FrameTransform(timestamp=timestamp(stamp), parent_frame_id=parent, child_frame_id=child,
                             translation=fm.Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                             rotation=fm.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def frame_transforms(stamp: float, camera_position=None, rig: msg.Rig | None = None,
                     pose: msg.Pose | None = None, floor_y: float = 0.0) -> bytes:
    """FrameTransforms: world -> character (the character's floor ``floor_y`` at world z = 0),
    character -> camera (when placed), and with a rig and a pose every joint as a child of its parent
    (``rig/<joint>``; the root's parent is ``character``).

    A joint's transform relative to its parent is exactly the Pose's local rotation and the rest bone
    offset (the rest pose has identity global rotations, see :mod:`nodes.rig.forward_kinematics`); the
    root is moved by ``root_translation``."""
    transforms = [_transform(WORLD_FRAME, CHARACTER_FRAME, (0.0, 0.0, -floor_y), CHARACTER_ROTATION_IN_WORLD, stamp)]
    if camera_position is not None:
        transforms.append(_transform(CHARACTER_FRAME, CAMERA_FRAME, camera_position, CAMERA_ROTATION_IN_CHARACTER, stamp))
    if rig is not None and pose is not None:
        parents = np.asarray(rig.parents)
        rest = np.asarray(rig.rest_positions, dtype=np.float64)
        offsets = rest - np.where(parents[:, None] >= 0, rest[np.maximum(parents, 0)], 0.0)
        offsets[parents < 0] += np.asarray(pose.root_translation, dtype=np.float64)
        q = np.asarray(pose.rotations, dtype=np.float64)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        names = rig.joint_names
        for j, (par, off, (w, x, y, z)) in enumerate(zip(parents.tolist(), offsets.tolist(), q.tolist())):
            parent = CHARACTER_FRAME if par < 0 else JOINT_FRAME_PREFIX + names[par]
            transforms.append(_transform(parent, JOINT_FRAME_PREFIX + names[j], off, (x, y, z, w), pose.stamp))
    return fm.FrameTransforms(transforms=transforms).encode()


# ------------------------------------------------------------------ the character mesh
class MeshSceneEncoder:
    """Encodes /mesh frames of one topology as SceneUpdate messages (entity ``character``, frame
    ``character``): the triangle indices and colour are encoded once, the vertices per frame."""

    def __init__(self, topology: msg.MeshTopology, colour=CHARACTER) -> None:
        faces = np.asarray(topology.faces)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"faces must be (F, 3), got {faces.shape}")
        self.vertex_count = len(topology.rest_vertices)
        if len(faces) and (faces.min() < 0 or faces.max() >= self.vertex_count):
            raise ValueError(f"face indices outside 0..{self.vertex_count - 1}")
        self.face_count = len(faces)
        self.rig = topology.rig
        # TriangleListPrimitive fields 1 (pose) and 3 (colour) by the SDK, 5 (indices) packed here
        self._head = fm.TriangleListPrimitive(pose=_IDENTITY, color=_colour(colour)).encode()
        self._indices = encode_fixed32(5, faces.reshape(-1))

    def encode(self, vertices: np.ndarray, stamp: float) -> bytes:
        v = np.asarray(vertices)
        if v.shape != (self.vertex_count, 3):
            raise ValueError(f"expected ({self.vertex_count}, 3) vertices for this topology, got {v.shape}")
        points = encode_points(2, v)
        triangle_len = len(self._head) + len(points) + len(self._indices)
        entity_head = fm.SceneEntity(timestamp=timestamp(stamp), frame_id=CHARACTER_FRAME, id="character",
                                     frame_locked=True).encode()
        entity_len = len(entity_head) + len(_length_delimited(12, triangle_len)) + triangle_len
        return b"".join((_length_delimited(2, entity_len), entity_head, _length_delimited(12, triangle_len),
                         self._head, points, self._indices))


# ------------------------------------------------------------------ images
def depth_image(depth: msg.DepthImage) -> bytes:
    """RawImage ``16UC1`` (millimetres, 0 = no reading) of a depth frame; the pixels are copied once,
    into the message."""
    d = np.ascontiguousarray(depth.depth, dtype="<u2")
    h, w = d.shape
    head = fm.RawImage(timestamp=timestamp(depth.stamp), frame_id=depth.frame_id or CAMERA_FRAME, width=w, height=h,
                       encoding="16UC1", step=2 * w).encode()
    return b"".join((head, _length_delimited(6, d.nbytes), memoryview(d).cast("B")))


_XYZ_FIELDS = [fm.PackedElementField(name=n, offset=4 * i, type=fm.PackedElementFieldNumericType.Float32)
               for i, n in enumerate("xyz")]


def depth_points(depth: msg.DepthImage, stride: int = 2) -> bytes:
    """PointCloud (x, y, z float32, camera frame) of every ``stride``-th pixel with a reading,
    back-projected through the pinhole intrinsics in the sensor's convention (+x to the sensor's left,
    +y up, +z away: ``x = -(u - cx) z / fx``, ``y = -(v - cy) z / fy``, see nodes/sensor/device.py).
    The tracked skeleton is in the same frame, so Foxglove draws it inside the performer's points."""
    d = np.asarray(depth.depth)[::stride, ::stride]
    v, u = np.nonzero(d)
    z = d[v, u].astype(np.float32) * np.float32(1e-3)
    u = (u * stride).astype(np.float32)
    v = (v * stride).astype(np.float32)
    xyz = np.empty((len(z), 3), np.float32)
    xyz[:, 0] = -(u - np.float32(depth.cx)) * z / np.float32(depth.fx)
    xyz[:, 1] = -(v - np.float32(depth.cy)) * z / np.float32(depth.fy)
    xyz[:, 2] = z
    head = fm.PointCloud(timestamp=timestamp(depth.stamp), frame_id=depth.frame_id or CAMERA_FRAME, pose=_IDENTITY,
                         point_stride=12, fields=_XYZ_FIELDS).encode()
    data = xyz.astype("<f4", copy=False).tobytes()
    return b"".join((head, _length_delimited(6, len(data)), data))


def color_image(color: msg.ColorImage) -> bytes:
    """RawImage ``rgb8`` of a colour frame."""
    rgb = np.ascontiguousarray(color.rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    head = fm.RawImage(timestamp=timestamp(color.stamp), frame_id=color.frame_id or CAMERA_FRAME, width=w, height=h,
                       encoding="rgb8", step=3 * w).encode()
    return b"".join((head, _length_delimited(6, rgb.nbytes), memoryview(rgb).cast("B")))


def camera_calibration(depth: msg.DepthImage) -> bytes:
    """CameraCalibration (pinhole, no distortion) of a depth frame's intrinsics."""
    h, w = depth.depth.shape
    fx, fy, cx, cy = float(depth.fx), float(depth.fy), float(depth.cx), float(depth.cy)
    return fm.CameraCalibration(
        timestamp=timestamp(depth.stamp), frame_id=depth.frame_id or CAMERA_FRAME, width=w, height=h,
        distortion_model="plumb_bob", D=[0.0] * 5, K=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    ).encode()


# ------------------------------------------------------------------ diagnostics
def _flatten(prefix: str, value, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}_{k}" if prefix else str(k), v, out)
    elif isinstance(value, (bool, int, float, str)) or value is None:
        out[prefix] = value


def diagnostics_json(d: msg.Diagnostics) -> dict:
    """A Diagnostics report as JSON for the Plot panel: topics as array items (``topic`` field)
    instead of object keys (a message path cannot name a key with slashes), latencies flattened
    (``latency_ms_median``), node-specific values under ``extra``."""
    stats = dict(d.stats or {})
    published = [{"topic": t, **_flat(s)} for t, s in (stats.pop("published", {}) or {}).items()]
    subscribed = [{"topic": t, **_flat(s)} for t, s in (stats.pop("subscribed", {}) or {}).items()]
    out = {"timestamp": {"sec": int(d.stamp) if math.isfinite(d.stamp) else 0,
                         "nsec": int((d.stamp % 1) * 1e9) if math.isfinite(d.stamp) else 0},
           "node": d.node, "pid": d.pid, "uptime": d.uptime,
           "cpu_s": stats.pop("cpu_s", None), "rss_mb": stats.pop("rss_mb", None),
           "published": published, "subscribed": subscribed, "extra": _flat(stats)}
    return out


def _flat(value) -> dict:
    out: dict = {}
    _flatten("", value if isinstance(value, dict) else {}, out)
    return out

