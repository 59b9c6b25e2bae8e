"""Item 10: ``run.sh`` waits for another apt process's lock instead of failing at once."""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import threading
import time

import pytest

from tests.hardening.conftest import REPO


def test_apt_waits_for_the_lock_another_process_holds():
    if os.geteuid() != 0 or not shutil.which("apt-get") or not os.path.exists("/var/lib/dpkg/lock-frontend"):
        pytest.skip("needs root and apt")
    functions = subprocess.run(["bash", "-c", f"sed -n '/^log()/p;/^apt_wait()/,/^}}/p' {REPO / 'run.sh'}"],
                               capture_output=True, text=True, check=True).stdout
    assert "apt_wait()" in functions
    held = threading.Event()

    def hold() -> None:  # what a running apt/dpkg does: a POSIX lock on the frontend lock file
        with open("/var/lib/dpkg/lock-frontend", "w") as f:
            fcntl.lockf(f, fcntl.LOCK_EX)
            held.set()
            time.sleep(9.0)  # longer than apt's own 5 s lock timeout: the retry loop must wait

    holder = threading.Thread(target=hold)
    holder.start()
    held.wait(10)
    t0 = time.monotonic()
    # an installed package: apt takes the lock, finds nothing to do
    r = subprocess.run(["bash", "-c", functions + "\napt_wait install -y -qq --no-install-recommends libgomp1"],
                       capture_output=True, text=True, timeout=120)
    elapsed = time.monotonic() - t0
    holder.join()
    assert r.returncode == 0, r.stderr
    assert "another apt process holds the package lock; waiting for it" in r.stderr
    assert elapsed >= 8.0, elapsed  # it waited for the holder, it did not fail at once
