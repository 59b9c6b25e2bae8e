"""End-to-end latency of the demo graph: sensor stamp → the viewer's receipt of /mesh.

    .venv/bin/python tests/benchmarks/bench_latency.py [--duration 20] [--repeats 2] [--only "lag 0"]
        [--baseline ../base]   # also run a checkout of the code before a change, alternating runs

Runs the graph of ``launch/demo.yaml`` for real — a source of the CMU demo take at 30 Hz → clean
(filter on /skeleton) → retarget → filter (/pose check) → skin with the MakeHuman body (13,380
vertices) → viewer rendering headless at 640×480 in its render process — then reads the viewer's ``receipts.csv`` (one line per /mesh received:
source stamp, receipt time). The source is a live-like node (:class:`LiveTakeSource`: stamps
each frame as it publishes it, as a sensor driver does) in place of the demo's replay; the last
scenario keeps the replay (stamps shifted to "now" by ``restamp``). Scenarios:

* ``lag 0`` — the filter without delay: the latency of the machinery (target: median ≤ 10 ms,
  p99 ≤ 25 ms on 2 cores);
* ``lag 0 + record + hz`` — the same with ``depthpuppet bag record -a`` and ``depthpuppet topic hz
  /mesh`` attached: the demo must keep its rate (30 Hz at the viewer, no gaps in the bag);
* ``lag 4`` — the demo's default clean filter, whose output for frame t waits for frame t+4:
  133 ms of designed delay on top;
* ``lag 0, replay source`` — the demo as launched (replay node as the source);
* ``lag 0, 1 frame drawn`` — the viewer stops rendering after one frame: what the render
  process's CPU use costs the pipeline;
* ``lag 0 + foxglove client`` — the ``foxglove`` node attached (launch/foxglove.yaml) with Foxglove's
  reference WebSocket client (tests/foxglove/ws_client.js, npm @foxglove/ws-protocol installed by
  the tests' set-up) subscribed to the character, skeletons, rig, frames and diagnostics;
* ``lag 0 + foxglove stalled`` — the same client stops reading after 30 messages: nothing may stall.

The first 2 s of each run are discarded (start-up). Prints a table; the spread is the range of the
per-run values over the repeats. "drawn fps" counts the frames the viewer drew (its PNG files) per
second of the run; "dropped" is the viewer's own count of /mesh frames it never drew (last
/diagnostics report; "-" for code that does not report it). With ``--baseline DIR`` every run is
made twice, with DIR's code (e.g. ``git worktree add --detach ../base main``) and with this
checkout, alternately, so both see the same load.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import messages as msg  # noqa: E402
from nodes.runtime import Node, Parameter  # noqa: E402
WARMUP_S = 2.0
#: topics in pipeline order: their subscribers' receipt latency (median of the last 300) per stage
STAGES = ("/skeleton", "/skeleton/filtered", "/pose/raw", "/pose", "/mesh")


class LiveTakeSource(Node):
    """Stands in for a live sensor node: publishes the demo take's skeletons at 30 Hz, each stamped
    at the moment it is published (as a camera driver stamps a frame when it is captured), looping.
    (Used by name, ``tests.benchmarks.bench_latency:LiveTakeSource``, in :func:`launch_file`.)"""

    parameters = [Parameter("bag", str, "launch/demo_take.mcap"), Parameter("rate", float, 30.0, range=(1.0, 1000.0))]

    def setup(self) -> None:
        from nodes.bag.player import play_items
        self.frames = [it.message for it in play_items(REPO / self.params.bag, topics=["/skeleton"])]
        self.pub = self.publisher("/skeleton", msg.Skeleton)
        self.timer(1.0 / self.params.rate, self.tick)

    def tick(self) -> None:
        m = self.frames[self.pub.seq % len(self.frames)]
        self.pub.publish(msg.Skeleton(joint_set=m.joint_set, user_id=m.user_id, positions=m.positions,
                                      confidence=m.confidence, stamp=time.time()))



def launch_file(workdir: Path, source: str, foxglove_port: int = 0, repo: Path = REPO) -> Path:
    """The demo graph (launch/demo.yaml), with its replay swapped for the live-like source (and the
    foxglove node of launch/foxglove.yaml when ``foxglove_port``)."""
    import yaml

    desc = yaml.safe_load((repo / "launch" / "demo.yaml").read_text())
    if source == "live":
        desc["nodes"][0] = {"name": "source", "node": "tests.benchmarks.bench_latency:LiveTakeSource",
                            "params": {"bag": "launch/demo_take.mcap"}}
    if foxglove_port:
        desc["nodes"].append({"name": "foxglove", "node": "foxglove", "params": {"port": foxglove_port}})
    path = workdir / "graph.yaml"
    path.write_text(yaml.safe_dump(desc))
    return path


FOXGLOVE_TOPICS = "/mesh,/skeleton,/skeleton/filtered,/rig,/tf,/diagnostics"


def _free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_demo(duration: float, lag: int, attach: bool, workdir: Path, source: str = "live",
             extra: tuple[str, ...] = (), foxglove: str = "", repo: Path = REPO) -> dict:
    env = dict(os.environ, DEPTHPUPPET_GRAPH_DIR=str(workdir / "graph"))
    (workdir / "graph").mkdir(parents=True, exist_ok=True)
    out = workdir / "frames"
    cli = [sys.executable, "-m", "nodes.cli"]
    attached = []
    if attach:
        attached = [subprocess.Popen(cli + ["bag", "record", "-a", "-o", str(workdir / "all.mcap")], env=env, cwd=repo,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
                    subprocess.Popen(cli + ["topic", "hz", "/mesh"], env=env, cwd=repo, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)]
    port = _free_port() if foxglove else 0
    launch = subprocess.Popen(cli + ["launch", str(launch_file(workdir, source, port, repo)), f"out:={out}", "loop:=true",
                                     f"lag:={lag}", "headless:=true", *extra], env=env, cwd=repo, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    receipts = out / "receipts.csv"
    os.environ["DEPTHPUPPET_GRAPH_DIR"] = str(workdir / "graph")
    from nodes.runtime.testing import TopicProbe
    probe = TopicProbe("/diagnostics", msg.Diagnostics)
    probe.__enter__()
    started = time.monotonic()
    # the run's clock starts when the first /mesh reaches the viewer
    while time.monotonic() - started < 60 and not (receipts.exists() and receipts.stat().st_size > 40):
        time.sleep(0.2)
    client = None
    if foxglove:   # Foxglove's reference client, from the cache folder the foxglove tests install it in
        from tests.foxglove.conftest import CACHE, CLIENT_JS
        client_log = open(workdir / "client.jsonl", "w")
        client = subprocess.Popen(["node", str(CLIENT_JS), f"ws://127.0.0.1:{port}", str(workdir / "client"),
                                   FOXGLOVE_TOPICS, "--keep", "0"] + (["--stall-after", "30"] if foxglove == "stalled" else []),
                                  env=dict(env, NODE_PATH=str(CACHE / "node_modules")), stdout=client_log,
                                  stderr=subprocess.STDOUT)
    time.sleep(duration)
    if client is not None:
        client.terminate()
        client.wait(10)
        client_log.close()
    launch.send_signal(signal.SIGINT)
    log, _ = launch.communicate(timeout=30)
    hz_text = ""
    for p in attached:
        p.send_signal(signal.SIGINT)
        try:
            text, _ = p.communicate(timeout=20)
            hz_text += text or ""
        except subprocess.TimeoutExpired:
            p.kill()
    stages = {}
    viewer: dict = {}
    cpu = {d.node: 100.0 * d.stats.get("cpu_s", 0.0) / max(d.uptime, 1e-9) for d in probe.received}
    for d in probe.received:  # the last report of each node: latency of what it receives
        for topic, st in d.stats.get("subscribed", {}).items():
            if topic in STAGES and "latency_ms" in st:
                stages[topic] = (st["latency_ms"]["median"], st["hop_ms"]["median"])
        if d.node == "viewer":
            viewer = d.stats
    probe.__exit__(None, None, None)
    if not receipts.exists() or receipts.stat().st_size < 40:
        raise SystemExit(f"the demo graph delivered no /mesh to the viewer; its output:\n{log[-3000:]}")
    data = np.loadtxt(receipts, delimiter=",", skiprows=1, ndmin=2)
    data = data[data[:, 2] >= data[0, 2] + WARMUP_S]
    latency = data[:, 3]
    receipt = data[:, 2]
    result = {"n": len(latency), "median": float(np.median(latency)), "p99": float(np.percentile(latency, 99)),
              "max": float(latency.max()), "rate": (len(receipt) - 1) / (receipt[-1] - receipt[0]),
              "log": log, "stages": stages, "cpu_percent": cpu,
              "dropped": viewer.get("viewer", {}).get("dropped"), "render_ms": viewer.get("render_ms_median")}
    if foxglove:
        import json
        events = [json.loads(line) for line in (workdir / "client.jsonl").read_text().splitlines() if line.startswith("{")]
        mesh_at = [e["receivedAt"] for e in events if e.get("event") == "message" and e["topic"] == "/mesh"]
        result["client_mesh"] = len(mesh_at)
        result["client_mesh_hz"] = (len(mesh_at) - 1) / (mesh_at[-1] - mesh_at[0]) if len(mesh_at) > 30 else 0.0
        result["client_stalled"] = any(e.get("event") == "stalled" for e in events)
    frames = sorted(out.glob("frame_*.png"))
    result["rendered_fps"] = len(frames) / max(receipt[-1] - receipt[0] + WARMUP_S, 1e-9)
    if attach:
        from nodes.bag.info import bag_info
        info = bag_info(workdir / "all.mcap")
        result["bag_mesh"] = info.topics["/mesh"].count if "/mesh" in info.topics else 0
        result["bag_gaps"] = sum(t.gaps for t in info.topics.values())
        rates = [float(x) for x in re.findall(r"average rate: ([\d.]+) Hz", hz_text)]
        result["hz"] = float(np.median(rates[2:] or rates)) if rates else float("nan")
    return result


def report(name: str, runs: list[dict], attach: bool, foxglove: str = "") -> None:
    med = [r["median"] for r in runs]
    p99 = [r["p99"] for r in runs]
    rate = [r["rate"] for r in runs]
    fps = [r["rendered_fps"] for r in runs]
    dropped = [r["dropped"] for r in runs if r["dropped"] is not None]
    render = [r["render_ms"] for r in runs if r["render_ms"] is not None]
    extra = ""
    if foxglove:
        extra = (f"Foxglove client: /mesh {np.median([r['client_mesh_hz'] for r in runs]):.1f} Hz received"
                 if foxglove == "client" else
                 f"Foxglove client stalled: {all(r['client_stalled'] for r in runs)}")
        extra += f"; foxglove node CPU {np.median([r['cpu_percent'].get('foxglove', np.nan) for r in runs]):.0f} %"
    if attach:
        extra = (f"bag /mesh {min(r['bag_mesh'] for r in runs)}+ msgs, gaps {max(r['bag_gaps'] for r in runs)}; "
                 f"topic hz {np.median([r['hz'] for r in runs]):.1f} Hz")
    dropped_text = f"{int(np.median(dropped))}" if dropped else "-"
    render_text = f"{np.median(render):.1f}" if render else "-"
    print(f"{name:<29} {sum(r['n'] for r in runs):>6} {np.median(med):>7.2f} ({min(med):.2f}-{max(med):.2f})"
          f" {np.median(p99):>7.2f} ({min(p99):.1f}-{max(p99):.1f}) {max(r['max'] for r in runs):>8.1f}"
          f" {np.median(rate):>10.2f} ({min(rate):.1f}-{max(rate):.1f}) {np.median(fps):>10.1f} {dropped_text:>8}"
          f" {render_text:>9}  {extra}")
    stage_text = ", ".join(
        f"{t} {np.median([r['stages'].get(t, (np.nan, np.nan))[0] for r in runs]):.2f}"
        f" (hop {np.median([r['stages'].get(t, (np.nan, np.nan))[1] for r in runs]):.2f})" for t in STAGES)
    print(f"{'':<29} median latency at each stage's receipt, and of its last hop (ms): {stage_text}")
    print(f"{'':<29} load average {os.getloadavg()[0]:.1f} after the run")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds measured per run")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--only", default="", help="run only the scenarios whose name contains this (or one of "
                                                "these, comma-separated; a whole scenario name selects only it)")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a checkout of the code before a change: run it too, alternating with this one")
    args = ap.parse_args()
    import open3d

    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores (shared), "
          f"load average {os.getloadavg()[0]:.1f}; Python {platform.python_version()}, open3d {open3d.__version__}")
    print(f"demo graph, 30 Hz, MakeHuman body (13,380 vertices), viewer 640x480 headless; "
          f"{args.repeats} run(s) x {args.duration:.0f} s per scenario\n")
    scenarios = [("lag 0", 0, False, "live", (), ""), ("lag 0 + record + hz", 0, True, "live", (), ""),
                 ("lag 4 (default)", 4, False, "live", (), ""), ("lag 0, replay source", 0, False, "replay", (), ""),
                 ("lag 0, 1 frame drawn", 0, False, "live", ("max_frames:=1",), ""),
                 ("lag 0 + foxglove client", 0, False, "live", (), "client"),
                 ("lag 0 + foxglove stalled", 0, False, "live", (), "stalled")]
    header = (f"{'scenario':<29} {'msgs':>6} {'median ms':>18} {'p99 ms':>18} {'max ms':>8} "
              f"{'/mesh Hz at viewer':>20} {'drawn fps':>10} {'dropped':>8} {'render ms':>9}  attached")
    print(header)
    print("-" * len(header))
    codes = [("", REPO)] if args.baseline is None else [("before", args.baseline.resolve()), ("after", REPO)]
    for name, lag, attach, source, extra, foxglove in scenarios:
        names = {sc[0] for sc in scenarios}
        if not any(part == name or (part in name and part not in names) for part in args.only.split(",")):
            continue
        runs: dict[str, list] = {label: [] for label, _ in codes}
        for _ in range(args.repeats):
            for label, repo in codes:
                with tempfile.TemporaryDirectory(prefix="bench_latency_") as tmp:
                    runs[label].append(run_demo(args.duration, lag, attach, Path(tmp), source, extra, foxglove, repo))
        for label, _ in codes:
            report(f"{name} {label}".strip(), runs[label], attach, foxglove)
    print("\ntarget (lag 0): median <= 5 ms, p99 <= 12 ms; the viewer draws >= 28 of 30 frames a second;"
          " the demo keeps 30 Hz with record + hz attached")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
