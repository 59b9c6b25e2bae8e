"""Real peers for the Foxglove tests: Foxglove's reference WebSocket client (npm ``@foxglove/ws-protocol``,
run with node) and headless Chromium. The set-up installs them (npm into a cache folder, Chromium with
apt as root) and skips only when they cannot be installed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
CLIENT_JS = HERE / "ws_client.js"
WS_PROTOCOL = "@foxglove/ws-protocol@0.8.0"
WS = "ws@8"
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "depthpuppet" / "foxglove-client"


def _apt_install(*packages: str) -> bool:
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return False
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for cmd in (["apt-get", "install", "-y", "-qq", "--no-install-recommends", *packages],
                ["apt-get", "update", "-qq"],
                ["apt-get", "install", "-y", "-qq", "--no-install-recommends", *packages]):
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1200)
        if r.returncode == 0 and cmd[1] == "install":
            return True
    return False


@pytest.fixture(scope="session")
def node_bin() -> str:
    node = shutil.which("node")
    if node is None and _apt_install("nodejs", "npm"):
        node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed and could not be installed (apt-get install nodejs npm)")
    return node


@pytest.fixture(scope="session")
def ws_client(node_bin) -> list[str]:
    """The command that runs tests/foxglove/ws_client.js (``+ [url, out_dir, topics, …]``) with the
    reference client installed in the cache folder."""
    marker = CACHE / "node_modules" / "@foxglove" / "ws-protocol" / "package.json"
    if not marker.exists() or json.loads(marker.read_text()).get("version") != WS_PROTOCOL.rsplit("@", 1)[1]:
        npm = shutil.which("npm")
        if npm is None:
            pytest.skip("npm not found: cannot install the Foxglove reference client")
        CACHE.mkdir(parents=True, exist_ok=True)
        r = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--silent", "--prefix", str(CACHE),
                            WS_PROTOCOL, WS], capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            pytest.skip(f"npm install {WS_PROTOCOL} failed: {r.stderr.strip()[-300:]}")
    return [node_bin, str(CLIENT_JS)]


@pytest.fixture(scope="session")
def ws_client_env() -> dict:
    return dict(os.environ, NODE_PATH=str(CACHE / "node_modules"))


@pytest.fixture(scope="session")
def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None and _apt_install("chromium"):
        exe = shutil.which("chromium")
    if exe is None:
        pytest.skip("chromium is not installed and could not be installed (apt-get install chromium)")
    return exe


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "nodes.cli", *args]


REPO = HERE.parents[1]
#: Foxglove channels the live test subscribes to
LIVE_TOPICS = ("/mesh", "/skeleton", "/skeleton/filtered", "/rig", "/tf", "/depth", "/depth/calibration",
               "/depth/points", "/diagnostics")


class DemoRun:
    """What one run of the demo graph with the foxglove node (and a recorder, and the real OpenNI2
    Dummy camera for /depth) left: the reference client's events and saved messages, the graph's own
    /mesh as a TopicProbe saw it, and the recorded bag."""

    def __init__(self, work: Path) -> None:
        self.work = work
        self.client_dir = work / "client"
        self.bag = work / "take.mcap"
        self.events: list[dict] = []
        self.mesh: list = []
        self.topology = None
        self.launch_output = ""
        self.exit_code = None

    def messages(self, topic: str) -> list[dict]:
        return [e for e in self.events if e.get("event") == "message" and e["topic"] == topic]

    def saved(self, topic: str) -> list[Path]:
        stem = topic.replace("/", "_")
        return sorted(self.client_dir.glob(f"{stem}.*.bin"), key=lambda p: int(p.name.split(".")[-2]))


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory, ws_client, ws_client_env) -> DemoRun:
    """Run launch/demo.yaml + launch/foxglove.yaml (+ launch/logging.yaml and the Dummy camera) once,
    with Foxglove's reference client connected for the whole take."""
    import yaml

    import messages as msg
    from nodes.runtime.testing import Spawned, TopicProbe, spawn, wait_until

    run = DemoRun(tmp_path_factory.mktemp("foxglove_demo"))
    graph = run.work / "graph"
    graph.mkdir()
    launch = run.work / "graph.yaml"
    launch.write_text(yaml.safe_dump({
        "include": [
            {"file": str(REPO / "launch" / "demo.yaml"),
             "args": {"out": str(run.work / "frames"), "headless": "true", "max_frames": 1}},
            {"file": str(REPO / "launch" / "foxglove.yaml"), "args": {"foxglove_port": 0}},
            {"file": str(REPO / "launch" / "logging.yaml"), "args": {"take": str(run.bag)}},
        ],
        "nodes": [{"name": "camera", "node": "sensor_openni2", "params": {"uri": "dummy", "skeleton": "off"}}],
    }))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DEPTHPUPPET_GRAPH_DIR", str(graph))
        with TopicProbe("/mesh", msg.MeshVertices, queue=10000) as mesh_probe, \
                TopicProbe("/mesh/topology", msg.MeshTopology) as topo_probe, \
                spawn(["depthpuppet", "launch", str(launch)]) as graph_proc:
            text = graph_proc.wait_for_output("Foxglove WebSocket server on ws://", timeout=60)
            port = int(text.split("Foxglove WebSocket server on ws://127.0.0.1:")[1].split()[0])
            client = Spawned([*ws_client, f"ws://127.0.0.1:{port}", str(run.client_dir), ",".join(LIVE_TOPICS),
                              "--keep", "40"], env={"NODE_PATH": ws_client_env["NODE_PATH"]})
            try:
                run.exit_code = graph_proc.wait(timeout=180)   # the viewer ends the demo after the take
            finally:
                client.kill()
            run.launch_output = graph_proc.output
            run.mesh = mesh_probe.received
            wait_until(lambda: topo_probe.received, 5, message="/mesh/topology")
            run.topology = topo_probe.received[-1]
    for line in client.lines:
        if line.startswith("{"):
            run.events.append(json.loads(line))
    return run
