"""A stand-in for ``openni.nite2`` (NiTE2 itself is proprietary and cannot be installed here).

It has the bindings module's public API — the same names, signatures and return types
(``initialize``, ``is_initialized``, ``unload``, ``get_version``, ``UserTracker`` with
``read_frame``/``start_skeleton_tracking``/``is_tracking``/…, ``UserTrackerFrame`` with ``users``,
``users_by_id``, ``get_depth_frame``, ``UserTrackerListener``, the enums and structures) — and the
data it hands out are the bindings' own ctypes structures (``NiteUserTrackerFrame``,
``NiteUserData``, ``NiteSkeletonJoint``) wrapped by the bindings' own ``UserData``/``Skeleton``
classes. What it simulates is only the tracking: the users in front of the sensor come from a
:class:`Scene` a test sets, given as *true* canonical skeletons (metres, camera frame), and are
reported the way NiTE2 reports them — millimetres, in the depth stream's mirroring convention
(see ``nodes/sensor/nite.py``), a user NEW on its first frame, its skeleton TRACKED only after
``start_skeleton_tracking`` plus a short calibration, LOST after it leaves.

Depth is real: the tracker opens a real OpenNI2 depth stream on the device it is given (the Dummy
device, or a recording), tells its listeners about each new frame from that stream's new-frame
callback, and every frame carries a real ``OniFrame`` that it releases when the frame is released,
as NiTE2 does. Like every OpenNI2 call, the tracker's methods are meant for the OpenNI2 thread. Like NiTE2, creating a tracker needs the ``NiTE2`` data folder
in the working directory, and ``initialize`` needs ``libNiTE2.so`` in the folder it is given.
``UserTracker.is_tracking`` returns None, as the bindings' does (their bug).
"""

from __future__ import annotations

import ctypes
import os
import platform
import time
import weakref
from dataclasses import dataclass, field

import numpy as np

from messages.joint_sets import NITE15_MIRROR
from openni import _nite2 as c_api
from openni import nite2 as _bindings
from openni import openni2
from openni.utils import ClosedHandle, HandleObject, InitializationError, NiteError, inherit_properties

from nodes.sensor.device import STOP_GRACE
from nodes.sensor.nite import NITE_TO_CANONICAL

JointType = _bindings.JointType
SkeletonState = _bindings.SkeletonState
UserState = _bindings.UserState
PoseType = _bindings.PoseType
GestureType = _bindings.GestureType
Point3f = _bindings.Point3f
Plane = _bindings.Plane
Quaternion = _bindings.Quaternion
BoundingBox = _bindings.BoundingBox
UserId = _bindings.UserId
HandId = _bindings.HandId
UserMap = _bindings.UserMap
SkeletonJoint = _bindings.SkeletonJoint
PoseData = _bindings.PoseData
Skeleton = _bindings.Skeleton
UserData = _bindings.UserData
GestureData = _bindings.GestureData
HandData = _bindings.HandData

arch = int(platform.architecture()[0].lower().replace("bit", ""))
_default_dll_directories = [os.environ[v] for v in ("NITE2_REDIST64", "NITE2_REDIST") if v in os.environ] + ["."]
_dll_name = "libNiTE2.so"
_nite2_initialized = False
loaded_dll_directory = None
CALIBRATION_FRAMES = 3


# ----------------------------------------------------------------------------- the simulated scene
@dataclass
class ScriptedUser:
    """A person in front of the sensor from frame ``first`` to ``last`` (tracker frame counts)."""
    id: int
    positions: np.ndarray            # 15×3 canonical joint positions, metres (the truth)
    confidence: np.ndarray = field(default_factory=lambda: np.ones(15))  # NiTE-style, per canonical joint
    first: int = 0
    last: int = 10**9


@dataclass
class Scene:
    users: list[ScriptedUser] = field(default_factory=list)


SCENE = Scene()


def nite_view(canonical_m: np.ndarray, mirrored: bool) -> np.ndarray:
    """Canonical positions (15×3 m, canonical order) as NiTE2 reports them: 15×3 mm in NiTE joint
    order, in the depth stream's mirroring convention."""
    p = np.asarray(canonical_m, np.float64)
    if not mirrored:
        p = p[list(NITE15_MIRROR)] * np.array([-1.0, 1.0, 1.0])
    return p[NITE_TO_CANONICAL] * 1000.0


def nite_confidence(canonical_conf: np.ndarray, mirrored: bool) -> np.ndarray:
    c = np.asarray(canonical_conf, np.float64)
    if not mirrored:
        c = c[list(NITE15_MIRROR)]
    return c[NITE_TO_CANONICAL]


# ----------------------------------------------------------------------------- module functions
def initialize(dll_directories=_default_dll_directories):
    global _nite2_initialized, loaded_dll_directory
    if _nite2_initialized:
        return
    if isinstance(dll_directories, str):
        dll_directories = [dll_directories]
    if not openni2.is_initialized():
        openni2.initialize()
    exceptions = []
    for d in (os.path.normpath(os.path.abspath(d)) for d in dll_directories):
        full = os.path.join(d, _dll_name)
        if not os.path.isdir(d):
            exceptions.append((d, "Directory does not exist"))
        elif not os.path.isfile(full):
            exceptions.append((full, "file does not exist"))
        else:
            loaded_dll_directory = d
            _nite2_initialized = True
            return
    raise InitializationError("NiTE2 could not be loaded:\n    %s" %
                              ("\n    ".join("%s: %s" % (d, ex) for d, ex in exceptions)),)


def is_initialized():
    return _nite2_initialized


_registered_user_trackers = weakref.WeakSet()
_registered_user_tracker_frames = weakref.WeakSet()
_registered_user_tracker_listeners = weakref.WeakSet()


def unload():
    global _nite2_initialized
    if not _nite2_initialized:
        return
    for coll in (_registered_user_tracker_frames, _registered_user_trackers, _registered_user_tracker_listeners):
        for h in list(coll):
            h.close()
        coll.clear()
    _nite2_initialized = False


def get_version():
    return c_api.NiteVersion(major=2, minor=2, maintenance=0, build=21)


# ----------------------------------------------------------------------------- frames
@inherit_properties(c_api.NiteUserTrackerFrame, "_frame")
class UserTrackerFrame(HandleObject):
    __slots__ = ["_frame", "_user_tracker_handle", "_depth_frame", "users", "users_by_id", "_keep", "__weakref__"]

    def __init__(self, pframe, user_tracker_handle, keep=None):
        self._frame = pframe[0]
        self._user_tracker_handle = user_tracker_handle
        self._depth_frame = None
        self._keep = keep  # the user array the frame points into
        HandleObject.__init__(self, pframe)
        self.users = []
        self.users_by_id = {}
        for i in range(self.userCount):
            u = UserData(self.pUser[i])
            self.users.append(u)
            self.users_by_id[u.id] = u
        _registered_user_tracker_frames.add(self)

    def _close(self):
        # NiTE2 releases its reference to the depth frame with the tracker frame
        if openni2.is_initialized() and self._frame.pDepthFrame:
            openni2.c_api.oniFrameRelease(self._frame.pDepthFrame)
        self._frame = ClosedHandle
        self._user_tracker_handle = ClosedHandle
        del self.users[:]

    def get_depth_frame(self):
        if self._depth_frame is None:
            self._depth_frame = openni2.VideoFrame(self.pDepthFrame)
        return self._depth_frame


# ----------------------------------------------------------------------------- the tracker
class _Handle(ctypes.Structure):
    _fields_ = [("id", ctypes.c_int)]


class UserTracker(HandleObject):
    def __init__(self, device):
        if not _nite2_initialized:
            raise NiteError(c_api.NiteStatus.NITE_STATUS_ERROR)
        if not os.path.isdir(os.path.join(os.getcwd(), "NiTE2")):
            # NiTE2 reads its data folder relative to the working directory
            raise NiteError(c_api.NiteStatus.NITE_STATUS_ERROR)
        if not device:
            device = openni2.Device.open_any()
        self.device = device
        self._stream = device.create_depth_stream()
        self._smoothing = 0.0
        self._tracking_requested: dict[int, int] = {}  # user id -> frame number of the request
        self._frame_number = 0
        self._listeners: list = []
        # NiTE2 is driven by its depth stream's new-frame callback (called on the driver's thread)
        self._stream.register_new_frame_listener(self._on_new_depth)
        self._stream.start()
        HandleObject.__init__(self, ctypes.pointer(_Handle(1)))
        _registered_user_trackers.add(self)

    @classmethod
    def open_any(cls):
        return UserTracker(None)

    def _mirrored(self):
        try:
            return bool(self._stream.get_mirroring_enabled())
        except Exception:  # the stream has no mirroring property: images as the camera sees them
            return False

    def _on_new_depth(self, stream):
        for listener in list(self._listeners):
            listener._on_ready_for_next_frame(None)

    def _close(self):
        for listener in list(self._listeners):
            listener.close()
        self._stream.unregister_all_new_frame_listeners()
        self._stream.stop()
        time.sleep(STOP_GRACE)  # let the driver's frame thread notice (see nodes/sensor/device.py)
        self._stream.close()

    def read_frame(self):
        pdepth = ctypes.POINTER(openni2.c_api.OniFrame)()
        openni2.c_api.oniStreamReadFrame(self._stream._handle, ctypes.byref(pdepth))  # waits for a frame
        n = self._frame_number
        self._frame_number += 1
        mirrored = self._mirrored()
        present = [u for u in SCENE.users if u.first <= n <= u.last + 1]
        users = (c_api.NiteUserData * max(1, len(present)))()
        for k, su in enumerate(present):
            ud = users[k]
            ud.id = su.id
            if n == su.last + 1:
                ud.state = int(c_api.NiteUserState.NITE_USER_STATE_LOST)
            elif n == su.first:
                ud.state = int(c_api.NiteUserState.NITE_USER_STATE_NEW)
            else:
                ud.state = int(c_api.NiteUserState.NITE_USER_STATE_VISIBLE)
            pos = nite_view(su.positions, mirrored)
            conf = nite_confidence(su.confidence, mirrored)
            com = pos.mean(axis=0)
            ud.centerOfMass = Point3f(*com)
            ud.boundingBox = BoundingBox(Point3f(*pos.min(axis=0)), Point3f(*pos.max(axis=0)))
            asked = self._tracking_requested.get(su.id)
            if asked is None:
                state = c_api.NiteSkeletonState.NITE_SKELETON_NONE
            elif n - asked < CALIBRATION_FRAMES:
                state = c_api.NiteSkeletonState.NITE_SKELETON_CALIBRATING
            else:
                state = c_api.NiteSkeletonState.NITE_SKELETON_TRACKED
            ud.skeleton.state = int(state)
            for j in range(15):
                joint = ud.skeleton.joints[j]
                joint.jointType = j
                joint.position = Point3f(*pos[j])
                joint.positionConfidence = float(conf[j]) if int(state) == 2 else 0.0
                joint.orientation = Quaternion(0.0, 0.0, 0.0, 1.0)
                joint.orientationConfidence = 0.0
        frame = c_api.NiteUserTrackerFrame()
        frame.userCount = len(present)
        frame.pUser = ctypes.cast(users, ctypes.POINTER(c_api.NiteUserData))
        frame.pDepthFrame = pdepth
        frame.timestamp = pdepth[0].timestamp
        frame.frameIndex = pdepth[0].frameIndex
        frame.userMap = UserMap(None, pdepth[0].width, pdepth[0].height, pdepth[0].width * 2)
        frame.floorConfidence = 0.0
        return UserTrackerFrame(ctypes.pointer(frame), self._handle, keep=(users, frame))

    def set_skeleton_smoothing_factor(self, factor):
        self._smoothing = float(factor)

    def get_skeleton_smoothing_factor(self):
        return self._smoothing
    skeleton_smoothing_factor = property(get_skeleton_smoothing_factor, set_skeleton_smoothing_factor)

    def start_skeleton_tracking(self, userid):
        self._tracking_requested.setdefault(int(userid), self._frame_number)

    def stop_skeleton_tracking(self, userid):
        self._tracking_requested.pop(int(userid), None)

    def is_tracking(self, userid):
        """Returns None, exactly like the bindings' (they drop the C function's result)."""
        int(userid) in self._tracking_requested

    def start_pose_detection(self, userid, posetype):
        pass

    def stop_pose_detection(self, userid, posetype):
        pass

    def stop_all_pose_detection(self, userid):
        pass

    def convert_joint_coordinates_to_depth(self, x, y, z):
        return openni2.convert_world_to_depth(self._stream, x, y, z)[:2]

    def convert_depth_coordinates_to_joint(self, x, y, z):
        return openni2.convert_depth_to_world(self._stream, x, y, z)[:2]


class UserTrackerListener(HandleObject):
    def __init__(self, user_tracker):
        self.user_tracker = user_tracker
        HandleObject.__init__(self, ctypes.pointer(_Handle(2)))
        user_tracker._listeners.append(self)
        _registered_user_tracker_listeners.add(self)

    def unregister(self):
        self.close()

    def _close(self):
        if self.user_tracker is not None and self in self.user_tracker._listeners:
            self.user_tracker._listeners.remove(self)
        self.user_tracker = None

    def _on_ready_for_next_frame(self, _):
        self.on_ready_for_next_frame()

    def on_ready_for_next_frame(self):
        """Implement me"""
        pass


class HandTracker(HandleObject):
    """Not simulated (depthpuppet does not use hand tracking)."""

    def __init__(self, device):
        raise NiteError(c_api.NiteStatus.NITE_STATUS_ERROR)


class HandTrackerListener(HandleObject):
    def __init__(self, hand_tracker):
        raise NiteError(c_api.NiteStatus.NITE_STATUS_ERROR)
