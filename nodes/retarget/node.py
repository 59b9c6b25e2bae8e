"""Retarget node: /skeleton (NiTE-15 joint positions) → /pose/raw (the rig's joint rotations).

Publishes ``/pose/raw`` (``messages.Pose``: local rotations in the rig's joint order, root
translation in the character frame, the source skeleton's stamp) and ``/rig`` (latched). Per-joint
flags: ``FLAG_INVALID_INPUT`` (NaN / inf / far / all-zero input), ``FLAG_LOW_CONFIDENCE``,
``FLAG_PREDICTED`` / ``FLAG_HELD`` (what was done about it), ``FLAG_CONSTRAINED`` (joint limit or
hand pushed out of the torso), ``FLAG_CONTACT`` (foot planted); the frame's ``flags`` is their
union. Skeletons of another joint set are dropped and counted (``dropped`` in /diagnostics).
"""

from __future__ import annotations

import math

import numpy as np

import messages as msg
from messages.joint_sets import NITE15, NITE15_JOINTS
from nodes.paths import resolve
from nodes.retarget import METHODS
from nodes.retarget.from_params import retargeter_from_params
from nodes.retarget.input_guard import POLICIES
from nodes.rig import load_rig
from nodes.runtime import Node, Parameter


class RetargetNode(Node):
    """Turns 15 joint positions into the joint rotations of a character rig (paper §2.1)."""

    parameters = [
        Parameter("rig", str, "rigs/makehuman/rig.yaml", description="rig file (rigs/*/rig.yaml)"),
        Parameter("method", str, "absolute", choices=METHODS,
                  description="absolute: per-frame, drift-free, twist from bend planes; "
                              "paper: the paper's incremental minimal rotations (eq. 1-2, drifts)"),
        Parameter("contact_fix", bool, True, description="keep planted feet from sliding"),
        Parameter("hand_constraint", bool, True, description="push hands out of the torso"),
        Parameter("joint_limits", bool, True, description="elbow/knee/neck limit cones"),
        Parameter("min_confidence", float, 0.5, range=(0.0, 1.0),
                  description="joints below this sensor confidence are treated as low-confidence"),
        Parameter("low_confidence", str, "follow", choices=POLICIES,
                  description="what to do with low-confidence joints: follow the sensor's value with "
                              "more smoothing, predict (constant velocity, then hold), hold, or use the "
                              "sensor's value (flagged either way)"),
        Parameter("camera_up", list, [], description="the up direction in the camera frame; [] = estimate it "
                  "(from /floor when published, else from the skeleton over time)"),
        Parameter("floor_height", str, "auto",
                  description="camera-frame height of the floor in metres, or auto (estimated from the feet)"),
    ]

    def setup(self) -> None:
        p = self.params
        self.rig = load_rig(resolve(p.rig, "rig file"))
        self.retargeter = retargeter_from_params(p, self.rig, f"node '{self.name}'")
        self.pub = self.publisher("/pose/raw", msg.Pose)
        self.rig_pub = self.publisher("/rig", msg.Rig, latched=True)
        self.rig_pub.publish(self.rig.to_message())
        self.subscribe("/skeleton", msg.Skeleton, self.on_skeleton, queue=100)
        # The floor: a measured one (/floor from depth) wins; else the retarget's own estimate from
        # the skeleton, published on /floor (source "skeleton", latched) until a measured one
        # appears, and always in /diagnostics ("floor"). A camera_up parameter fixes it.
        self.measured_floor = False
        self.floor_pub = None
        if self.retargeter.estimate_up:
            self.floor_pub = self.publisher("/floor", msg.FloorPlane, latched=True)
            self.subscribe("/floor", msg.FloorPlane, self.on_floor, queue="latest")
        self._published_up = None
        self.dropped = 0
        self.flagged = 0
        self.diagnostics_extra.update(rig=self.rig.name, method=p.method, dropped=0, flagged_frames=0)
        self.log.info("ready: rig %s (%d joints), method %s", self.rig.name, self.rig.n_joints, p.method)

    def on_skeleton(self, m: msg.Skeleton) -> None:
        if m.joint_set != NITE15 or m.positions.shape != (len(NITE15_JOINTS), 3):
            self.dropped += 1
            self.diagnostics_extra["dropped"] = self.dropped
            if self.dropped == 1 or self.dropped % 100 == 0:
                self.log.warning("dropped %d skeleton(s): joint set %r with %d joints; expected %s (%d joints)",
                                 self.dropped, m.joint_set, len(m.positions), NITE15, len(NITE15_JOINTS))
            return
        result = self.retargeter.step(m.positions, m.confidence, m.stamp, joint_flags=m.joint_flags)
        if result.flags & (msg.FLAG_INVALID_INPUT | msg.FLAG_HELD):
            self.flagged += 1
            self.diagnostics_extra["flagged_frames"] = self.flagged
        self.pub.publish(result.to_message(self.rig.name, m.stamp))
        if self.floor_pub is not None:
            self._report_floor(m.stamp)

    def on_floor(self, m: msg.FloorPlane) -> None:
        if m.source == "skeleton" or m.confidence <= 0:     # our own estimate, or no estimate yet
            return
        n = np.asarray(m.normal, dtype=np.float64)
        if not (np.isfinite(n).all() and np.linalg.norm(n) > 0.5 and math.isfinite(m.offset)):
            self.log.warning("ignored a /floor with normal %s, offset %s", n.tolist(), m.offset)
            return
        self.retargeter.set_floor(n, m.offset, source=m.source or "measured")
        self.measured_floor = True
        self._report_floor(m.stamp)

    def _report_floor(self, stamp: float) -> None:
        normal, offset, conf, source = self.retargeter.floor_plane
        tilt = float(np.degrees(np.arctan2(-normal[2], normal[1])))
        self.diagnostics_extra["floor"] = {"normal": [round(float(v), 4) for v in normal],
                                           "offset": None if not math.isfinite(offset) else round(offset, 4),
                                           "confidence": round(float(conf), 2), "source": source,
                                           "pitch_deg": round(tilt, 2)}
        if self.measured_floor or not math.isfinite(offset):
            return
        key = (tuple(np.round(normal, 4)), round(offset, 3))
        if key != self._published_up:              # latched: re-published when it changes
            self._published_up = key
            self.floor_pub.publish(msg.FloorPlane(normal=normal.astype(np.float32), offset=float(offset),
                                                  confidence=float(conf), source="skeleton", stamp=stamp))
