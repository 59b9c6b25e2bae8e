"""Opening an OpenNI2 device by URI and reading its depth (and colour) frames.

URIs: ``""`` or ``"any"`` — the first device OpenNI2 finds; ``"dummy"`` — OpenNI2's Dummy device
(320×240 depth and colour at 30 fps, a moving disc; no hardware); a path ending in ``.oni`` — a
recording; anything else — a device URI as OpenNI2 lists it (``depthpuppet oni info --devices``),
e.g. ``1d27/0601@1/6`` for a PrimeSense/Asus sensor or ``freenect://0`` for a Kinect v1.

Images are published as the camera sees them (mirroring off): pixel column ``u`` grows to the
sensor's right, row ``v`` downwards. Intrinsics follow OpenNI2's own depth-to-world conversion
(``oniCoordinateConverterDepthToWorld``): ``fx = W / (2 tan(hfov/2))``, ``fy = H / (2 tan(vfov/2))``,
``cx = W/2``, ``cy = H/2``. A pixel ``(u, v)`` with depth ``z`` is, in the canonical camera frame
(+x to the sensor's left, +y up, +z away), ``x = -(u - cx) z / fx``, ``y = -(v - cy) z / fy``.

Everything here that calls OpenNI2 must run on the process's OpenNI2 thread (``library.call``; a
:class:`nodes.sensor.reader.SensorReader` runs there); nothing blocks longer than the timeout it
is given.
"""

from __future__ import annotations

import ctypes
import math
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nodes.errors import UserError

from . import library, oni_file

#: Field of view of the PrimeSense PS1080 reference design (Kinect v1, Xtion, Carmine), from its
#: zero-plane geometry (distance 120 mm, 0.2084 mm per VGA pixel): 2·atan(0.2084·320/120) by
#: 2·atan(0.2084·240/120), radians. Used only when a device or file reports no field of view
#: (the Dummy device reports none); the focal length it gives at 640×480 is 575.8 px.
NOMINAL_FOV = (2 * math.atan(0.2084 * 320 / 120), 2 * math.atan(0.2084 * 240 / 120))

#: Wait between stopping and destroying streams: > 2 frame periods at 30 fps (see ``Sensor.close``).
STOP_GRACE = 0.1

#: How long a live device may stay silent before it is treated as unplugged (s).
LIVE_SILENCE = 2.0


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float


def intrinsics_from_fov(width: int, height: int, hfov: float, vfov: float) -> Intrinsics:
    """Pinhole intrinsics of a ``width``×``height`` image with the given fields of view (radians),
    matching OpenNI2's ``CoordinateConverter`` (principal point at the image centre)."""
    if not (0 < hfov < math.pi and 0 < vfov < math.pi):
        raise ValueError(f"field of view must be in (0, pi) radians, got {hfov}, {vfov}")
    return Intrinsics(width / (2 * math.tan(hfov / 2)), height / (2 * math.tan(vfov / 2)), width / 2, height / 2)


@dataclass(frozen=True)
class Target:
    kind: str          # "any" | "dummy" | "file" | "uri"
    uri: bytes | None  # what oniDeviceOpen gets
    label: str         # for messages


def parse_uri(uri: str) -> Target:
    text = uri.strip()
    if text in ("", "any"):
        return Target("any", None, "any OpenNI2 device")
    if text.lower() == "dummy":
        return Target("dummy", b"Dummy", "OpenNI2 Dummy device")
    if text.lower().endswith(".oni"):
        return Target("file", str(Path(text)).encode(), text)
    return Target("uri", text.encode(), f"device {text}")


def error_text(err: Exception) -> str:
    """The message of an ``openni.utils.OpenNIError`` (its args are status, bytes message, log)."""
    args = getattr(err, "args", ())
    if len(args) >= 2:
        msg = args[1].decode(errors="replace") if isinstance(args[1], bytes) else str(args[1])
        status = str(args[0]).rsplit(".", 1)[-1]
        return f"{msg or 'failed'} ({status})"
    return str(err)


def list_devices() -> list[str]:
    """URIs of the devices OpenNI2 sees right now (the Dummy device is never listed)."""
    ni = library.openni2()
    # OpenNI2 keeps the Dummy device and recordings it has opened in its list: leave them out.
    uris = [u.decode(errors="replace") for u in ni.Device.enumerate_uris()]
    return [u for u in uris if u != "Dummy" and not u.lower().endswith(".oni") and not Path(u).exists()]


_MODE = re.compile(r"^(\d+)x(\d+)(?:@(\d+))?$")


def parse_mode(text: str) -> tuple[int, int, int] | None:
    """``"640x480@30"`` → (640, 480, 30); ``""`` → None (the device's default mode)."""
    if not text:
        return None
    m = _MODE.match(text.strip())
    if not m:
        raise UserError(f"parameter 'mode': expected WIDTHxHEIGHT[@FPS] such as 640x480@30, got {text!r}")
    return int(m[1]), int(m[2]), int(m[3] or 0)


def check_recording(path: str) -> oni_file.OniInfo:
    """The recording's streams, or :class:`UserError` if OpenNI2 cannot play it (see ``oni_file``)."""
    info = oni_file.inspect(path)
    if not info.playable:
        names = ", ".join(s.name for s in info.streams.values() if not s.has_cropping)
        raise UserError(
            f"{path}: stream {names} lacks the 'xnCropping' property, so OpenNI2's file player would "
            f"deliver no frame (an OpenNI2 bug with recordings of devices without cropping, such as the "
            f"Dummy device); fix a copy with: depthpuppet oni repair {path} -o fixed.oni")
    return info


@dataclass
class Frame:
    """One frame copied out of OpenNI2 (the copy the node publishes)."""
    sensor: str             # "depth" or "color"
    image: np.ndarray       # uint16 H×W (mm) or uint8 H×W×3 (RGB)
    timestamp_us: int       # the device's clock
    index: int              # OpenNI2's frame index (1-based in recordings)
    intrinsics: Intrinsics


def copy_frame(vf, sensor: str, flip: bool = False) -> np.ndarray:
    """Copy an OpenNI2 frame's pixels into a new array — the one copy of the frame buffer.

    ``flip`` mirrors the image horizontally during that same copy."""
    import openni.openni2 as ni
    h, w, stride = vf.height, vf.width, vf.stride
    fmt = vf.videoMode.pixelFormat
    if sensor == "depth":
        if fmt not in (ni.PIXEL_FORMAT_DEPTH_1_MM, ni.PIXEL_FORMAT_DEPTH_100_UM):
            raise UserError(f"depth stream: pixel format {fmt} not supported (expected DEPTH_1_MM or DEPTH_100_UM)")
        dtype, shape, row = np.uint16, (h, w), w * 2
    else:
        if fmt != ni.PIXEL_FORMAT_RGB888:
            raise UserError(f"color stream: pixel format {fmt} not supported (expected RGB888)")
        dtype, shape, row = np.uint8, (h, w, 3), w * 3
    if stride < row or vf.dataSize < stride * (h - 1) + row:
        raise RuntimeError(f"{sensor} frame {vf.frameIndex}: {vf.dataSize} bytes cannot hold {w}x{h} (stride {stride})")
    raw = (ctypes.c_uint8 * (stride * (h - 1) + row)).from_address(vf.data)
    rows = np.lib.stride_tricks.as_strided(np.frombuffer(raw, np.uint8), (h, row), (stride, 1))
    view = rows.view(dtype).reshape(shape)
    if flip:
        view = view[:, ::-1]
    out = np.empty(shape, dtype)
    if sensor == "depth" and fmt == ni.PIXEL_FORMAT_DEPTH_100_UM:
        np.floor_divide(view, 10, out=out)
    else:
        np.copyto(out, view)
    return out


class Sensor:
    """An open OpenNI2 device (or recording) with a started depth stream and, if asked, colour.

    Call every method from the same thread. ``read`` waits at most ``timeout`` seconds.
    """

    def __init__(self, target: Target, color: bool = False, mode: tuple[int, int, int] | None = None,
                 rate: float = 1.0, loop: bool = False, fov: tuple[float, float] | None = None, log=None) -> None:
        self.target, self.want_color, self.mode, self.rate, self.loop = target, color, mode, rate, loop
        self.fov_override = fov  # radians, used when the device reports no field of view
        self.log = log
        self.device = None
        self.streams: dict[str, object] = {}  # started: read() reads them
        self.idle: dict[str, object] = {}     # configured, not started
        self.intrinsics: dict[str, Intrinsics] = {}
        self.frame_counts: dict[str, int] = {}
        self.mirror: dict[str, bool] = {}   # per sensor: images arrive mirrored (flipped back on copy)
        self.fov_assumed: dict[str, bool] = {}  # sensor -> the nominal FOV had to be assumed
        self.last_index: dict[str, int] = {}

    @property
    def is_file(self) -> bool:
        return self.target.kind == "file"

    # ------------------------------------------------------------------ opening
    def open(self, start_depth: bool = True) -> None:
        """Open the device and start its streams, or raise :class:`UserError` saying why not.

        ``start_depth=False`` configures the depth stream (mode, mirroring, intrinsics) without
        starting it, for NiTE2, which reads depth through its own stream of the same sensor."""
        ni = library.openni2()
        t = self.target
        if t.kind == "file":
            check_recording(t.label)
        uri = t.uri
        if t.kind == "any":
            live = list_devices()
            if not live:
                raise UserError(self._open_error(RuntimeError("no devices found")))
            uri = live[0].encode()
        try:
            self.device = ni.Device(uri)
        except Exception as e:
            raise UserError(self._open_error(e)) from None
        try:
            if t.kind == "file":
                self.device.playback.set_speed(-1.0 if self.rate <= 0 else float(self.rate))
                self.device.playback.set_repeat_enabled(bool(self.loop))
            self._start("depth", start=start_depth)
            if self.want_color:
                self._start("color")
        except BaseException:
            self.close()
            raise

    def _open_error(self, e: Exception) -> str:
        t = self.target
        why = error_text(e)
        if t.kind == "any":
            return (f"no OpenNI2 device found ({why}); plug in a Kinect/Xtion/Astra (check lsusb and the udev "
                    f"rules of libopenni2-0), or use uri=dummy to test without hardware")
        if t.kind == "file":
            return f"{t.label}: OpenNI2 cannot open this recording ({why}): corrupt or unsupported .oni file"
        try:
            present = list_devices()
        except UserError:
            present = []
        return (f"uri '{t.label.removeprefix('device ')}': no such OpenNI2 device ({why}); devices present: "
                f"{', '.join(present) or 'none'} (or use uri=dummy, or a path to an .oni file)")

    def _start(self, sensor: str, start: bool = True) -> None:
        ni = library.openni2()
        kind = ni.SENSOR_DEPTH if sensor == "depth" else ni.SENSOR_COLOR
        if not self.device.has_sensor(kind):
            raise UserError(f"{self.target.label}: has no {sensor} sensor")
        stream = self.device.create_stream(kind)
        if self.mode and sensor == "depth":
            self._set_mode(stream, sensor)
        elif sensor == "color":
            self._ensure_rgb(stream)
        if not self.is_file:
            try:
                stream.set_mirroring_enabled(False)  # the camera's view; devices without mirroring refuse
            except Exception:
                pass
        vm = stream.get_video_mode()
        self.intrinsics[sensor] = intrinsics_from_fov(vm.resolutionX, vm.resolutionY, *self._fov(stream, sensor))
        if self.is_file:
            self.frame_counts[sensor] = stream.get_number_of_frames()
        if start:
            stream.start()
            self.streams[sensor] = stream
        else:
            self.idle[sensor] = stream
        self.mirror[sensor] = self.mirrored_now(sensor)

    @property
    def mirrored(self) -> bool:
        return self.mirror.get("depth", False)

    def mirrored_now(self, sensor: str = "depth") -> bool:
        """Whether the sensor's images are mirrored now (a property every stream of the sensor
        shares, NiTE2's too)."""
        stream = self.streams.get(sensor) or self.idle.get(sensor)
        if stream is None:
            return False
        try:  # asked directly: OpenNI2's file player answers but calls the property unsupported
            return bool(stream.get_mirroring_enabled())
        except Exception:
            return False

    def _fov(self, stream, sensor: str) -> tuple[float, float]:
        try:
            h, v = stream.get_horizontal_fov(), stream.get_vertical_fov()
            if 0 < h < math.pi and 0 < v < math.pi:
                return h, v
        except Exception:
            pass
        if self.fov_override:
            return self.fov_override
        if self.log and not self.fov_assumed.get(sensor):
            self.log.warning("%s: %s stream reports no field of view; assuming the PS1080 nominal %.1f°×%.1f° "
                             "(set parameter 'fov' to the sensor's)", self.target.label, sensor,
                             *map(math.degrees, NOMINAL_FOV))
        self.fov_assumed[sensor] = True
        return NOMINAL_FOV

    def _set_mode(self, stream, sensor: str) -> None:
        w, h, fps = self.mode
        modes = stream.get_sensor_info().videoModes
        for m in modes:
            if m.resolutionX == w and m.resolutionY == h and (fps == 0 or m.fps == fps):
                stream.set_video_mode(m)
                return
        have = ", ".join(f"{m.resolutionX}x{m.resolutionY}@{m.fps}" for m in modes)
        raise UserError(f"parameter 'mode': {self.target.label} has no {sensor} mode {w}x{h}"
                        f"{'@' + str(fps) if fps else ''}; it has {have}")

    def _ensure_rgb(self, stream) -> None:
        import openni.openni2 as ni
        vm = stream.get_video_mode()
        if vm.pixelFormat == ni.PIXEL_FORMAT_RGB888:
            return
        for m in stream.get_sensor_info().videoModes:
            if m.pixelFormat == ni.PIXEL_FORMAT_RGB888:
                stream.set_video_mode(m)
                return
        raise UserError(f"{self.target.label}: the colour stream has no RGB888 mode")

    # ------------------------------------------------------------------ reading
    def read(self, timeout: float) -> list[Frame]:
        """Frames that arrived within ``timeout`` seconds ([] if none)."""
        ni = library.openni2()
        streams = list(self.streams.values())
        ready = ni.wait_for_any_stream(streams, timeout)
        if ready is None:
            return []
        out = []
        for sensor, stream in self.streams.items():
            if stream is not ready and ni.wait_for_any_stream([stream], 0) is None:
                continue
            vf = stream.read_frame()
            try:
                image = copy_frame(vf, sensor, flip=self.mirror[sensor])
                out.append(Frame(sensor, image, int(vf.timestamp), int(vf.frameIndex), self.intrinsics[sensor]))
            finally:
                vf.close()
            self.last_index[sensor] = out[-1].index
        return out

    def at_end(self) -> bool:
        """A recording played without looping has delivered its last depth frame."""
        if not self.is_file or self.loop:
            return False
        n = self.frame_counts.get("depth", 0)
        return n > 0 and self.last_index.get("depth", 0) >= n

    def close(self) -> None:
        for stream in self.streams.values():
            try:
                stream.stop()
            except Exception:
                pass
        if self.streams:
            # A stream's driver thread may still be producing its last frame (the Dummy driver does
            # not join it on stop): destroying the stream under it crashes the process later.
            time.sleep(STOP_GRACE)
        for stream in [*self.streams.values(), *self.idle.values()]:
            try:
                stream.close()
            except Exception:
                pass
        self.streams.clear()
        self.idle.clear()
        if self.device is not None:
            try:
                self.device.close()
            except Exception:
                pass
            self.device = None


class StampClock:
    """Maps a device clock (µs since the device started, or since a recording began) to Unix time.

    Anchored at the first frame. ``track_drift`` (live devices) lets the offset between the clocks
    follow the host clock slowly with an alpha-beta filter over (offset, rate difference), time
    constant ``drift_tau`` seconds: the device clock's frame-to-frame precision is kept, host
    jitter is smoothed, and a device clock that runs fast or slow (the Dummy device stamps 33.0 ms
    per frame but delivers every ~33.2 ms) neither wanders away from Unix time nor lags it. Without
    it (recordings) stamps keep the recorded timing exactly. Re-anchored when the device clock jumps back by more than
    ``jump`` seconds (a looped recording) or on :meth:`reset` (a reopened device). Depth and
    colour share one clock. Stamps never go backwards: a new anchor falls at least one ``period``
    after the last stamp (a recording played faster than real time runs ahead of the wall clock).
    """

    def __init__(self, track_drift: bool = False, drift_tau: float = 3.0, jump: float = 0.25,
                 period: float = 1 / 30) -> None:
        self._offset: float | None = None
        self._last_us = -1
        self._last_stamp = -math.inf
        self._jump_us = jump * 1e6
        self._period = period
        self._track = track_drift
        self._tau = drift_tau
        self._skew = 0.0  # d(offset)/d(device time)
        self._last_t: float | None = None
        self._prev: tuple[int, float] = (-1, 0.0)

    def reset(self) -> None:
        """Anchor again at the next frame (the device was reopened: its clock restarted)."""
        self._offset, self._last_t = None, None

    def stamp(self, timestamp_us: int, now: float | None = None) -> float:
        if self._offset is not None and timestamp_us == self._prev[0]:
            return self._prev[1]  # the same frame (a skeleton with its depth frame): the same stamp
        now = time.time() if now is None else now
        t = timestamp_us * 1e-6
        if self._offset is None or timestamp_us < self._last_us - self._jump_us:
            self._offset = max(now, self._last_stamp + self._period) - t
            self._last_us, self._skew = timestamp_us, 0.0
        elif self._track and self._last_t is not None and t > self._last_t:
            dt = t - self._last_t
            a = min(1.0, dt / self._tau)
            b = a * a / (2.0 - a)  # critically damped
            predicted = self._offset + self._skew * dt
            residual = (now - t) - predicted
            self._offset = predicted + a * residual
            self._skew += b * residual / dt
        self._last_t = t
        self._last_us = max(self._last_us, timestamp_us)
        stamp = max(self._offset + t, self._last_stamp + 1e-6)
        self._last_stamp = stamp
        self._prev = (timestamp_us, stamp)
        return stamp
