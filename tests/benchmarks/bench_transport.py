"""Transport benchmark: raw pyzmq pub/sub (the baseline) against the runtime's publish→callback.

    .venv/bin/python tests/benchmarks/bench_transport.py [--messages 600] [--rate 30]

Two processes per measurement, on this machine, in the same run: a sender and a receiver.
Latency is receipt time minus send time (one clock: same host). Payloads: a 15-joint Skeleton and
a 13,380-vertex MeshVertices (the MakeHuman body). Throughput: the sender publishes as fast as it
can for 3 s and the receiver counts what it gets.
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

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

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

def rt_sender(graph: str, kind: str, n: int, rate: float, ready, go) -> None:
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


def rt_receiver(graph: str, kind: str, out, ready) -> None:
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


def measure(mode: str, kind: str, n: int, rate: float) -> tuple[np.ndarray, float]:
    ctx = mp.get_context("spawn")
    out, ready_r, ready_s, go = ctx.Queue(), ctx.Event(), ctx.Event(), ctx.Event()
    tmp = tempfile.mkdtemp(prefix="dpbench")
    if mode == "raw":
        ep = f"ipc://{tmp}/raw.sock"
        sender = ctx.Process(target=raw_sender, args=(ep, kind, n, rate, ready_s, go))
        receiver = ctx.Process(target=raw_receiver, args=(ep, out, ready_r))
    else:
        sender = ctx.Process(target=rt_sender, args=(tmp, kind, n, rate, ready_s, go))
        receiver = ctx.Process(target=rt_receiver, args=(tmp, kind, out, ready_r))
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
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; {args.messages} messages at {args.rate:g} Hz, ipc, 2 processes")
    rows = []
    for kind in ("skeleton", "mesh"):
        res = {}
        for mode in ("raw", "runtime"):
            lat, _ = measure(mode, kind, args.messages, args.rate)
            _, thr = measure(mode, kind, 0, 0)
            res[mode] = (lat, thr)
        for mode in ("raw", "runtime"):
            lat, thr = res[mode]
            rows.append((kind, mode, len(lat), np.median(lat), np.percentile(lat, 99), np.percentile(lat, 25),
                         np.percentile(lat, 75), thr, np.median(lat) / np.median(res["raw"][0])))
    print(f"\n{'payload':9} {'path':8} {'n':>5} {'median ms':>10} {'p99 ms':>8} {'IQR ms':>13} "
          f"{'max msg/s':>10} {'median / raw':>12}")
    for kind, mode, n, med, p99, q1, q3, thr, ratio in rows:
        print(f"{kind:9} {mode:8} {n:5d} {med:10.3f} {p99:8.3f} {q1:6.3f}-{q3:6.3f} {thr:10.0f} {ratio:12.2f}")


if __name__ == "__main__":
    main()
