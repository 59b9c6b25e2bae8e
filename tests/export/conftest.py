"""Fixtures of the export tests: real Blender (Debian's ``blender``, headless) and the Khronos glTF
validator (npm ``gltf-validator`` run with node), installed here when missing and we are root;
a test skips only when they cannot be had."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent
BLENDER_SCRIPT = HERE / "blender_import.py"
VALIDATOR_VERSION = "2.0.0-dev.3.10"
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "depthpuppet"


REPO = HERE.parents[1]


@pytest.fixture(scope="session", autouse=True)
def in_repo_root():
    """The export tests name repository files as a user does from the root (rigs/…, launch/…)."""
    old = Path.cwd()
    os.chdir(REPO)
    yield
    os.chdir(old)


def _apt_install(package: str) -> None:
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-qq"], env=env, capture_output=True, timeout=900)
    subprocess.run(["apt-get", "install", "-y", "-qq", "--no-install-recommends", package], env=env,
                   capture_output=True, timeout=1800)


@pytest.fixture(scope="session")
def blender() -> str:
    exe = shutil.which("blender")
    if exe is None:
        _apt_install("blender")
        exe = shutil.which("blender")
    if exe is None:
        pytest.skip("Debian's blender is not installed and could not be installed (apt-get install blender)")
    # Blender's glTF add-on imports numpy from the system Python (Debian: python3-numpy, only a
    # Recommends of the blender package)
    probe = [exe, "-b", "--factory-startup", "--python-exit-code", "3", "--python-expr", "import numpy"]
    if subprocess.run(probe, capture_output=True, timeout=300).returncode != 0:
        _apt_install("python3-numpy")
        if subprocess.run(probe, capture_output=True, timeout=300).returncode != 0:
            pytest.skip("Blender's Python has no numpy (apt-get install python3-numpy) and it could not be installed")
    return exe


@pytest.fixture(scope="session")
def blender_import(blender, tmp_path_factory):
    """``blender_import(mode, path, mesh_frames=())`` -> what Blender's importer made of the file,
    converted back to the file's frame (+y up): keyframes, fps, bones, heads (K, B, 3), mesh."""
    out_dir = tmp_path_factory.mktemp("blender")

    def run(mode: str, path: Path, mesh_frames=()) -> dict:
        out = out_dir / f"{Path(path).stem}.{mode}.json"
        cmd = [blender, "-b", "--factory-startup", "--python-exit-code", "3", "--python", str(BLENDER_SCRIPT),
               "--", mode, str(path), str(out), ",".join(str(k) for k in mesh_frames)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0 and "BLENDER_EXPORT_OK" in proc.stdout, proc.stdout[-3000:] + proc.stderr[-3000:]
        doc = json.loads(out.read_text())
        to_file = lambda flat: (lambda a: np.stack([a[:, 0], a[:, 2], -a[:, 1]], axis=1))(
            np.asarray(flat, dtype=np.float64).reshape(-1, 3))
        doc["heads"] = np.stack([to_file(h) for h in doc["heads"]]) if doc["heads"] else np.zeros((0, 0, 3))
        doc["mesh"] = {int(k): to_file(v) for k, v in doc["mesh"].items()}
        if "rest_vertices" in doc:
            doc["rest_vertices"] = to_file(doc["rest_vertices"])
        doc["keyframes"] = np.asarray(doc["keyframes"], dtype=np.float64)
        return doc

    return run


@pytest.fixture(scope="session")
def gltf_validator() -> list[str]:
    """Command prefix that validates a glTF file and prints the JSON report (Khronos validator)."""
    node = shutil.which("node")
    if node is None:
        _apt_install("nodejs")
        node = shutil.which("node")
    npm = shutil.which("npm")
    if npm is None:
        _apt_install("npm")
        npm = shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node/npm not installed and could not be installed")
    prefix = CACHE / "npm"
    module = prefix / "node_modules" / "gltf-validator"
    if not (module / "package.json").exists():
        prefix.mkdir(parents=True, exist_ok=True)
        proc = subprocess.run([npm, "install", "--no-audit", "--no-fund", "--prefix", str(prefix),
                               f"gltf-validator@{VALIDATOR_VERSION}"], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0 or not (module / "package.json").exists():
            pytest.skip(f"npm could not install gltf-validator: {proc.stderr.strip()[-300:]}")
    script = HERE / "validate_gltf.js"
    return [node, str(script), str(module)]


def validate_gltf(cmd: list[str], path: Path) -> dict:
    proc = subprocess.run([*cmd, str(path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr
    return json.loads(proc.stdout)


@pytest.fixture(scope="session")
def python_exe() -> str:
    return sys.executable
