"""Biovision BVH motion files: parser, forward kinematics, and the CMU → NiTE-15 joint mapping.

Implements the BVH format as written by the CMU motion-capture database converters (Meredith &
Maddock, "Motion Capture File Formats Explained", 2001): a ``HIERARCHY`` of joints with offsets and
per-joint channel lists, then ``MOTION`` with one row of channel values per frame. Rotation
channels are Euler angles in degrees applied *intrinsically in the listed order* (``Zrotation
Yrotation Xrotation`` means ``R = Rz · Ry · Rx``); a joint's global transform is
``G_parent · T(offset + position channels) · R``.

The clips come in three naming styles, all handled by :func:`bvh_positions_nite15`
(:func:`rig_style` tells them apart by their joint names):

* the older CMU ASF style (subject 131): ``LeftShoulder`` is the upper arm, ``LeftHip`` the thigh;
* the standard CMU style (08_09, 09_01): ``LeftArm``, ``LeftForeArm``, ``LeftUpLeg``, ``LeftLeg`` …
* CMU motion retargeted to the 100-joint CC game rig (``CC_Base_L_Upperarm``, ``CC_Base_L_Thigh``
  …, root ``RL_BoneRoot`` or ``CC_Base_Hip``; ``cmu_ccrig/`` in the shared data).

Units are not written in a BVH file, so :func:`detect_unit_m` infers them from the body's size:
CMU units are inches / 0.45 ("× 0.05644 = metres"), the CC rig is in centimetres. In every style
the BVH frame is +y up; CMU's performer faces +z in the reference pose with their left along +x.
The camera placement below uses only the hips and the vertical, so it does not depend on which way
a clip starts.

Camera placement (documented because tests and the bag importer rely on it): the clip is turned
about the vertical so that, at its first performance frame, the performer faces the sensor, then
shifted so that the mean hip centre over the clip is 2.5 m in front of the sensor (camera +z) on
its axis (x = 0) and the floor (lowest joint of the clip) is 1.0 m below the sensor. The result is
in the canonical camera frame of :mod:`messages.joint_sets` (+y up, +z away from the sensor, +x to
the sensor's left). A rotation about +y is proper, so no mirroring happens: the performer's left
hand ends up at smaller x than the right.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from messages.joint_sets import J as NITE
from messages.joint_sets import NITE15_JOINTS
from nodes.errors import UserError

#: CMU database length unit in metres ("× 0.05644 = metres").
CMU_UNIT_M = 0.05644
#: Length units a BVH file may be written in (metres per file unit), for :func:`detect_unit_m`.
CANDIDATE_UNITS_M = {"m": 1.0, "CMU (in/0.45)": CMU_UNIT_M, "in": 0.0254, "cm": 0.01, "mm": 0.001}
#: Adult leg, hip joint to ankle (m): thigh + shin of the CMU subjects measure 0.79-0.86 m, the CC
#: rig's 0.975 m; a unit is accepted when it puts the leg within LEG_RANGE_M.
LEG_TYPICAL_M = 0.85
LEG_RANGE_M = (0.55, 1.25)
#: Where the performer stands, in the camera frame (metres).
PERFORMER_DISTANCE_M = 2.5
SENSOR_HEIGHT_M = 1.0

_ROT_AXES = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POS_AXES = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


@dataclass(frozen=True)
class BvhClip:
    """A parsed BVH file. Arrays are in file units and the file's own frame.

    ``joint_names``/``parents``/``offsets``/``channels`` describe the joints in file order
    (parents precede children). ``end_sites[j]`` is the offset of joint ``j``'s End Site if it
    has one. ``frames`` is (T, C) with the channels of all joints concatenated in file order;
    ``channel_index[j]`` is the slice of joint ``j``'s channels in a row.
    """

    path: Path
    joint_names: tuple[str, ...]
    parents: np.ndarray            # (J,) int, -1 for the root
    offsets: np.ndarray            # (J, 3) float64
    channels: tuple[tuple[str, ...], ...]
    channel_index: tuple[slice, ...]
    end_sites: dict[int, np.ndarray]
    frames: np.ndarray             # (T, C) float64
    frame_time: float
    unit_m: float = CMU_UNIT_M
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    def index(self, name: str) -> int:
        return self.joint_names.index(name)


def read_bvh(path: str | Path, unit_m: float | None = None) -> BvhClip:
    """Parse a BVH file. Raises :class:`UserError` naming the file and line on malformed input.

    ``unit_m`` (metres per file unit) is inferred by :func:`detect_unit_m` unless given."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise UserError(f"{path}: cannot read BVH file ({exc.strerror})") from None
    lines = text.splitlines()
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int] = []
    pending: int | None = None      # joint index whose '{' we expect, or -2 for an End Site
    in_end_site = False
    i = 0

    def fail(lineno: int, what: str) -> UserError:
        return UserError(f"{path}: line {lineno + 1}: {what}")

    while i < len(lines):
        tok = lines[i].split()
        if not tok:
            i += 1
            continue
        key = tok[0]
        if key == "HIERARCHY":
            pass
        elif key in ("ROOT", "JOINT"):
            if len(tok) < 2:
                raise fail(i, f"expected a joint name after {key}")
            if key == "JOINT" and not stack:
                raise fail(i, "JOINT outside of any ROOT")
            names.append(tok[1])
            parents.append(stack[-1] if stack else -1)
            offsets.append([0.0, 0.0, 0.0])
            channels.append(())
            pending = len(names) - 1
        elif key == "End":
            if not stack:
                raise fail(i, "End Site outside of any joint")
            pending = -2
        elif key == "{":
            if pending is None:
                raise fail(i, "unexpected '{'")
            if pending == -2:
                in_end_site = True
                stack.append(-2)
            else:
                stack.append(pending)
            pending = None
        elif key == "}":
            if not stack:
                raise fail(i, "unbalanced '}'")
            top = stack.pop()
            if top == -2:
                in_end_site = False
        elif key == "OFFSET":
            try:
                off = [float(v) for v in tok[1:4]]
            except ValueError:
                raise fail(i, "OFFSET: expected 3 numbers") from None
            if len(off) != 3 or not stack:
                raise fail(i, "OFFSET: expected 3 numbers inside a joint")
            if in_end_site:
                owner = next(s for s in reversed(stack) if s >= 0)
                end_sites[owner] = np.array(off)
            else:
                offsets[stack[-1]] = off
        elif key == "CHANNELS":
            if not stack or in_end_site:
                raise fail(i, "CHANNELS outside of a joint")
            try:
                n = int(tok[1])
            except (IndexError, ValueError):
                raise fail(i, "CHANNELS: expected a channel count") from None
            chans = tuple(tok[2:2 + n])
            bad = [c for c in chans if c not in _ROT_AXES and c not in _POS_AXES]
            if len(chans) != n or bad:
                raise fail(i, f"CHANNELS: expected {n} of X/Y/Z position/rotation, got {tok[2:]}")
            channels[stack[-1]] = chans
        elif key == "MOTION":
            break
        else:
            raise fail(i, f"unexpected token {key!r} (expected ROOT, JOINT, End Site, OFFSET, CHANNELS, "
                               "braces or MOTION)")
        i += 1
    if not names:
        raise UserError(f"{path}: no HIERARCHY with a ROOT joint")
    if stack:
        raise UserError(f"{path}: HIERARCHY: unbalanced braces at end of hierarchy")
    if i >= len(lines):
        raise UserError(f"{path}: no MOTION section")
    try:
        n_frames = int(lines[i + 1].split(":")[1])
        frame_time = float(lines[i + 2].split(":")[1])
    except (IndexError, ValueError):
        raise UserError(f"{path}: line {i + 2}: expected 'Frames: N' and 'Frame Time: S'") from None
    starts = np.cumsum([0] + [len(c) for c in channels])
    n_channels = int(starts[-1])
    rows = [ln for ln in lines[i + 3:] if ln.strip()]
    if len(rows) < n_frames:
        raise UserError(f"{path}: MOTION: header says {n_frames} frames, file has {len(rows)}")
    values = [r.split() for r in rows[:n_frames]]
    for k, row in enumerate(values):
        if len(row) != n_channels:
            raise UserError(f"{path}: line {i + 4 + k}: MOTION: expected {n_channels} values per frame, "
                            f"got {len(row)}")
    try:
        frames = np.array(values, dtype=np.float64).reshape(n_frames, n_channels)
    except ValueError:
        raise UserError(f"{path}: MOTION: non-numeric value in frame data") from None
    offsets_arr = np.array(offsets, dtype=np.float64)
    parents_arr = np.array(parents, dtype=np.int64)
    if unit_m is None:
        unit_m = detect_unit_m(path, tuple(names), parents_arr, offsets_arr)
    return BvhClip(
        path=path,
        joint_names=tuple(names),
        parents=parents_arr,
        offsets=offsets_arr,
        channels=tuple(channels),
        channel_index=tuple(slice(int(starts[j]), int(starts[j + 1])) for j in range(len(names))),
        end_sites=end_sites,
        frames=frames,
        frame_time=frame_time,
        unit_m=unit_m,
    )


def bvh_local_rotations(clip: BvhClip) -> np.ndarray:
    """(T, J, 3, 3) local rotation matrices of every joint in every frame."""
    T, nj = clip.n_frames, len(clip.joint_names)
    out = np.empty((T, nj, 3, 3))
    for j, (chans, sl) in enumerate(zip(clip.channels, clip.channel_index)):
        rot = [k for k, c in enumerate(chans) if c in _ROT_AXES]
        if not rot:
            out[:, j] = np.eye(3)
            continue
        seq = "".join(_ROT_AXES[chans[k]] for k in rot)
        vals = clip.frames[:, sl][:, rot]
        out[:, j] = Rotation.from_euler(seq, vals, degrees=True).as_matrix()
    return out


def bvh_forward_kinematics(clip: BvhClip) -> tuple[np.ndarray, np.ndarray]:
    """Global joint rotations (T, J, 3, 3) and positions (T, J, 3) in file units and frame."""
    key = "fk"
    if key in clip._cache:
        return clip._cache[key]
    local = bvh_local_rotations(clip)
    T, nj = local.shape[:2]
    g_rot = np.empty_like(local)
    g_pos = np.empty((T, nj, 3))
    for j in range(nj):
        trans = np.broadcast_to(clip.offsets[j], (T, 3)).copy()
        chans, sl = clip.channels[j], clip.channel_index[j]
        for k, c in enumerate(chans):
            if c in _POS_AXES:
                trans[:, _POS_AXES[c]] += clip.frames[:, sl.start + k]
        p = clip.parents[j]
        if p < 0:
            g_rot[:, j] = local[:, j]
            g_pos[:, j] = trans
        else:
            g_rot[:, j] = g_rot[:, p] @ local[:, j]
            g_pos[:, j] = g_pos[:, p] + np.einsum("tij,tj->ti", g_rot[:, p], trans)
    clip._cache[key] = (g_rot, g_pos)
    return g_rot, g_pos


def end_site_positions(clip: BvhClip, joint: int) -> np.ndarray:
    """(T, 3) position of ``joint``'s End Site, file units and frame."""
    g_rot, g_pos = bvh_forward_kinematics(clip)
    return g_pos[:, joint] + g_rot[:, joint] @ clip.end_sites[joint]


#: Naming styles: NiTE joint -> BVH joint whose position is that NiTE joint. What a Kinect/NiTE
#: sensor reports: SHOULDER at the head of the upper arm, HAND at the wrist, HIP at the hip joint,
#: FOOT at the ankle. Derived in :func:`_nite15_file_frame`: HEAD at the centre of the head (CMU:
#: the middle of Head and its End Site, the top of the head; CC rig: see ``_CC_EYES``), TORSO the
#: middle of NECK and the hip centre (as in real NiTE data), and the CC rig's NECK.
_RIG_STYLES: dict[str, dict[str, str]] = {
    "asf": {
        "NECK": "Neck", "HEAD": "Head",
        "L_SHOULDER": "LeftShoulder", "L_ELBOW": "LeftElbow", "L_HAND": "LeftWrist",
        "R_SHOULDER": "RightShoulder", "R_ELBOW": "RightElbow", "R_HAND": "RightWrist",
        "L_HIP": "LeftHip", "L_KNEE": "LeftKnee", "L_FOOT": "LeftAnkle",
        "R_HIP": "RightHip", "R_KNEE": "RightKnee", "R_FOOT": "RightAnkle",
    },
    "standard": {
        "NECK": "Neck1", "HEAD": "Head",
        "L_SHOULDER": "LeftArm", "L_ELBOW": "LeftForeArm", "L_HAND": "LeftHand",
        "R_SHOULDER": "RightArm", "R_ELBOW": "RightForeArm", "R_HAND": "RightHand",
        "L_HIP": "LeftUpLeg", "L_KNEE": "LeftLeg", "L_FOOT": "LeftFoot",
        "R_HIP": "RightUpLeg", "R_KNEE": "RightLeg", "R_FOOT": "RightFoot",
    },
    # The CC rig's neck chain starts 6 cm above the shoulders (CC_Base_NeckTwist01), so NECK is
    # built as NiTE builds it, the middle of the two shoulders (CAD-60's NiTE NECK is exactly that).
    "ccrig": {
        "HEAD": "CC_Base_Head",
        "L_SHOULDER": "CC_Base_L_Upperarm", "L_ELBOW": "CC_Base_L_Forearm", "L_HAND": "CC_Base_L_Hand",
        "R_SHOULDER": "CC_Base_R_Upperarm", "R_ELBOW": "CC_Base_R_Forearm", "R_HAND": "CC_Base_R_Hand",
        "L_HIP": "CC_Base_L_Thigh", "L_KNEE": "CC_Base_L_Calf", "L_FOOT": "CC_Base_L_Foot",
        "R_HIP": "CC_Base_R_Thigh", "R_KNEE": "CC_Base_R_Calf", "R_FOOT": "CC_Base_R_Foot",
    },
}
#: The CC rig's CC_Base_Head sits at the skull base and has no End Site. Its own +y runs up the
#: head and +z forward (the eyes are at y = z = 8.2 cm in its frame), so HEAD is put on that axis
#: at the height of the eyes: the middle of the skull, 8 cm above the skull base.
_CC_EYES = ("CC_Base_L_Eye", "CC_Base_R_Eye")
_STYLE_NEEDS = {"asf": (), "standard": (), "ccrig": _CC_EYES}
#: Detection order: the most specific names first.
_STYLE_ORDER = ("ccrig", "standard", "asf")


def rig_style(joint_names: tuple[str, ...]) -> str | None:
    """Which of :data:`_RIG_STYLES` a skeleton's joint names follow, or None."""
    names = set(joint_names)
    for style in _STYLE_ORDER:
        if names.issuperset(_RIG_STYLES[style].values()) and names.issuperset(_STYLE_NEEDS[style]):
            return style
    return None


def detect_unit_m(path: Path, joint_names: tuple[str, ...], parents: np.ndarray, offsets: np.ndarray) -> float:
    """Metres per file unit, from the size of the body: the unit of :data:`CANDIDATE_UNITS_M` that
    makes the legs (sum of the bone offsets from the hip joint down to the ankle, mean of both
    sides; rigid in BVH) closest to an adult's. A rig whose names are not known gets the CMU unit
    (the joint mapping then names what it expected)."""
    style = rig_style(joint_names)
    if style is None:
        return CMU_UNIT_M
    names = _RIG_STYLES[style]
    legs = []
    for side in ("L_", "R_"):
        hip, j = joint_names.index(names[side + "HIP"]), joint_names.index(names[side + "FOOT"])
        length = 0.0
        while j != hip and j >= 0:
            length += float(np.linalg.norm(offsets[j]))
            j = int(parents[j])
        if j == hip:
            legs.append(length)
    leg = float(np.mean(legs)) if legs else 0.0
    lo, hi = LEG_RANGE_M
    fits = {name: u for name, u in CANDIDATE_UNITS_M.items() if lo <= leg * u <= hi}
    if not fits:
        raise UserError(f"{path}: OFFSET: the legs (hip to ankle) measure {leg:.4g} file units; expected an "
                        f"adult's {lo}-{hi} m in one of {', '.join(CANDIDATE_UNITS_M)}")
    return min(fits.values(), key=lambda u: abs(np.log(leg * u / LEG_TYPICAL_M)))


def cmu_joint_map(clip: BvhClip) -> dict[str, int]:
    """NiTE joint name -> BVH joint index of the joints read as they are, for the clip's style."""
    style = rig_style(clip.joint_names)
    if style is None:
        need = sorted(set(_RIG_STYLES["standard"].values()))
        cc = sorted(set(_RIG_STYLES["ccrig"].values()))
        raise UserError(f"{clip.path}: joints: expected CMU joint names (e.g. {', '.join(need[:6])} …) or the "
                        f"CC rig's ({', '.join(cc[:3])} …), got {', '.join(clip.joint_names[:8])} …")
    return {nite: clip.index(bvh) for nite, bvh in _RIG_STYLES[style].items()}


def performance_start(clip: BvhClip) -> int:
    """Index of the first frame of the performance: 1 when frame 0 is a converter's reference
    pose (a jump from frame 0 to 1 far larger than any later frame-to-frame motion), else 0."""
    _, pos = bvh_forward_kinematics(clip)
    if clip.n_frames < 4:
        return 0
    rel = pos - pos[:, :1]
    step = np.linalg.norm(np.diff(rel, axis=0), axis=2).max(axis=1)   # (T-1,)
    later = np.percentile(step[1:], 99)
    return 1 if step[0] > 5 * later and step[0] * clip.unit_m > 0.05 else 0


def _nite15_file_frame(clip: BvhClip) -> np.ndarray:
    """(T, 15, 3) NiTE-15 positions in file units and file frame (all frames)."""
    g_rot, pos = bvh_forward_kinematics(clip)
    idx = cmu_joint_map(clip)
    out = np.empty((clip.n_frames, len(NITE15_JOINTS), 3))
    for name, j in idx.items():
        out[:, NITE[name]] = pos[:, j]
    head = idx["HEAD"]
    if "NECK" not in idx:
        out[:, NITE["NECK"]] = 0.5 * (out[:, NITE["L_SHOULDER"]] + out[:, NITE["R_SHOULDER"]])
    if rig_style(clip.joint_names) == "ccrig":
        eyes = 0.5 * sum(pos[:, clip.index(eye)] for eye in _CC_EYES)
        eye_height = (g_rot[0, head].T @ (eyes[0] - pos[0, head]))[1]   # rigid: any frame
        out[:, NITE["HEAD"]] = pos[:, head] + g_rot[:, head, :, 1] * eye_height
    elif head in clip.end_sites:
        out[:, NITE["HEAD"]] = 0.5 * (pos[:, head] + end_site_positions(clip, head))
    hip_centre = 0.5 * (out[:, NITE["L_HIP"]] + out[:, NITE["R_HIP"]])
    out[:, NITE["TORSO"]] = 0.5 * (hip_centre + out[:, NITE["NECK"]])
    return out


def camera_transform(clip: BvhClip) -> tuple[np.ndarray, np.ndarray, float]:
    """(R, t, s) such that ``p_camera = s · R @ p_file + t`` (metres, canonical camera frame)."""
    if "cam" in clip._cache:
        return clip._cache["cam"]
    _, pos = bvh_forward_kinematics(clip)
    nite = _nite15_file_frame(clip)
    start = performance_start(clip)
    left = nite[start, NITE["L_HIP"]] - nite[start, NITE["R_HIP"]]
    # Performer's forward = left × up; we want it to become camera -z (towards the sensor).
    fwd = np.cross(left, [0.0, 1.0, 0.0])
    heading = np.arctan2(fwd[0], fwd[2])          # angle of forward about +y from +z
    R = Rotation.from_euler("y", np.pi - heading).as_matrix()   # forward -> -z
    s = clip.unit_m
    perf = nite[start:]
    hip_centre = 0.5 * (perf[:, NITE["L_HIP"]] + perf[:, NITE["R_HIP"]]).mean(axis=0)
    floor = pos[start:, :, 1].min()
    c = s * R @ hip_centre
    t = np.array([-c[0], -SENSOR_HEIGHT_M - s * floor, PERFORMER_DISTANCE_M - c[2]])
    clip._cache["cam"] = (R, t, s)
    return R, t, s


def bvh_positions_nite15(clip: BvhClip, include_reference: bool = False) -> np.ndarray:
    """(T, 15, 3) float64 NiTE-15 joint positions in metres, canonical camera frame.

    Frames start at :func:`performance_start` unless ``include_reference``.
    """
    R, t, s = camera_transform(clip)
    start = 0 if include_reference else performance_start(clip)
    return s * _nite15_file_frame(clip)[start:] @ R.T + t


def bvh_global_rotations_camera(clip: BvhClip, include_reference: bool = False) -> np.ndarray:
    """(T, J, 3, 3) global rotations of every BVH joint expressed in the camera frame
    (``R_cam = R · G_file``), for twist ground truth; same frame range as the positions."""
    R, _, _ = camera_transform(clip)
    g_rot, _ = bvh_forward_kinematics(clip)
    start = 0 if include_reference else performance_start(clip)
    return np.einsum("ij,tkjl->tkil", R, g_rot[start:])


