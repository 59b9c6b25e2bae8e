"""Items 6 and 7: another local user (created by the test) can neither pre-plant the discovery
folder nor reach the graph, whatever the domain's length."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

import messages as msg
from nodes.runtime import Node, UserError
from nodes.runtime.discovery import Directory, graph_dir
from nodes.runtime.testing import TopicProbe, spawn, wait_until
from tests.hardening.conftest import run_as

pytestmark = pytest.mark.timeout(120)

#: run by the other user with the system's python (stdlib only): what can it see and reach?
PROBE = r"""
import json, os, socket, sys
root = sys.argv[1]
out = {}
for what in ("", "nodes", "ep"):
    try:
        out["list " + what] = sorted(os.listdir(os.path.join(root, what)))
    except OSError as e:
        out["list " + what] = type(e).__name__
try:
    with open(os.path.join(root, "nodes", "evil.1.000001.json"), "w") as f:
        f.write("{}")
    out["inject"] = "written"
except OSError as e:
    out["inject"] = type(e).__name__
for ep in sys.argv[2:]:
    s = socket.socket(socket.AF_UNIX if ep.startswith("ipc://") else socket.AF_INET)
    try:
        s.settimeout(2)
        if ep.startswith("ipc://"):
            s.connect(ep[6:])
        else:
            host, port = ep[6:].rsplit(":", 1)
            s.connect((host, int(port)))
        out[ep] = "connected"
    except OSError as e:
        out[ep] = type(e).__name__
    finally:
        s.close()
print(json.dumps(out))
"""


@pytest.fixture
def shared_tmp():
    """A sticky world-writable folder like /tmp, where both users may create folders."""
    d = Path("/tmp") / f"dp-shared-{uuid.uuid4().hex[:8]}"
    d.mkdir()
    d.chmod(0o1777)
    yield d
    shutil.rmtree(d, ignore_errors=True)


def probe_as(user: str, root: Path, endpoints: list[str]) -> dict:
    r = run_as(user, "/usr/bin/python3", "-c", PROBE, str(root), *endpoints)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_a_discovery_folder_planted_by_another_user_is_refused(other_user, shared_tmp, monkeypatch):
    name, uid, gid = other_user
    base = shared_tmp / f"depthpuppet-{os.getuid()}"
    # the other user prepares the folder the graph would use, open to everyone
    r = run_as(name, "/bin/sh", "-c", f"mkdir -m 0777 {base} && mkdir -m 0777 {base}/default")
    assert r.returncode == 0, r.stderr
    env = {"TMPDIR": str(shared_tmp), "DEPTHPUPPET_GRAPH_DIR": "", "XDG_RUNTIME_DIR": ""}
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker"], env=env) as talker:
        code = talker.wait(timeout=60)
    assert code == 2, talker.output
    assert talker.output.startswith(f"depthpuppet: {base}: refusing to use this graph folder: owned by uid {uid}")
    assert "Traceback" not in talker.output and len(talker.lines) == 1
    # nothing of ours went into it
    assert os.listdir(base / "default") == []


def test_a_world_writable_folder_of_our_own_is_refused_and_a_readable_one_tightened(tmp_path, monkeypatch):
    lax = tmp_path / "lax"
    lax.mkdir()
    lax.chmod(0o777)
    monkeypatch.setenv("DEPTHPUPPET_GRAPH_DIR", str(lax))
    with pytest.raises(UserError, match="mode 0777: others may write into it"):
        graph_dir()
    readable = tmp_path / "readable"
    readable.mkdir()
    readable.chmod(0o755)
    monkeypatch.setenv("DEPTHPUPPET_GRAPH_DIR", str(readable))
    d = graph_dir()
    for p in (d, d / "nodes", d / "ep"):
        assert stat.S_IMODE(p.stat().st_mode) == 0o700, p
    link = tmp_path / "link"
    link.symlink_to(readable)
    monkeypatch.delenv("DEPTHPUPPET_GRAPH_DIR")
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    (tmp_path / "depthpuppet").symlink_to(readable)
    with pytest.raises(UserError, match="a symlink"):
        graph_dir()


def test_default_folders_are_0700_from_the_base_down(tmp_path, monkeypatch):
    monkeypatch.delenv("DEPTHPUPPET_GRAPH_DIR")
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    monkeypatch.setenv("DEPTHPUPPET_DOMAIN", "lab-2")
    d = graph_dir()
    assert d == tmp_path / "depthpuppet" / "lab-2"
    for p in (tmp_path / "depthpuppet", d, d / "nodes", d / "ep"):
        assert stat.S_IMODE(p.stat().st_mode) == 0o700, p


@pytest.mark.parametrize("domain", ["x" * 65, "../escape", "a/b", ".", "dom ain", "dom\u00e4in"])
def test_bad_domains_are_one_line_errors(domain, monkeypatch):
    monkeypatch.delenv("DEPTHPUPPET_GRAPH_DIR")
    monkeypatch.setenv("DEPTHPUPPET_DOMAIN", domain)
    with pytest.raises(UserError, match="DEPTHPUPPET_DOMAIN=.*expected 1-64 letters"):
        graph_dir()


def test_a_long_domain_stays_on_private_ipc_and_another_user_reaches_nothing(other_user, shared_tmp, monkeypatch):
    """The first wave fell back to tcp://127.0.0.1 when the ipc path got long: another user read
    378 messages in 3 s. Now the sockets go to a short private folder, and the other user can
    neither list the graph, inject a record, nor connect."""
    name, uid, _gid = other_user
    # a long XDG_RUNTIME_DIR, open to all for reading (so only our own folders protect the graph),
    # and the longest domain; the short socket folder goes to TMPDIR, also shared
    runtime = shared_tmp / ("r" * 50)
    runtime.mkdir()
    runtime.chmod(0o755)
    env = {"DEPTHPUPPET_GRAPH_DIR": "", "XDG_RUNTIME_DIR": str(runtime), "DEPTHPUPPET_DOMAIN": "d" * 64,
           "TMPDIR": str(shared_tmp)}
    for k, v in env.items():
        monkeypatch.setenv(k, v) if v else monkeypatch.delenv(k, raising=False)
    root = graph_dir()
    with spawn(["depthpuppet", "run", "tests.runtime.example_nodes:Talker", "-p", "rate=100"], env=env) as talker:
        rec = wait_until(lambda: [r for r in Directory(root).records() if r.name == "talker"], 30,
                         message="talker registered")[0]
        endpoints = list(rec.endpoints.values())
        assert all(ep.startswith("ipc://") and len(ep) - 6 <= 107 for ep in endpoints), endpoints
        assert all(ep.startswith(f"ipc://{shared_tmp}/depthpuppet-{os.getuid()}/ep-") for ep in endpoints)
        with TopicProbe("/skeleton", msg.Skeleton) as probe:  # we, the owner, get the data
            probe.wait_for(20, timeout=30)
        seen = probe_as(name, root, endpoints)
        print(seen)
        assert seen["list "] == seen["list nodes"] == seen["list ep"] == "PermissionError"
        assert seen["inject"] == "PermissionError"
        assert all(seen[ep] in ("PermissionError", "FileNotFoundError") for ep in endpoints), seen
        for ep in endpoints:  # the socket folder, wherever it is, is ours and closed
            folder = Path(ep[6:]).parent
            st = folder.stat()
            assert st.st_uid == os.getuid() and stat.S_IMODE(st.st_mode) == 0o700
        assert talker.popen.poll() is None
