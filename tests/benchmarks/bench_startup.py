"""Cold start: ``depthpuppet launch launch/demo.yaml`` to the first /mesh at the viewer.

    .venv/bin/python tests/benchmarks/bench_startup.py [--repeats 3] [--baseline ../base]

Starts the shipped demo graph headless (bone weights already cached next to the rig: run
``depthpuppet rig build rigs/makehuman/rig.yaml`` once) and measures the wall time from starting
the launcher to the first /mesh (received by a probe subscriber that joins the graph first, as the
viewer does; the viewer's receipt is within a millisecond of it), then stops the graph. Also prints how long ``python -c "import <module>"`` takes for what every node process
imports first. With ``--baseline DIR`` a checkout of the code before a change is measured too,
alternating with this one (same load). Numbers on a shared machine are noisy: median and range.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
TARGET_S = 3.0


def first_mesh(repo: Path, timeout: float = 60.0) -> float:
    sys.path.insert(0, str(REPO))
    import messages as msg
    from nodes.runtime.testing import TopicProbe

    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        out = Path(tmp) / "frames"
        graph = Path(tmp) / "graph"
        graph.mkdir()
        os.environ["DEPTHPUPPET_GRAPH_DIR"] = str(graph)
        env = dict(os.environ)
        with TopicProbe("/mesh", msg.MeshVertices, queue="latest") as probe:
            t0 = time.perf_counter()
            launch = subprocess.Popen([sys.executable, "-m", "nodes.cli", "launch", "launch/demo.yaml", f"out:={out}",
                                       "headless:=true"], cwd=repo, env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL)
            elapsed = float("nan")
            while time.perf_counter() - t0 < timeout and launch.poll() is None:
                if probe.received:
                    elapsed = time.perf_counter() - t0
                    break
                time.sleep(0.005)
        launch.send_signal(signal.SIGINT)
        try:
            launch.wait(timeout=30)
        except subprocess.TimeoutExpired:
            launch.kill()
        return elapsed


def import_time(repo: Path, module: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", f"import {module}"], cwd=repo, check=True)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", type=Path, default=None)
    args = ap.parse_args()
    codes = [("", REPO)] if args.baseline is None else [("before", args.baseline.resolve()), ("after", REPO)]
    print(f"{os.cpu_count()} cores (shared), load average {os.getloadavg()[0]:.1f}\n")
    times: dict[str, list[float]] = {label: [] for label, _ in codes}
    imports: dict[str, dict[str, list[float]]] = {label: {} for label, _ in codes}
    modules = ("nodes.cli", "nodes.runtime", "nodes.skin.node", "nodes.viewer.node", "nodes.viewer.scene")
    for _ in range(args.repeats):
        for label, repo in codes:
            times[label].append(first_mesh(repo))
            for m in modules:
                imports[label].setdefault(m, []).append(import_time(repo, m))
    for label, _ in codes:
        t = np.asarray(times[label])
        print(f"{label or 'this checkout':<14} launch -> first /mesh at the viewer: {np.nanmedian(t):.2f} s "
              f"({np.nanmin(t):.2f}-{np.nanmax(t):.2f}, {args.repeats} runs)")
        print("  python -c 'import M' (s): " + ", ".join(f"{m} {np.median(v):.2f}" for m, v in imports[label].items()))
    print(f"\nload average {os.getloadavg()[0]:.1f} after the runs; target: first /mesh <= {TARGET_S:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
