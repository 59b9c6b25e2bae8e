"""Mapping of 20-joint Kinect SDK v1 skeletons (UTKinect, MSR Action3D) to the canonical NiTE-15 set.

The canonical set and frame are in :mod:`messages.joint_sets`. The mapping, joint by joint:

============  ===========================================================================
NiTE-15       from the Kinect SDK v1 20-joint set
============  ===========================================================================
HEAD          HEAD
NECK          SHOULDER_CENTER
L/R_SHOULDER  SHOULDER_L / SHOULDER_R
L/R_ELBOW     ELBOW_L / ELBOW_R
L/R_HAND      HAND_L / HAND_R (default) or WRIST_L / WRIST_R (``hand="wrist"``)
TORSO         midpoint of SHOULDER_CENTER and the midpoint of HIP_L and HIP_R
L/R_HIP       HIP_L / HIP_R
L/R_KNEE      KNEE_L / KNEE_R
L/R_FOOT      ANKLE_L / ANKLE_R (default) or FOOT_L / FOOT_R (``foot="foot"``)
============  ===========================================================================

Why: in the real NiTE data of CAD-60, TORSO lies within 2 mm (median) of the midpoint of NECK and
the hip midpoint, so it is built the same way here rather than taken from the SDK's SPINE (which
sits just above HIP_CENTER). NiTE's elbow→hand (0.26 m in CAD-60) lies between the SDK's
elbow→wrist (0.22–0.23 m) and elbow→hand (0.29–0.31 m) in UTKinect; HAND is the default because it
is the same anatomical landmark (the hand's centre). NiTE's knee→foot (0.38 m) is nearer the SDK's
knee→ankle (0.34–0.36 m) than knee→foot (0.38–0.42 m, a joint that jitters on the floor), so FOOT
is taken from ANKLE. A derived joint's confidence is the smallest of its sources'.

Both datasets already use the canonical handedness: the joints they label R are at larger x, and
the R limb is the one that acts in one-handed/one-footed actions (MSR's subjects were told to use
their right arm or leg; UTKinect's throws) — checked in ``tests/bag/test_importers.py``.
"""

from __future__ import annotations

import numpy as np

from messages.joint_sets import NITE15_JOINTS

#: Kinect SDK v1 ``NUI_SKELETON_POSITION_INDEX`` order (also UTKinect's column order).
SDK20_JOINTS: tuple[str, ...] = (
    "HIP_CENTER", "SPINE", "SHOULDER_CENTER", "HEAD",
    "SHOULDER_L", "ELBOW_L", "WRIST_L", "HAND_L",
    "SHOULDER_R", "ELBOW_R", "WRIST_R", "HAND_R",
    "HIP_L", "KNEE_L", "ANKLE_L", "FOOT_L",
    "HIP_R", "KNEE_R", "ANKLE_R", "FOOT_R",
)

#: MSR Action3D's joint order, as SDK names (its "NECK" is the SDK's SHOULDER_CENTER).
MSR20_JOINTS: tuple[str, ...] = (
    "SHOULDER_L", "SHOULDER_R", "SHOULDER_CENTER", "SPINE", "HIP_L", "HIP_R", "HIP_CENTER",
    "ELBOW_L", "ELBOW_R", "WRIST_L", "WRIST_R", "HAND_L", "HAND_R", "KNEE_L", "KNEE_R",
    "ANKLE_L", "ANKLE_R", "FOOT_L", "FOOT_R", "HEAD",
)

_S = {n: i for i, n in enumerate(SDK20_JOINTS)}

#: Index permutation taking MSR order to SDK order: ``sdk = msr[:, MSR_TO_SDK]``.
MSR_TO_SDK = np.array([MSR20_JOINTS.index(n) for n in SDK20_JOINTS])


def _direct_sources(hand: str, foot: str) -> dict[str, str]:
    if hand not in ("hand", "wrist"):
        raise ValueError(f"hand: expected 'hand' or 'wrist', got {hand!r}")
    if foot not in ("ankle", "foot"):
        raise ValueError(f"foot: expected 'ankle' or 'foot', got {foot!r}")
    h, f = hand.upper(), foot.upper()
    return {
        "HEAD": "HEAD", "NECK": "SHOULDER_CENTER",
        "L_SHOULDER": "SHOULDER_L", "R_SHOULDER": "SHOULDER_R",
        "L_ELBOW": "ELBOW_L", "R_ELBOW": "ELBOW_R",
        "L_HAND": f"{h}_L", "R_HAND": f"{h}_R",
        "L_HIP": "HIP_L", "R_HIP": "HIP_R",
        "L_KNEE": "KNEE_L", "R_KNEE": "KNEE_R",
        "L_FOOT": f"{f}_L", "R_FOOT": f"{f}_R",
    }


def sdk20_to_nite15(positions: np.ndarray, confidence: np.ndarray | None = None, *,
                    hand: str = "hand", foot: str = "ankle") -> tuple[np.ndarray, np.ndarray]:
    """Map (T, 20, 3) Kinect SDK v1 joints (SDK order) to (T, 15, 3) NiTE-15 and (T, 15) confidence.

    Units and frame are kept (the caller converts). ``confidence`` defaults to ones.
    """
    P = np.asarray(positions, dtype=np.float64)
    C = np.ones(P.shape[:2]) if confidence is None else np.asarray(confidence, dtype=np.float64)
    src = _direct_sources(hand, foot)
    out = np.empty(P.shape[:-2] + (15, 3))
    conf = np.empty(P.shape[:-2] + (15,))
    for j, name in enumerate(NITE15_JOINTS):
        if name == "TORSO":
            parts = [_S["SHOULDER_CENTER"], _S["HIP_L"], _S["HIP_R"]]
            out[..., j, :] = 0.5 * P[..., parts[0], :] + 0.25 * (P[..., parts[1], :] + P[..., parts[2], :])
            conf[..., j] = C[..., parts].min(axis=-1)
        else:
            out[..., j, :] = P[..., _S[src[name]], :]
            conf[..., j] = C[..., _S[src[name]]]
    return out, conf
