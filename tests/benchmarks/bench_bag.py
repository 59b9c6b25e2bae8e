"""Bag benchmarks, with real processes and sockets:

1. fast playback throughput of a skeleton-only bag into a recorder (target >= 50x real time);
2. the recorder's CPU use at 30 Hz with /skeleton + a 13,380-vertex /mesh, over a 60 s take that
   must contain every sequence number (the "no loss over 60 s" check);
3. replay timing at rate 1: deviation of each message's publish time from the recorded timing.

Run:  .venv/bin/python tests/benchmarks/bench_bag.py [--seconds 60] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
os.chdir(REPO)

import messages as msg  # noqa: E402
from nodes.bag.bagfile import BagReader, BagWriter  # noqa: E402
from nodes.bag.info import bag_info  # noqa: E402
from nodes.runtime.discovery import Directory  # noqa: E402
from nodes.runtime.testing import spawn, wait_until  # noqa: E402

HELPERS = "tests.bag.helper_nodes"


def subscribed(name: str, topics: set[str]) -> bool:
    recs = [r for r in Directory().records() if r.name == name]
    return bool(recs) and topics <= set(recs[0].subscribes)


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def stop(proc) -> None:
    proc.popen.send_signal(signal.SIGINT)
    proc.wait(60)


def bench_fast_playback(tmp: Path, frames: int) -> float:
    bag = tmp / "skeleton.mcap"
    if not bag.exists():
        with BagWriter(bag) as w:
            for i in range(frames):
                w.add("/skeleton", msg.Skeleton(positions=np.full((15, 3), i, np.float32),
                                                confidence=np.ones(15, np.float32), stamp=1000 + i / 30))
    out = tmp / "fast_out.mcap"
    with spawn(["depthpuppet", "bag", "record", "/skeleton", "-o", str(out), "--name", "rec"]) as rec:
        wait_until(lambda: subscribed("rec", {"/skeleton"}), 60)
        with spawn(["depthpuppet", "bag", "play", str(bag), "--fast", "--no-progress"]) as play:
            assert play.wait(600) == 0, play.output
        stop(rec)
    got = [m.log_time for m in BagReader(out).messages()]
    assert len(got) == frames, f"fast playback lost {frames - len(got)} of {frames}"
    return (frames / 30.0) / (got[-1] - got[0])


def bench_recorder_cpu(tmp: Path, seconds: float) -> tuple[float, int]:
    n = int(seconds * 30)
    out = tmp / "mesh_take.mcap"
    with spawn(["depthpuppet", "bag", "record", "/skeleton", "/mesh", "-o", str(out), "--name", "rec"]) as rec:
        wait_until(lambda: subscribed("rec", {"/skeleton", "/mesh"}), 60)
        with spawn(["depthpuppet", "run", f"{HELPERS}:MeshTalker", "-p", f"count={n}", "-p", "vertices=13380"]) as t:
            wait_until(lambda: out.stat().st_size > 2_000_000, 60)   # recording is under way
            c0, w0 = cpu_seconds(rec.popen.pid), time.monotonic()
            assert t.wait(seconds + 120) == 0, t.output
            c1, w1 = cpu_seconds(rec.popen.pid), time.monotonic()
        stop(rec)
    info = bag_info(out)
    for topic in ("/skeleton", "/mesh"):
        seqs = [m.decode().seq for m in BagReader(out).messages([topic])]
        assert seqs == list(range(1, n + 1)), f"{topic}: {n - len(seqs)} missing"
    assert info.gaps == 0
    return 100.0 * (c1 - c0) / (w1 - w0), n


def bench_timing(tmp: Path, seconds: float) -> np.ndarray:
    a, b = tmp / "timing_a.mcap", tmp / "timing_b.mcap"
    n = int(seconds * 30)
    with spawn(["depthpuppet", "bag", "record", "/skeleton", "/mesh", "-o", str(a), "--name", "rec_a"]) as rec:
        wait_until(lambda: subscribed("rec_a", {"/skeleton", "/mesh"}), 60)
        with spawn(["depthpuppet", "run", f"{HELPERS}:MeshTalker", "-p", f"count={n}", "-p", "vertices=13380"]) as t:
            assert t.wait(seconds + 60) == 0
        stop(rec)
    with spawn(["depthpuppet", "bag", "record", "/skeleton", "/mesh", "-o", str(b), "--name", "rec_b"]) as rec:
        wait_until(lambda: subscribed("rec_b", {"/skeleton", "/mesh"}), 60)
        with spawn(["depthpuppet", "bag", "play", str(a), "--wait-for", "/skeleton", "/mesh", "--no-progress"]) as p:
            assert p.wait(seconds + 60) == 0
        stop(rec)
    rec_a = {(m.topic, m.decode().stamp): m.log_time for m in BagReader(a).messages()}
    sent = {(m.topic, m.decode().stamp): m.publish_time for m in BagReader(b).messages()}
    keys = sorted(set(rec_a) & set(sent), key=rec_a.get)
    d = np.array([sent[k] - rec_a[k] for k in keys])
    return np.abs(d - np.median(d))


def machine() -> str:
    model = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    return (f"{os.cpu_count()} cores ({model}), Python {platform.python_version()}, "
            f"load average at start {os.getloadavg()[0]:.1f} (shared machine: numbers are noisy)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the mesh take (CPU + no-loss)")
    ap.add_argument("--frames", type=int, default=9000, help="frames of the fast-playback bag (9000 = 5 min)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        os.environ["DEPTHPUPPET_GRAPH_DIR"] = str(tmp / "graph")
        (tmp / "graph").mkdir()
        speed = [bench_fast_playback(tmp, args.frames) for _ in range(args.repeats)]
        cpu = [bench_recorder_cpu(tmp, args.seconds)[0] for _ in range(args.repeats)]
        timing = np.concatenate([bench_timing(tmp, min(args.seconds, 20.0)) for _ in range(args.repeats)]) * 1e3
    rows = [
        ("fast playback, skeleton only (x real time)", np.median(speed), f"{min(speed):.0f}-{max(speed):.0f}",
         "target >= 50, no message lost"),
        ("recorder CPU, /skeleton + 13k-vertex /mesh at 30 Hz (% of a core)", np.median(cpu),
         f"{min(cpu):.1f}-{max(cpu):.1f}", f"{args.seconds:.0f} s takes, every seq present"),
        ("replay timing deviation at rate 1 (ms)", np.median(timing),
         f"p95 {np.percentile(timing, 95):.2f}, max {timing.max():.2f}", f"{np.mean(timing < 2):.1%} within 2 ms"),
    ]
    print(f"\n{'benchmark':<66} {'median':>9}  {'spread':<22} note")
    for name, med, spread, note in rows:
        print(f"{name:<66} {med:>9.2f}  {spread:<22} {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
