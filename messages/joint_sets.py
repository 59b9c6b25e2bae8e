"""Joint sets a Skeleton message can carry, and the canonical one.

The canonical set is OpenNI/NiTE's 15 joints, in NiTE's own order (NiTE2 ``nite::JointType``).
Every producer of ``/skeleton`` (sensor, importers, trackers) publishes this set; datasets with
20 joints (Kinect SDK v1) are mapped to it by the importers.

Coordinate frame of ``Skeleton.positions`` (the *camera frame*): metres, right-handed, origin at
the sensor, **+y up, +z away from the sensor (depth), +x to the sensor's left** — the Kinect SDK's
camera space. A performer facing the camera has their *right* hand on the sensor's left, so
``x(R_HAND) > x(L_HAND)``. ``L_`` and ``R_`` always name the performer's own left and right.
"""

from __future__ import annotations

NITE15 = "nite15"

NITE15_JOINTS: tuple[str, ...] = (
    "HEAD", "NECK",
    "L_SHOULDER", "R_SHOULDER",
    "L_ELBOW", "R_ELBOW",
    "L_HAND", "R_HAND",
    "TORSO",
    "L_HIP", "R_HIP",
    "L_KNEE", "R_KNEE",
    "L_FOOT", "R_FOOT",
)

#: Index of each canonical joint by name.
J = {name: i for i, name in enumerate(NITE15_JOINTS)}

#: Bones of the canonical set as (parent, child) index pairs; TORSO is the root.
NITE15_BONES: tuple[tuple[int, int], ...] = (
    (J["TORSO"], J["NECK"]), (J["NECK"], J["HEAD"]),
    (J["NECK"], J["L_SHOULDER"]), (J["L_SHOULDER"], J["L_ELBOW"]), (J["L_ELBOW"], J["L_HAND"]),
    (J["NECK"], J["R_SHOULDER"]), (J["R_SHOULDER"], J["R_ELBOW"]), (J["R_ELBOW"], J["R_HAND"]),
    (J["TORSO"], J["L_HIP"]), (J["L_HIP"], J["L_KNEE"]), (J["L_KNEE"], J["L_FOOT"]),
    (J["TORSO"], J["R_HIP"]), (J["R_HIP"], J["R_KNEE"]), (J["R_KNEE"], J["R_FOOT"]),
)

#: Joint index of each joint's mirror image (left <-> right), for swap detection and tests.
NITE15_MIRROR: tuple[int, ...] = tuple(
    J[n.replace("L_", "#").replace("R_", "L_").replace("#", "R_")] for n in NITE15_JOINTS
)

JOINT_SETS: dict[str, tuple[str, ...]] = {NITE15: NITE15_JOINTS}
