"""Fixtures of the adversarial tests: a small tmpfs, a throwaway second local user, two network
namespaces joined by a veth pair. Each is made by the test and removed afterwards; a test that
needs one skips cleanly where the machine does not allow it (not root, no ``ip netns``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid
from pathlib import Path

import pytest


def _run(*cmd: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, check=check, timeout=60)


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 2 MiB tmpfs mounted on a fresh folder (the full disk)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mnt = tmp_path / "tmpfs"
    mnt.mkdir()
    r = _run("mount", "-t", "tmpfs", "-o", "size=2m,mode=0700", "tmpfs", str(mnt), check=False)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        _run("umount", "-l", str(mnt), check=False)


@pytest.fixture
def other_user():
    """A throwaway local user (name, uid, gid), deleted afterwards; commands run as it with runuser."""
    if os.geteuid() != 0 or not shutil.which("useradd") or not shutil.which("runuser"):
        pytest.skip("creating a second local user needs root, useradd and runuser")
    name = f"dpx{uuid.uuid4().hex[:8]}"
    r = _run("useradd", "--no-create-home", "--shell", "/bin/sh", name, check=False)
    if r.returncode != 0:
        pytest.skip(f"useradd refused: {r.stderr.strip()}")
    import pwd
    entry = pwd.getpwnam(name)
    try:
        yield entry.pw_name, entry.pw_uid, entry.pw_gid
    finally:
        _run("pkill", "-KILL", "-u", name, check=False)  # only that throwaway user's processes
        _run("userdel", "-f", name, check=False)


def run_as(user: str, *cmd: str, env: dict | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run ``cmd`` as ``user`` (a login-free runuser), with a minimal environment plus ``env``."""
    base = {"PATH": "/usr/bin:/bin", "HOME": "/tmp", "PYTHONDONTWRITEBYTECODE": "1"}
    envs = [f"{k}={v}" for k, v in {**base, **(env or {})}.items()]
    return subprocess.run(["runuser", "-u", user, "--", "env", "-i", *envs, *cmd],
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def netns_pair():
    """Two network namespaces joined by a veth pair with private addresses 10.231.7.1 and .2 (/30),
    only inside the namespaces. Yields (ns_a, ip_a, ns_b, ip_b); everything is deleted afterwards."""
    if os.geteuid() != 0 or not shutil.which("ip"):
        pytest.skip("network namespaces need root and iproute2")
    tag = uuid.uuid4().hex[:6]
    a, b = f"dpa{tag}", f"dpb{tag}"
    made: list[str] = []
    try:
        for ns in (a, b):
            r = _run("ip", "netns", "add", ns, check=False)
            if r.returncode != 0:
                pytest.skip(f"ip netns is not permitted here: {r.stderr.strip()}")
            made.append(ns)
        steps = [
            ("ip", "link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}"),
            ("ip", "link", "set", f"va{tag}", "netns", a),
            ("ip", "link", "set", f"vb{tag}", "netns", b),
            ("ip", "-n", a, "addr", "add", "10.231.7.1/30", "dev", f"va{tag}"),
            ("ip", "-n", b, "addr", "add", "10.231.7.2/30", "dev", f"vb{tag}"),
            ("ip", "-n", a, "link", "set", f"va{tag}", "up"),
            ("ip", "-n", b, "link", "set", f"vb{tag}", "up"),
            ("ip", "-n", a, "link", "set", "lo", "up"),
            ("ip", "-n", b, "link", "set", "lo", "up"),
        ]
        for step in steps:
            r = _run(*step, check=False)
            if r.returncode != 0:
                pytest.skip(f"{' '.join(step)}: {r.stderr.strip()}")
        yield a, "10.231.7.1", b, "10.231.7.2"
    finally:
        for ns in made:
            _run("ip", "netns", "pids", ns, check=False)
            pids = _run("ip", "netns", "pids", ns, check=False).stdout.split()
            for pid in pids:  # processes the test started inside the namespace
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            _run("ip", "netns", "delete", ns, check=False)


REPO = Path(__file__).resolve().parents[2]
