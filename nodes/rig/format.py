"""The rig file format (``rigs/<character>/rig.yaml``): dataclass, YAML loader and validation.

A rig is a character's skeleton in *its own* frame (the character frame), plus how the sensor's
15 joints drive it. See ``rigs/README.md`` for the file format; the pose convention (local
rotations relative to the rest pose, rest frames aligned with the character frame) is documented
in :mod:`nodes.rig.forward_kinematics`.

Every validation failure raises :class:`~nodes.errors.UserError` with one line naming the
file, the field and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from messages.joint_sets import NITE15_JOINTS
from nodes.rig.forward_kinematics import inverse_bind_matrices
from nodes.errors import UserError

UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001}
AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0),
        "+z": (0, 0, 1), "-z": (0, 0, -1)}

#: Sensor points a rig may refer to: the NiTE-15 joints plus PELVIS, the midpoint of the hips.
SENSOR_POINTS: tuple[str, ...] = NITE15_JOINTS + ("PELVIS",)

#: Sensor bones every rig must map (the root's pelvis frame, the chest and the four limbs).
REQUIRED_DRIVES: tuple[tuple[str, str], ...] = (
    ("R_HIP", "L_HIP"), ("TORSO", "NECK"),
    ("L_SHOULDER", "L_ELBOW"), ("L_ELBOW", "L_HAND"), ("R_SHOULDER", "R_ELBOW"), ("R_ELBOW", "R_HAND"),
    ("L_HIP", "L_KNEE"), ("L_KNEE", "L_FOOT"), ("R_HIP", "R_KNEE"), ("R_KNEE", "R_FOOT"),
)
#: Optional sensor bones (a rig without them lets those joints follow their parents).
OPTIONAL_DRIVES: tuple[tuple[str, str], ...] = (
    ("PELVIS", "TORSO"), ("NECK", "HEAD"), ("NECK", "L_SHOULDER"), ("NECK", "R_SHOULDER"),
)

MIN_BONE_M = 1e-3


@dataclass(frozen=True)
class Landmark:
    """Where a sensor point sits on the rig: a rest position rigidly attached to a joint."""

    joint: int               # the joint that carries the point (a joint's head: its parent)
    position: np.ndarray     # (3,) metres, rest, character frame
    named: int = -1          # the joint named in the file (the one whose head it is, for heads)


@dataclass(frozen=True)
class Rig:
    """A character skeleton (joints parents-first) and its sensor mapping. Lengths in metres."""

    name: str
    path: Path
    joint_names: tuple[str, ...]
    parents: np.ndarray              # (J,) int64, -1 for the root
    rest_positions: np.ndarray       # (J, 3) float64 joint heads, global, character frame
    rest_tails: np.ndarray           # (J, 3) float64 bone ends (for bone-heat weights, drawing)
    up: np.ndarray                   # (3,) unit vector, character frame
    forward: np.ndarray              # (3,) unit vector the character faces
    mesh_path: Path | None
    drive: dict[str, tuple[str, str]]          # rig joint -> (from, to) sensor points
    landmarks: dict[str, Landmark]             # sensor point -> where it sits on the rig
    limits_deg: dict[str, float] = field(default_factory=dict)   # joint -> cone half-angle
    artist_weights: Path | None = None
    artist_weights_format: str | None = None
    artist_bones: dict[str, tuple[str, ...]] = field(default_factory=dict)  # rig joint -> source bones
    source: str = ""
    mesh_scale: float = 1.0          # metres per mesh unit (the file's ``units``, or ``mesh_units``)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def root(self) -> int:
        return int(np.flatnonzero(self.parents < 0)[0])

    @property
    def left(self) -> np.ndarray:
        """The character's own left: ``up × forward`` (right-handed frame left, up, forward)."""
        v = np.cross(self.up, self.forward)
        return v / np.linalg.norm(v)

    @property
    def inverse_bind(self) -> np.ndarray:
        """(J, 4, 4) inverse bind matrices (translations by ``-rest_positions``)."""
        return inverse_bind_matrices(self.rest_positions)

    def index(self, name: str) -> int:
        return self.joint_names.index(name)

    def children(self, j: int) -> list[int]:
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def leg_length(self, side: str = "L") -> float:
        """Hip → knee → foot length of the rig's landmarks (metres)."""
        pts = [self.landmarks[f"{side}_{n}"].position for n in ("HIP", "KNEE", "FOOT")]
        return float(np.linalg.norm(pts[1] - pts[0]) + np.linalg.norm(pts[2] - pts[1]))

    def to_message(self):
        import messages as msg
        return msg.Rig(name=self.name, joint_names=list(self.joint_names),
                       parents=self.parents.astype(np.int32),
                       rest_positions=self.rest_positions.astype(np.float32))


# --------------------------------------------------------------------------------------------
# Loading and validation


class _Reader:
    """Field access with one-line errors naming the file and field."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, field_name: str, expected: str) -> UserError:
        return UserError(f"{self.path}: field '{field_name}': {expected}")

    def vec3(self, value: Any, field_name: str) -> np.ndarray:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != (3,) or not np.isfinite(arr).all():
            raise self.error(field_name, f"expected 3 finite numbers, got {value!r}")
        return arr

    def axis(self, value: Any, field_name: str) -> np.ndarray:
        if isinstance(value, str):
            if value not in AXES:
                raise self.error(field_name, f"expected one of {', '.join(AXES)} or 3 numbers, got {value!r}")
            return np.array(AXES[value], dtype=np.float64)
        v = self.vec3(value, field_name)
        n = np.linalg.norm(v)
        if n < 1e-9:
            raise self.error(field_name, "expected a non-zero direction")
        return v / n


def load_rig(path: str | Path) -> Rig:
    """Read and validate a rig YAML file (see ``rigs/README.md``)."""
    path = Path(path)
    r = _Reader(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise UserError(f"{path}: cannot read rig file ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark else ""
        raise UserError(f"{path}: {where}invalid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(doc, dict):
        raise UserError(f"{path}: expected a mapping with fields name, joints, drive, landmarks")
    base = path.parent

    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise r.error("name", "expected a non-empty string")
    units = doc.get("units", "m")
    scale = _unit_scale(units, "units", r)
    up = r.axis(doc.get("up", "+y"), "up")
    forward = r.axis(doc.get("forward", "+z"), "forward")
    if abs(float(up @ forward)) > 1e-6:
        raise r.error("forward", "expected a direction perpendicular to 'up'")

    if doc.get("sensor", "nite15") != "nite15":
        raise r.error("sensor", f"expected nite15 (the canonical joint set), got {doc.get('sensor')!r}")
    joints = doc.get("joints")
    if not isinstance(joints, list) or not joints:
        raise r.error("joints", "expected a non-empty list of {name, parent, head}")
    names: list[str] = []
    parent_names: list[str | None] = []
    heads, tails = [], []
    for i, jd in enumerate(joints):
        if not isinstance(jd, dict):
            raise r.error(f"joints[{i}]", "expected a mapping with name, parent, head")
        jn = jd.get("name")
        if not isinstance(jn, str) or not jn:
            raise r.error(f"joints[{i}].name", "expected a non-empty string")
        if jn in names:
            raise r.error(f"joints[{i}].name", f"duplicate joint name {jn!r}")
        pn = jd.get("parent")
        if pn is not None and not isinstance(pn, str):
            raise r.error(f"joints[{i}].parent", f"expected a joint name or null, got {pn!r}")
        names.append(jn)
        parent_names.append(pn)
        heads.append(r.vec3(jd.get("head"), f"joints[{i}].head") * scale)
        tails.append(None if jd.get("tail") is None else r.vec3(jd["tail"], f"joints[{i}].tail") * scale)
    for i, pn in enumerate(parent_names):
        if pn is not None and pn not in names:
            raise r.error(f"joints[{i}].parent", f"unknown joint {pn!r} (joint {names[i]!r})")
    roots = [n for n, p in zip(names, parent_names) if p is None]
    order = _parents_first(names, parent_names, r)
    if len(roots) != 1:
        raise r.error("joints", f"expected exactly one root (parent: null), got {len(roots)}: {roots}")

    names = [names[i] for i in order]
    parent_names = [parent_names[i] for i in order]
    heads = [heads[i] for i in order]
    tails = [tails[i] for i in order]
    src_index = {names[k]: order[k] for k in range(len(order))}
    parents = np.array([-1 if p is None else names.index(p) for p in parent_names], dtype=np.int64)
    heads_arr = np.array(heads)
    tails_arr = np.empty_like(heads_arr)
    for j in range(len(names)):
        if tails[j] is None:
            kids = np.flatnonzero(parents == j)
            if len(kids) == 0:
                raise r.error(f"joints[{src_index[names[j]]}].tail", f"required for leaf joint {names[j]!r}")
            tails_arr[j] = heads_arr[kids].mean(axis=0)
        else:
            tails_arr[j] = tails[j]
        if np.linalg.norm(tails_arr[j] - heads_arr[j]) < MIN_BONE_M:
            raise r.error(f"joints[{src_index[names[j]]}]",
                          f"zero-length bone {names[j]!r} (head and tail closer than 1 mm)")

    landmarks = _read_landmarks(doc.get("landmarks"), names, parents, heads_arr, tails_arr, scale, r)
    drive = _read_drive(doc.get("drive"), names, parents, landmarks, heads_arr, r)

    limits = doc.get("limits") or {}
    if not isinstance(limits, dict):
        raise r.error("limits", "expected a mapping joint: half-angle in degrees")
    limits_deg = {}
    for jn, deg in limits.items():
        if jn not in names:
            raise r.error(f"limits.{jn}", "unknown joint")
        if not isinstance(deg, (int, float)) or not 0 < deg <= 180:
            raise r.error(f"limits.{jn}", f"expected a half-angle in degrees in (0, 180], got {deg!r}")
        limits_deg[jn] = float(deg)

    mesh_path = None
    if doc.get("mesh") is not None:
        if not isinstance(doc["mesh"], str):
            raise r.error("mesh", "expected a path relative to the rig file")
        mesh_path = (base / doc["mesh"]).resolve()
        if not mesh_path.is_file():
            raise r.error("mesh", f"file not found: {mesh_path}")
    mesh_scale = _unit_scale(doc.get("mesh_units", units), "mesh_units", r)
    artist_weights = artist_format = None
    aw = doc.get("artist_weights")
    if aw is not None:
        if not isinstance(aw, dict) or not isinstance(aw.get("file"), str):
            raise r.error("artist_weights", "expected {file: PATH, format: mhw|gltf}")
        artist_weights = (base / aw["file"]).resolve()
        artist_format = aw.get("format")
        if not artist_weights.is_file():
            raise r.error("artist_weights.file", f"file not found: {artist_weights}")
    artist_bones = {}
    for jn, bones in (doc.get("artist_bones") or {}).items():
        if jn not in names:
            raise r.error(f"artist_bones.{jn}", "unknown joint")
        if not isinstance(bones, list) or not all(isinstance(b, str) for b in bones):
            raise r.error(f"artist_bones.{jn}", "expected a list of source bone names")
        artist_bones[jn] = tuple(bones)

    return Rig(name=name, path=path, joint_names=tuple(names), parents=parents,
               rest_positions=heads_arr, rest_tails=tails_arr, up=up, forward=forward,
               mesh_path=mesh_path, drive=drive, landmarks=landmarks, limits_deg=limits_deg,
               artist_weights=artist_weights, artist_weights_format=artist_format,
               artist_bones=artist_bones, source=str(doc.get("source", "")), mesh_scale=mesh_scale)


def _unit_scale(value, field_name: str, r: _Reader) -> float:
    """A length unit (m, dm, cm, mm) or a positive number of metres per unit."""
    if isinstance(value, str) and value in UNITS:
        return UNITS[value]
    if isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < 1e6:
        return float(value)
    raise r.error(field_name, f"expected one of {', '.join(UNITS)} or metres per unit (a positive number), got {value!r}")


def _parents_first(names, parent_names, r: _Reader) -> list[int]:
    """Indices in an order where parents precede children; a cycle is an error."""
    idx = {n: i for i, n in enumerate(names)}
    state = [0] * len(names)     # 0 new, 1 visiting, 2 done
    order: list[int] = []
    for start in range(len(names)):
        chain = []
        j = start
        while j is not None and state[j] == 0:
            state[j] = 1
            chain.append(j)
            p = parent_names[j]
            j = None if p is None else idx[p]
        if j is not None and state[j] == 1:
            cyc = chain[chain.index(j):] + [j]
            raise r.error("joints", "parent cycle " + " -> ".join(names[k] for k in cyc))
        for k in reversed(chain):
            state[k] = 2
            order.append(k)
    return order


def _read_landmarks(value, names, parents, heads, tails, scale, r: _Reader) -> dict[str, Landmark]:
    """Sensor point -> rest position and the joint that carries it. A joint's *head* is carried by
    its parent (the parent's transform places it); a point along a bone or given by position is
    carried by the named joint. PELVIS defaults to the midpoint of L_HIP and R_HIP."""
    if not isinstance(value, dict):
        raise r.error("landmarks", "expected a mapping sensor joint: rig joint or {joint, at|position}")
    out: dict[str, Landmark] = {}
    for point, spec in value.items():
        if point not in SENSOR_POINTS:
            raise r.error(f"landmarks.{point}", f"unknown sensor joint (expected one of {', '.join(SENSOR_POINTS)})")
        if isinstance(spec, str):
            spec = {"joint": spec}
        if not isinstance(spec, dict) or spec.get("joint") not in names:
            raise r.error(f"landmarks.{point}", f"expected a rig joint name or {{joint, at|position}}, got {spec!r}")
        j = names.index(spec["joint"])
        if "position" in spec:
            out[point] = Landmark(j, r.vec3(spec["position"], f"landmarks.{point}.position") * scale, j)
            continue
        at = spec.get("at", 0.0)
        if not isinstance(at, (int, float)) or not 0.0 <= at <= 1.0:
            raise r.error(f"landmarks.{point}.at", f"expected a fraction 0..1 along the bone, got {at!r}")
        carrier = j if (at > 0 or parents[j] < 0) else int(parents[j])
        out[point] = Landmark(carrier, heads[j] + float(at) * (tails[j] - heads[j]), j)
    if "PELVIS" not in out and "L_HIP" in out and "R_HIP" in out:
        if out["L_HIP"].joint != out["R_HIP"].joint:
            raise r.error("landmarks.PELVIS", "expected a landmark (L_HIP and R_HIP are carried by different joints)")
        out["PELVIS"] = Landmark(out["L_HIP"].joint, 0.5 * (out["L_HIP"].position + out["R_HIP"].position))
    return out


def _read_drive(value, names, parents, landmarks, heads, r: _Reader) -> dict[str, tuple[str, str]]:
    if not isinstance(value, dict):
        raise r.error("drive", "expected a mapping rig joint: [from, to] sensor joints")
    drive: dict[str, tuple[str, str]] = {}
    by_bone: dict[tuple[str, str], str] = {}
    driven: set[int] = set()
    for jn, bone in value.items():
        if jn not in names:
            raise r.error(f"drive.{jn}", "unknown rig joint")
        if (not isinstance(bone, list) or len(bone) != 2
                or not all(isinstance(b, str) and b in SENSOR_POINTS for b in bone)):
            raise r.error(f"drive.{jn}", f"expected [from, to] sensor joints ({', '.join(SENSOR_POINTS)}), got {bone!r}")
        key = (bone[0], bone[1])
        if key not in REQUIRED_DRIVES and key not in OPTIONAL_DRIVES:
            raise r.error(f"drive.{jn}", f"sensor bone {key[0]}->{key[1]} is not one the retarget knows")
        if key in by_bone:
            raise r.error(f"drive.{jn}", f"sensor bone {key[0]}->{key[1]} already drives {by_bone[key]!r}")
        for pt in key:
            if pt not in landmarks:
                raise r.error("landmarks", f"sensor joint {pt} (used by drive.{jn}) has no landmark")
        drive[jn] = key
        by_bone[key] = jn
        driven.add(names.index(jn))
    for key in REQUIRED_DRIVES:
        if key not in by_bone:
            raise r.error("drive", f"required sensor bone {key[0]}->{key[1]} drives no rig joint")
    root = int(np.flatnonzero(parents < 0)[0])
    if drive.get(names[root]) != ("R_HIP", "L_HIP"):
        raise r.error("drive", f"the root joint {names[root]!r} must be driven by [R_HIP, L_HIP] (pelvis frame)")

    def ancestors(j):
        out = []
        while j >= 0:
            out.append(j)
            j = int(parents[j])
        return out

    # A driven bone turns rigidly what lies between it and the next driven bone: its 'to' landmark
    # must be carried by it or by a non-driven descendant, its 'from' landmark by its parent.
    for jn, (a, b) in drive.items():
        j = names.index(jn)
        if j == root:
            continue
        tb = landmarks[b].joint
        chain = ancestors(tb)
        if j not in chain or any(k in driven for k in chain[:chain.index(j)]):
            raise r.error(f"landmarks.{b}", f"expected a point moved by {jn!r} and by no other driven joint "
                          f"(is carried by {names[tb]!r})")
        if landmarks[a].joint != parents[j]:
            raise r.error(f"landmarks.{a}", f"expected a point carried by {names[parents[j]]!r}, the parent of "
                          f"{jn!r} (is carried by {names[landmarks[a].joint]!r})")
        if np.linalg.norm(landmarks[b].position - heads[j]) < MIN_BONE_M:
            raise r.error(f"drive.{jn}", f"zero-length bone: landmark {b} sits on the head of {jn!r}")
    return drive
