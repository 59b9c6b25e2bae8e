"""OpenNI2 sensor benchmark: frame copy cost and what a subscriber sees from the sensor node.

    .venv/bin/python tests/benchmarks/bench_openni2.py [--seconds 10]

1. ``copy_frame`` (the one copy of each frame buffer) on real frames of OpenNI2's Dummy device
   (320x240 uint16), on the OpenNI2 thread.
2. ``sensor_openni2`` with ``uri=dummy`` as a real process; this process subscribes to /depth and
   measures the interval between frames and the delay from the frame's publication to its arrival
   (``pub_time`` → receive), and from the device stamp to arrival (includes reading and copying;
   the stamp is anchored at the first frame, so its median carries that first frame's delay).
Prints median and spread (p10–p90) and the machine. Numbers on a shared machine are noisy.
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

import messages as msg  # noqa: E402
from nodes.sensor import library  # noqa: E402
from nodes.sensor.device import Sensor, copy_frame, parse_uri  # noqa: E402
from nodes.runtime.testing import TopicProbe, spawn  # noqa: E402


def _row(name: str, values, unit: str, scale: float = 1.0) -> str:
    v = np.asarray(values, float) * scale
    p10, med, p90 = np.percentile(v, [10, 50, 90])
    return f"{name:44} {med:10.3f} {p10:10.3f} {p90:10.3f}  {unit}   (n={len(v)})"


def bench_copy(frames: int) -> list[float]:
    def run() -> list[float]:
        ni = library.openni2()
        s = Sensor(parse_uri("dummy"))
        s.open()
        stream, times = s.streams["depth"], []
        try:
            while len(times) < frames:
                if ni.wait_for_any_stream([stream], 1.0) is None:
                    continue
                vf = stream.read_frame()
                t0 = time.perf_counter()
                copy_frame(vf, "depth")
                times.append(time.perf_counter() - t0)
                vf.close()
        finally:
            s.close()
        return times
    return library.call(run)


def bench_node(seconds: float) -> tuple[list, list, list]:
    arrivals, transport, since_stamp = [], [], []
    with TopicProbe("/depth", msg.DepthImage) as probe, \
            spawn(["depthpuppet", "run", "sensor_openni2", "-p", "uri=dummy", "-p", "skeleton=off"]) as p:
        probe.wait_for(5, timeout=20)
        start = len(probe.received)
        t_end = time.monotonic() + seconds
        seen = start
        while time.monotonic() < t_end:
            got = probe.received
            for m in got[seen:]:
                now = time.time()
                arrivals.append(now)
                transport.append(now - m.pub_time)
                since_stamp.append(now - m.stamp)
            seen = len(got)
            time.sleep(0.002)
        p.popen.send_signal(signal.SIGINT)
        p.wait(10)
    return np.diff(arrivals).tolist(), transport, since_stamp


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--frames", type=int, default=300)
    a = ap.parse_args()
    print(f"machine: {platform.node()} {platform.machine()} {os.cpu_count()} cores "
          f"(load {os.getloadavg()[0]:.1f}), Python {platform.python_version()}, OpenNI2 "
          f"{library.call(lambda: library.openni2().get_version())}")
    print("note: probe polling adds up to 2 ms to the arrival-side numbers; shared machine, noisy")
    copies = bench_copy(a.frames)
    intervals, transport, since_stamp = bench_node(a.seconds)
    print(f"{'':44} {'median':>10} {'p10':>10} {'p90':>10}")
    print(_row("copy_frame 320x240 uint16 (Dummy)", copies, "µs", 1e6))
    print(_row("sensor node: frame interval at subscriber", intervals, "ms", 1e3))
    print(_row("sensor node: pub_time -> subscriber", transport, "ms", 1e3))
    print(_row("sensor node: stamp -> subscriber", since_stamp, "ms", 1e3))
    print(f"sensor node rate: {1 / np.median(intervals):.2f} Hz (median interval)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
