"""Transport benchmark: raw pyzmq pub/sub (the baseline) against the runtime's publish→callback.

    .venv/bin/python tests/benchmarks/bench_transport.py [--messages 600] [--rate 30] [--baseline ../base]

Two processes per measurement, on this machine, in the same run: a sender and a receiver.
Latency is receipt time minus send time (one clock: same host). Payloads: a 15-joint Skeleton and
a 13,380-vertex MeshVertices (the MakeHuman body). Throughput: the sender publishes as fast as it
can for 3 s and the receiver counts what it gets. With ``--baseline DIR`` the runtime of a
checkout of the code before a change (e.g. ``git worktree add --detach ../base main``) is measured
too, in the same run, interleaved with this one's.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import struct
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, REPO)

MESH_VERTICES = 13380
PAYLOADS = {"skeleton": None, "mesh": None}


def make_message(kind: str):
    import messages as msg
    if kind == "skeleton":
        return msg.Skeleton(positions=np.random.default_rng(0).normal(size=(15, 3)), confidence=np.ones(15))
    return msg.MeshVertices(vertices=np.random.default_rng(0).normal(size=(MESH_VERTICES, 3)).astype(np.float32))


# ----------------------------------------------------------------------------- raw pyzmq

def raw_sender(endpoint: str, kind: str, n: int, rate: float, ready, go) -> None:
    import zmq
    ctx = zmq.Context()
    s = ctx.socket(zmq.PUB)
    s.setsockopt(zmq.SNDHWM, 100000)
    s.bind(endpoint)
    m = make_message(kind)
    arrays = [getattr(m, a.name) for a in m.spec.arrays if getattr(m, a.name) is not None]
    ready.set()
    go.wait()
    time.sleep(0.3)
    if rate > 0:
        t0 = time.perf_counter()
        for i in range(n):
            target = t0 + i / rate
            while (d := target - time.perf_counter()) > 0:
                time.sleep(d)
            s.send_multipart([b"/t\0", struct.pack("<Qd", i, time.time()), *arrays], copy=False)
    else:
        end = time.perf_counter() + 3.0
        i = 0
        while time.perf_counter() < end:
            s.send_multipart([b"/t\0", struct.pack("<Qd", i, time.time()), *arrays], copy=False)
            i += 1
    s.send_multipart([b"/t\0", struct.pack("<Qd", 2**63, 0.0)])
    time.sleep(0.5)
    s.close(0)


def raw_receiver(endpoint: str, out, ready) -> None:
    import zmq
    ctx = zmq.Context()
    s = ctx.socket(zmq.SUB)
    s.setsockopt(zmq.RCVHWM, 100000)
    s.connect(endpoint)
    s.setsockopt(zmq.SUBSCRIBE, b"/t\0")
    s.setsockopt(zmq.RCVTIMEO, 3000)  # the end marker may be dropped when the queue overflows
    ready.set()
    lat, t_first, count, t_last = [], None, 0, None
    while True:
        try:
            frames = s.recv_multipart(copy=False)
        except zmq.Again:
            if t_first is None:
                continue
            break
        now = time.time()
        t_last = time.perf_counter()
        i, sent = struct.unpack("<Qd", frames[1].buffer)
        if i == 2**63:
            break
        [np.frombuffer(f.buffer, np.float32) for f in frames[2:]]  # what a user would do
        t_first = t_first or time.perf_counter()
        count += 1
        lat.append(now - sent)
    out.put((lat, count, (t_last or 0) - (t_first or 0)))


# ----------------------------------------------------------------------------- runtime

def rt_sender(graph: str, kind: str, n: int, rate: float, ready, go, code: str) -> None:
    sys.path.insert(0, code)
    os.environ["DEPTHPUPPET_GRAPH_DIR"] = graph
    os.environ["DEPTHPUPPET_SNDHWM"] = "100000"
    import messages as msg
    from nodes.runtime import Node


    class Sender(Node):
        def setup(self):
            self.pub = self.publisher("/t", type(make_message(kind)))
            self.stop_pub = self.publisher("/stop", msg.Skeleton)
            self.timer(0.01, self.start)

        def start(self):
            if self.pub.subscriber_count == 0:
                return
            ready.set()
            go.wait()
            time.sleep(0.3)
            template = make_message(kind)
            fields = {a.name: getattr(template, a.name) for a in template.spec.arrays}
            cls = type(template)
            if rate > 0:
                t0 = time.perf_counter()
                for i in range(n):
                    target = t0 + i / rate
                    while (d := target - time.perf_counter()) > 0:
                        time.sleep(d)
                    self.pub.publish(cls(**fields, stamp=time.time()))
            else:
                end = time.perf_counter() + 3.0
                while time.perf_counter() < end:
                    self.pub.publish(cls(**fields, stamp=time.time()))
            self.stop_pub.publish(make_message("skeleton"))
            time.sleep(0.5)
            self.shutdown()

    Sender(name="bench_sender").run()


def rt_receiver(graph: str, kind: str, out, ready, code: str) -> None:
    sys.path.insert(0, code)
    os.environ["DEPTHPUPPET_GRAPH_DIR"] = graph
    import messages as msg
    from nodes.runtime import Node

    class Receiver(Node):
        def setup(self):
            self.lat, self.t_first, self.t_last, self.count = [], None, None, 0
            self.sub = self.subscribe("/t", None, self.on_message, queue=100000)
            self.subscribe("/stop", msg.Skeleton, self.on_stop)
            self.timer(0.5, self.check_idle)  # the end marker may be dropped when the queue overflows

        def on_message(self, m):
            self.lat.append(time.time() - m.pub_time)
            self.t_last = time.perf_counter()
            self.t_first = self.t_first or self.t_last
            self.count += 1

        def check_idle(self):
            if self.t_last and time.perf_counter() - self.t_last > 3.0:
                self.on_stop(None)

        def on_stop(self, m):
            out.put((self.lat, self.count, (self.t_last or 0) - (self.t_first or 0)))
            self.shutdown()

    Receiver(name="bench_receiver").run()


def measure(mode: str, kind: str, n: int, rate: float, code: str = REPO) -> tuple[np.ndarray, float]:
    ctx = mp.get_context("spawn")
    out, ready_r, ready_s, go = ctx.Queue(), ctx.Event(), ctx.Event(), ctx.Event()
    tmp = tempfile.mkdtemp(prefix="dpbench")
    if mode == "raw":
        ep = f"ipc://{tmp}/raw.sock"
        sender = ctx.Process(target=raw_sender, args=(ep, kind, n, rate, ready_s, go))
        receiver = ctx.Process(target=raw_receiver, args=(ep, out, ready_r))
    else:
        sender = ctx.Process(target=rt_sender, args=(tmp, kind, n, rate, ready_s, go, code))
        receiver = ctx.Process(target=rt_receiver, args=(tmp, kind, out, ready_r, code))
    sender.start()
    receiver.start()
    ready_r.wait(30)
    ready_s.wait(30)
    go.set()
    lat, count, span = out.get(timeout=120)
    sender.join(10)
    receiver.join(10)
    return np.asarray(lat) * 1e3, count / span if span > 0 else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=600)
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--baseline", default="", help="a checkout of the code before a change, measured too")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; {args.messages} messages at {args.rate:g} Hz, ipc, 2 processes; "
          f"load average {os.getloadavg()[0]:.1f}")
    modes = [("raw", REPO)] + ([("before", os.path.abspath(args.baseline))] if args.baseline else []) + [("runtime", REPO)]
    rows = []
    for kind in ("skeleton", "mesh"):
        res = {}
        for mode, code in modes:
            lat, _ = measure("raw" if mode == "raw" else "runtime", kind, args.messages, args.rate, code)
            res[mode] = [lat]
        for mode, code in modes:
            _, thr = measure("raw" if mode == "raw" else "runtime", kind, 0, 0, code)
            res[mode].append(thr)
        for mode, _ in modes:
            lat, thr = res[mode]
            rows.append((kind, mode, len(lat), np.median(lat), np.percentile(lat, 99), np.percentile(lat, 25),
                         np.percentile(lat, 75), thr, np.median(lat) / np.median(res["raw"][0]), thr / res["raw"][1]))
    print(f"\n{'payload':9} {'path':8} {'n':>5} {'median ms':>10} {'p99 ms':>8} {'IQR ms':>13} "
          f"{'max msg/s':>10} {'median / raw':>12} {'msg/s / raw':>11}")
    for kind, mode, n, med, p99, q1, q3, thr, ratio, thr_ratio in rows:
        print(f"{kind:9} {mode:8} {n:5d} {med:10.3f} {p99:8.3f} {q1:6.3f}-{q3:6.3f} {thr:10.0f} {ratio:12.2f} {thr_ratio:11.2f}")
    print(f"\n(\"before\": the runtime of {args.baseline}) load average {os.getloadavg()[0]:.1f} after the run;"
          if args.baseline else f"\nload average {os.getloadavg()[0]:.1f} after the run;",
          "target: runtime median <= 1.05x raw (skeleton), <= 1.1x (mesh); throughput >= 80 % of raw")


if __name__ == "__main__":
    main()
