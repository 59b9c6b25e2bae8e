"""NiTE2 skeletons → canonical ``Skeleton`` messages: library discovery, user selection, joint
conversion (NiTE2 ``nite::UserTracker``, through the ``openni.nite2`` bindings).

NiTE2 is proprietary and discontinued; it is used when the user has it. It is found through
``NITE2_REDIST64`` (or ``NITE2_REDIST``), the folder of its ``Redist`` directory holding
``libNiTE2.so`` and the ``NiTE2`` data folder. NiTE2 reads that data folder relative to the
*working directory* when a user tracker is created, so the tracker is created with the working
directory switched to wherever the data is found (the current directory first, else the Redist
folder) and switched back at once.

Coordinates. NiTE2 reports joints in millimetres in OpenNI2's "world" frame of its depth stream:
+y up, +z away from the sensor, +x towards the right of the depth *image*. NiTE2 is designed for a
mirrored depth stream (the image shown like a mirror), where image-right is the sensor's left and
joint names match the performer's own sides: that is exactly the canonical frame (Kinect SDK camera
space). With mirroring off, image-right is the sensor's right and NiTE2, still fitting a mirror
image, names each side after its mirror twin (the classic "left hand is my right hand" effect of
openni_tracker). :func:`to_canonical` therefore keeps mirrored data as it is, and for non-mirrored
data negates x *and* swaps left/right names; both give the performer's true skeleton, with
``x(R_HAND) > x(L_HAND)`` for a performer facing the sensor.

Confidences: NiTE2's per-joint ``positionConfidence`` is 0 (not tracked), 0.5 (inferred) or 1
(tracked); it is passed through, clipped to [0, 1] (NaN → 0). Joints of confidence 0 keep NiTE2's
position (often stale); consumers must weigh by confidence.
"""

from __future__ import annotations

import contextlib
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from messages.joint_sets import NITE15_JOINTS, NITE15_MIRROR
from nodes.errors import UserError

from . import library
from .device import Frame, Sensor, copy_frame

LIBRARY_NAME = "libNiTE2.so"
DATA_FOLDER = "NiTE2"
ENV_VARS = ("NITE2_REDIST64", "NITE2_REDIST")

#: NiTE2 ``nite::JointType`` value → canonical joint name (NiTE's own names, shortened).
NITE_JOINT_NAMES = {
    0: "HEAD", 1: "NECK", 2: "L_SHOULDER", 3: "R_SHOULDER", 4: "L_ELBOW", 5: "R_ELBOW",
    6: "L_HAND", 7: "R_HAND", 8: "TORSO", 9: "L_HIP", 10: "R_HIP", 11: "L_KNEE", 12: "R_KNEE",
    13: "L_FOOT", 14: "R_FOOT",
}
#: canonical index of each NiTE joint index
NITE_TO_CANONICAL = np.array([NITE15_JOINTS.index(NITE_JOINT_NAMES[i]) for i in range(15)])

#: A user closer than the current one by more than this takes over (mm): no flicker between two
#: people at about the same distance.
SWITCH_MARGIN_MM = 250.0

_cwd_lock = threading.Lock()


@dataclass(frozen=True)
class NiteInstall:
    redist: Path       # folder with libNiTE2.so
    data_parent: Path  # folder that contains the NiTE2 data folder


def find_install(environ: dict | None = None, cwd: Path | None = None) -> tuple[NiteInstall | None, str]:
    """Where NiTE2 is, or (None, why it is not usable)."""
    environ = os.environ if environ is None else environ
    cwd = Path.cwd() if cwd is None else cwd
    var = next((v for v in ENV_VARS if environ.get(v)), None)
    if var is None:
        return None, f"NiTE2 not found ({' / '.join(ENV_VARS)} not set)"
    redist = Path(environ[var])
    if not (redist / LIBRARY_NAME).is_file():
        return None, f"NiTE2 not found: {var}={redist} has no {LIBRARY_NAME}"
    for parent in (cwd, redist):
        if (parent / DATA_FOLDER).is_dir():
            return NiteInstall(redist, parent), ""
    return None, (f"NiTE2 data folder '{DATA_FOLDER}' not found in the working directory ({cwd}) "
                  f"nor in {var}={redist}")


def nite2_module() -> ModuleType:
    """The ``openni.nite2`` bindings module (replaced by a stand-in in tests)."""
    from openni import nite2
    return nite2


@contextlib.contextmanager
def working_directory(path: Path):
    with _cwd_lock:
        before = os.getcwd()
        os.chdir(path)
        try:
            yield
        finally:
            os.chdir(before)


def to_canonical(positions_mm: np.ndarray, confidences: np.ndarray, mirrored: bool) -> tuple[np.ndarray, np.ndarray]:
    """NiTE2 joints (15×3 mm and 15 confidences, NiTE joint order) → canonical positions (15×3
    float32 metres, camera frame) and confidences (15 float32 in [0, 1]); see the module docstring."""
    p = np.asarray(positions_mm, np.float64)[np.argsort(NITE_TO_CANONICAL)] * 1e-3
    c = np.asarray(confidences, np.float64)[np.argsort(NITE_TO_CANONICAL)]
    if not mirrored:
        p = p[list(NITE15_MIRROR)] * np.array([-1.0, 1.0, 1.0])
        c = c[list(NITE15_MIRROR)]
    c = np.clip(np.nan_to_num(c, nan=0.0), 0.0, 1.0)
    return p.astype(np.float32), c.astype(np.float32)


def select_user(candidates: list[tuple[int, float]], current: int | None,
                margin: float = SWITCH_MARGIN_MM) -> int | None:
    """The user to publish among tracked ``(user id, distance mm)``: the nearest, but the current
    one stays while no other is nearer by more than ``margin``."""
    valid = [(uid, z) for uid, z in candidates if z > 0 and np.isfinite(z)]
    if not valid:
        return None
    nearest_id, nearest_z = min(valid, key=lambda c: c[1])
    for uid, z in valid:
        if uid == current and z <= nearest_z + margin:
            return current
    return nearest_id


def joints_of(user) -> tuple[np.ndarray, np.ndarray]:
    """(15×3 positions mm, 15 confidences) in NiTE joint order from a bindings ``UserData``."""
    joints = user.skeleton.joints
    pos = np.empty((15, 3))
    conf = np.empty(15)
    for i in range(15):
        j = joints[i]
        k = int(j.jointType)
        pos[k] = (j.position.x, j.position.y, j.position.z)
        conf[k] = j.positionConfidence
    return pos, conf


@dataclass
class SkeletonItem:
    user_id: int
    positions: np.ndarray
    confidence: np.ndarray
    timestamp_us: int


class NiteSource:
    """A :class:`~nodes.sensor.reader.Source` reading NiTE2 user-tracker frames: each gives the
    depth frame and, when a user is tracked, the skeleton of the selected user."""

    def __init__(self, sensor: Sensor, nite2: ModuleType, install: NiteInstall, log) -> None:
        self.sensor, self.nite2, self.install, self.log = sensor, nite2, install, log
        self.tracker = None
        self.listener = None
        self.ready = threading.Event()
        self.current: int | None = None
        self.mirrored = False
        self.is_file = sensor.is_file

    def open(self) -> None:
        if self.sensor.is_file and self.sensor.rate <= 0:
            # OpenNI2's manual playback speed advances only when someone reads the stream, and NiTE2
            # reads only when told a frame is ready: it would wait forever.
            self.log.warning("with NiTE2, a recording plays at its recorded speed (rate 0 is not possible)")
            self.sensor.rate = 1.0
        self.sensor.open(start_depth=False)
        nite2 = self.nite2
        try:
            nite2.initialize(str(self.install.redist))
            with working_directory(self.install.data_parent):
                self.tracker = nite2.UserTracker(self.sensor.device)
        except Exception as e:
            self.sensor.close()
            raise UserError(f"NiTE2 ({self.install.redist}): cannot create a user tracker: {e}") from None
        # NiTE2 shares the device's depth sensor with our (unstarted) stream: same mirroring.
        self.mirrored = self.sensor.mirror["depth"] = self.sensor.mirrored_now("depth")
        ready = self.ready

        class _Listener(nite2.UserTrackerListener):
            def on_ready_for_next_frame(self) -> None:
                ready.set()

        self.listener = _Listener(self.tracker)

    def read(self, timeout: float) -> list:
        items: list = []
        if self.sensor.streams:  # colour, if asked for
            items.extend(self.sensor.read(0.0))
        if not self.ready.wait(timeout):
            return items
        self.ready.clear()
        ni = library.openni2()
        frame = self.tracker.read_frame()
        try:
            ni.c_api.oniFrameAddRef(frame.pDepthFrame)  # the bindings' VideoFrame releases one reference
            vf = frame.get_depth_frame()
            try:
                depth = copy_frame(vf, "depth", flip=self.mirrored)
                stamp_us, index = int(vf.timestamp), int(vf.frameIndex)
            finally:
                vf.close()
            items.append(Frame("depth", depth, stamp_us, index, self.sensor.intrinsics["depth"]))
            self.sensor.last_index["depth"] = index
            skeleton = self._skeleton(frame, stamp_us)
        finally:
            frame.close()
        if skeleton is not None:
            items.append(skeleton)
        return items

    def _skeleton(self, frame, stamp_us: int) -> SkeletonItem | None:
        nite2 = self.nite2
        tracked = []
        for u in frame.users:
            if u.is_new():
                self.tracker.start_skeleton_tracking(u.id)
            # UserTracker.is_tracking() returns None in the bindings (bug): read the state instead
            if not u.is_lost() and u.skeleton.state == nite2.SkeletonState.NITE_SKELETON_TRACKED:
                tracked.append((int(u.id), float(u.centerOfMass.z), u))
        chosen = select_user([(uid, z) for uid, z, _ in tracked], self.current)
        if chosen != self.current:
            if chosen is None:
                self.log.info("no tracked user")
            else:
                self.log.info("tracking user %d", chosen)
            self.current = chosen
        if chosen is None:
            return None
        user = next(u for uid, _, u in tracked if uid == chosen)
        pos, conf = to_canonical(*joints_of(user), mirrored=self.mirrored)
        return SkeletonItem(chosen, pos, conf, stamp_us)

    def at_end(self) -> bool:
        return self.sensor.at_end()

    def close(self) -> None:
        for h in (self.listener, self.tracker):
            if h is not None:
                try:
                    h.close()
                except Exception:
                    pass
        self.listener = self.tracker = None
        self.sensor.close()
