"""Recording a device to ``.oni`` with OpenNI2's own recorder, and converting ``.oni`` to a bag.

``record_oni`` attaches OpenNI2's ``Recorder`` to the device's streams (lossless: depth in the
16-bit embedded-tables codec, colour uncompressed), stops after a number of frames, closes the
recorder (its writer thread finishes the file on destroy) and then repairs the file so that
OpenNI2's player can play it (:mod:`nodes.sensor.oni_file`).

``oni_to_bag`` plays a recording at OpenNI2's *manual* speed (-1: each read pulls the next frame,
so none is skipped — at speed 0 "as fast as possible" the player overwrites frames the reader has
not taken yet) and writes ``/depth`` (and ``/color``) messages to an MCAP bag. A recording stores
time relative to its first frame only (0 µs); stamps are anchored so that the last frame falls on
the file's modification time (when the recorder closed it), unless a start time is given.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from tqdm import tqdm

import messages as msg
from nodes.errors import UserError

from . import library, oni_file
from .device import Sensor, parse_uri


def record_oni(uri: str, output: str | Path, frames: int, color: bool = False, progress: bool = True,
               log=None) -> dict:
    """Record ``frames`` depth frames of device ``uri`` to ``output``; returns a summary."""
    return library.call(_record_oni, uri, output, frames, color, progress, log)


def _record_oni(uri, output, frames, color, progress, log) -> dict:
    output = Path(output)
    if frames < 1:
        raise UserError(f"--frames: expected a positive number of frames, got {frames}")
    if not output.parent.is_dir() or not os.access(output.parent, os.W_OK):
        raise UserError(f"{output}: cannot write here (folder missing or not writable)")
    target = parse_uri(uri)
    if target.kind == "file":
        raise UserError(f"uri '{uri}': record from a device, not from a recording")
    ni = library.openni2()
    sensor = Sensor(target, color=color, log=log)
    sensor.open()
    recorder = None
    seen = 0
    try:
        try:
            recorder = ni.Recorder(str(output).encode())
            for stream in sensor.streams.values():
                recorder.attach(stream, False)
            recorder.start()
        except Exception as e:
            raise UserError(f"{output}: OpenNI2 cannot record here: {e}") from None
        deadline = time.monotonic() + frames / 5 + 10  # even a slow device manages 5 fps
        with tqdm(total=frames, unit="frame", disable=not progress, desc=output.name) as bar:
            while seen < frames:
                if time.monotonic() > deadline:
                    raise UserError(f"{target.label}: only {seen} of {frames} frames arrived in time")
                n = sum(1 for f in sensor.read(0.5) if f.sensor == "depth")
                seen += n
                bar.update(n)
        recorder.stop()
    finally:
        if recorder is not None:
            recorder.close()  # oniRecorderDestroy: the writer thread writes the end of the file
        sensor.close()
    repaired = oni_file.repair(output)
    info = oni_file.inspect(output)
    return {"file": str(output), "frames": {s.kind: s.data_records for s in info.streams.values()},
            "repaired": repaired}


def oni_to_bag(oni: str | Path, bag: str | Path, color: bool = True, start: float | None = None,
               progress: bool = True, log=None) -> dict:
    """Write every frame of recording ``oni`` to MCAP bag ``bag``; returns a summary."""
    return library.call(_oni_to_bag, oni, bag, color, start, progress, log)


def _oni_to_bag(oni, bag, color, start, progress, log) -> dict:
    from nodes.bag.bagfile import BagWriter
    oni = Path(oni)
    info = oni_file.inspect(oni)
    kinds = {s.kind for s in info.streams.values()}
    if "depth" not in kinds:
        raise UserError(f"{oni}: no depth stream to convert (streams: {', '.join(sorted(kinds))})")
    if not info.playable:
        raise UserError(f"{oni}: OpenNI2 cannot play this file as it is; run: depthpuppet oni repair {oni}")
    spans = [s.timestamps_us for s in info.streams.values() if s.timestamps_us and s.timestamps_us[1] < 2**63]
    duration = max(hi for _, hi in spans) * 1e-6 if spans else 0.0
    if start is None:
        start = oni.stat().st_mtime - duration
    sensor = Sensor(parse_uri(str(oni)), color=color and "color" in kinds, rate=-1.0, log=log)
    sensor.open()
    counts = {"depth": 0, "color": 0}
    expected = dict(sensor.frame_counts)
    try:
        with BagWriter(bag) as writer, \
                tqdm(total=sum(expected.values()), unit="frame", disable=not progress, desc=oni.name) as bar:
            quiet = 0.0
            while any(counts[k] < expected[k] for k in expected):
                got = sensor.read(0.5)
                if not got:
                    quiet += 0.5
                    if quiet >= 3.0:
                        break  # the player delivered what it could; reported below
                    continue
                quiet = 0.0
                for f in got:
                    if counts[f.sensor] >= expected[f.sensor]:
                        continue  # looped around
                    counts[f.sensor] += 1
                    stamp = start + f.timestamp_us * 1e-6
                    k = f.intrinsics
                    if f.sensor == "depth":
                        writer.add("/depth", msg.DepthImage(depth=f.image, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy,
                                                            stamp=stamp), stamp)
                    else:
                        writer.add("/color", msg.ColorImage(rgb=f.image, fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy,
                                                            stamp=stamp), stamp)
                bar.update(len(got))
            writer.close({"source": str(oni), "converter": "depthpuppet oni convert",
                          "fov_assumed": str(bool(sensor.fov_assumed)).lower()})
    finally:
        sensor.close()
    if counts["depth"] == 0:
        Path(bag).unlink(missing_ok=True)
        raise UserError(f"{oni}: OpenNI2 delivered no depth frame from this recording")
    missing = {k: expected[k] - counts[k] for k in expected if counts[k] < expected[k]}
    return {"bag": str(bag), "frames": {k: v for k, v in counts.items() if k in expected}, "missing": missing}
