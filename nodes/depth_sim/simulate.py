"""The depth simulator end to end: a clip, a body, a Kinect v1 on a tripod -> frames.

    from nodes.depth_sim import KinectV1, simulate_clip
    cam = KinectV1.create("320x240", height=1.0, pitch_deg=3.0)
    for f in simulate_clip("../shared/data/mocap/cmu/08_09.bvh", "rigs/riggedfigure/rig.yaml", cam, seed=7):
        f.stamp, f.depth, f.labels, f.truth      # s, (H,W) uint16 mm, (H,W) uint8, (15,3) m camera frame

:class:`Simulator` holds the prepared pieces (body, :class:`~.motion.Motion`, camera, room,
sensor artifacts) and renders any frame by index — frame ``i`` always gets the random generator
``default_rng([seed, i])``, so a frame is reproducible on its own, whatever was rendered before.
Placement: the clip's mean pelvis stands ``distance`` metres in front of the camera, on its
axis, feet on the floor (:mod:`.body`); its slow travel is kept within ``play_area`` metres of
that spot (:mod:`.play_area`; 0 or None: as captured); the back wall is ``wall_gap`` metres
behind it (and at least 0.5 m behind every joint of the clip).

``truth`` is the *body's own* 15 joints (its rig landmarks, ``rig.yaml``) in the camera frame of
:mod:`messages.joint_sets` — the body's joint definition, which sits a few cm from where a
tracker puts its joints (calibrate a per-joint offset before scoring).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from messages.joint_sets import J as NITE
from nodes.errors import UserError

from .body import Body
from .camera import KinectV1
from .motion import Motion, load_motion
from .play_area import treadmill_offsets
from .render import Artifacts, Room, render_frame

DEFAULT_BODY = "rigs/makehuman/rig.yaml"
#: Where the performer stands by default: a Kinect v1 (45.6° vertical field) 1 m high, pitched 3°
#: down, sees a 1.8 m person from head to feet between ≈ 2.3 and 3.5 m.
DEFAULT_DISTANCE_M = 2.8
#: Half-size of the play area (m) the clip's slow travel is kept in (:mod:`.play_area`).
DEFAULT_PLAY_AREA_M = 0.5
TREADMILL_WINDOW_S = 1.0


@dataclass
class SimFrame:
    index: int
    stamp: float                 # s from the start of the clip
    depth: np.ndarray            # (H, W) uint16 mm, 0 = no reading
    labels: np.ndarray           # (H, W) uint8, body_parts.LEGEND
    truth: np.ndarray            # (15, 3) float64 NiTE-15 joints, metres, camera frame
    truth_world: np.ndarray      # (15, 3) float64, world frame (floor y = 0)
    vertices: np.ndarray         # (V, 3) float32 posed mesh, world frame
    timings_ms: dict = field(default_factory=dict)


class Simulator:
    """A body performing a motion in front of a camera; :meth:`frame` renders frame ``i``."""

    def __init__(self, motion: Motion | str | Path, body: Body | str | Path = DEFAULT_BODY,
                 camera: KinectV1 | None = None, *, seed: int = 0, resolution: str = "320x240",
                 rate: float = 30.0, distance: float = DEFAULT_DISTANCE_M, wall_gap: float | None = 1.5,
                 play_area: float | None = DEFAULT_PLAY_AREA_M, artifacts: Artifacts = Artifacts(),
                 floor: bool = True):
        if not (np.isfinite(distance) and 0.5 <= distance <= 10.0):
            raise UserError(f"distance: expected 0.5..10 m, got {distance!r}")
        if play_area is not None and not (np.isfinite(play_area) and 0.0 <= play_area <= 20.0):
            raise UserError(f"play_area: expected 0..20 m (0 or none: off), got {play_area!r}")
        if wall_gap is not None and not (np.isfinite(wall_gap) and 0.2 <= wall_gap <= 20.0):
            raise UserError(f"wall_gap: expected 0.2..20 m (or none), got {wall_gap!r}")
        self.body = body if isinstance(body, Body) else Body(body)
        self.motion = motion if isinstance(motion, Motion) else load_motion(motion, self.body.rig, rate)
        self.camera = camera if camera is not None else KinectV1.create(resolution)
        self.seed = int(seed)
        self.distance = float(distance)
        self.wall_gap = wall_gap
        self.artifacts = artifacts
        m = self.motion
        # centre the clip: its mean pelvis at (0, distance) on the floor
        R0, t0 = self.body.world_transform((0.0, 0.0, 0.0))
        joints = self.body.joints(m.rotations, m.root_translation) @ R0.T + t0
        pelvis = 0.5 * (joints[:, NITE["L_HIP"]] + joints[:, NITE["R_HIP"]]).mean(axis=0)
        self.transform = self.body.world_transform((-pelvis[0], 0.0, self.distance - pelvis[2]))
        R, t = self.transform
        self.truth_world = self.body.joints(m.rotations, m.root_translation) @ R.T + t
        self.offsets = np.zeros((len(m), 3))
        if play_area:
            track = 0.5 * (self.truth_world[:, NITE["L_HIP"]] + self.truth_world[:, NITE["R_HIP"]])[:, [0, 2]]
            window = int(round(TREADMILL_WINDOW_S / max(float(np.median(np.diff(m.stamps))), 1e-3))) if len(m) > 1 else 1
            self.offsets[:, [0, 2]] = treadmill_offsets(track, np.array([0.0, self.distance]),
                                                        np.array([play_area, play_area]), window)
            self.truth_world = self.truth_world + self.offsets[:, None, :]
        # the wall stands wall_gap behind the performer's mean position, and behind every joint
        # of the clip by at least half a metre (a walk crosses the room)
        wall = None if wall_gap is None else max(self.distance + wall_gap, float(self.truth_world[..., 2].max()) + 0.5)
        self.room = Room(floor=floor, wall=wall)

    def __len__(self) -> int:
        return len(self.motion)

    @property
    def stamps(self) -> np.ndarray:
        return self.motion.stamps

    def floor_plane(self) -> tuple[np.ndarray, float]:
        """The true floor in the camera frame (unit normal, d with n·p + d = 0)."""
        return self.camera.floor_plane()

    def frame(self, i: int, seed_offset: int = 0) -> SimFrame:
        m, cam = self.motion, self.camera
        t0 = time.perf_counter()
        posed = self.body.to_world(self.body.pose(m.rotations[i], m.root_translation[i]), self.transform)
        if self.offsets[i].any():
            posed.vertices += self.offsets[i].astype(np.float32)
        t1 = time.perf_counter()
        rng = np.random.default_rng([self.seed, seed_offset, i])
        stages: dict = {}
        depth, labels = render_frame(posed.vertices, self.body.faces, self.body.face_labels, cam, rng,
                                     room=self.room, artifacts=self.artifacts, face_dropout=self.body.face_dropout,
                                     timings=stages, cull_back_faces=self.body.closed)
        t2 = time.perf_counter()
        truth_w = self.truth_world[i]
        return SimFrame(i, float(m.stamps[i]), depth, labels, cam.to_camera(truth_w), truth_w, posed.vertices,
                        {"skin": (t1 - t0) * 1e3, **stages, "render": (t2 - t1) * 1e3, "total": (t2 - t0) * 1e3})

    def __iter__(self) -> Iterator[SimFrame]:
        for i in range(len(self)):
            yield self.frame(i)


def simulate_clip(clip: str | Path | Motion, body: str | Path | Body = DEFAULT_BODY, camera: KinectV1 | None = None,
                  seed: int = 0, resolution: str = "320x240", **options) -> Iterator[SimFrame]:
    """Render every frame of ``clip`` (BVH, or a bag with /pose or /skeleton) performed by
    ``body`` (rig yaml) through ``camera`` (default: a :class:`KinectV1` at ``resolution``).
    ``options``: ``rate``, ``distance``, ``wall_gap``, ``play_area``, ``artifacts``, ``floor`` of
    :class:`Simulator`."""
    yield from Simulator(clip, body, camera, seed=seed, resolution=resolution, **options)
