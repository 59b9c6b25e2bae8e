"""Item 1: ``bag record`` on a disk that fills up (a real 2 MiB tmpfs) or hits another write error
stops with one line and a non-zero status, and leaves a closed bag that ``bag info`` and a plain
``mcap`` reader open without flags, holding everything up to at most the last second."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys

import pytest
from mcap.reader import make_reader

from nodes.bag.bagfile import BagWriteError, BagWriter
from nodes.runtime.testing import spawn, wait_until
import messages as msg
import numpy as np

pytestmark = pytest.mark.timeout(180)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nodes.cli", *args], capture_output=True, text=True, timeout=60)


def check_bag(path) -> dict:
    """What bag info (no flags) and the mcap library's own reader say about ``path``."""
    r = cli("bag", "info", str(path), "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    with open(path, "rb") as f:
        plain = list(make_reader(f).iter_messages())
    assert len(plain) == info["messages"]
    info["log_times"] = sorted(m.log_time * 1e-9 for _s, _c, m in plain)
    return info


def test_record_on_a_full_disk_stops_with_one_line_and_keeps_the_bag(small_tmpfs):
    bag = small_tmpfs / "take.mcap"
    # 2000-vertex meshes at 30 Hz: ~0.75 MB/s, the 2 MiB disk is full within seconds
    with spawn(["depthpuppet", "run", "tests.bag.helper_nodes:MeshTalker", "-p", "rate=30", "-p", "count=100000",
                "-p", "vertices=2000"]) as talker, \
            spawn(["depthpuppet", "bag", "record", "-o", str(bag), "/mesh", "/skeleton"]) as recorder:
        code = recorder.wait(timeout=120)
        assert talker.popen.poll() is None  # the graph is unaffected
    out = recorder.output
    print(out)
    assert code != 0, out
    assert "Traceback" not in out
    errors = [line for line in recorder.lines if "ERROR" in line]
    assert len(errors) == 1 and "No space left on device" in errors[0], out
    info = check_bag(bag)
    assert info["closed"] is True and info["truncated_at"] is None
    meta = info["metadata"]["depthpuppet.recording"]
    assert meta["stopped_by"] == "write error: No space left on device"
    assert info["messages"] == int(meta["messages_saved"]) > 20
    assert info["gaps"] == 0
    # everything received until the failure is in the bag, but at most the last second
    loss = float(meta["failed_at"]) - info["log_times"][-1]
    print(f"stored {info['messages']} messages ({os.path.getsize(bag)} bytes); lost the last {loss:.3f} s; "
          f"{meta['messages_lost_at_stop']} messages of the chunk in progress lost")
    assert 0 <= loss <= 1.0, loss


def test_sigint_while_recording_to_a_nearly_full_disk_closes_cleanly(small_tmpfs):
    """Someone else fills the disk while we record: the space reserved ahead of the data still
    takes the chunk in progress and the summary, so Ctrl-C closes the bag with everything received
    (status 0); should the reserve not hold it, the stop is the one-line error of a write failure."""
    with spawn(["depthpuppet", "run", "tests.bag.helper_nodes:MeshTalker", "-p", "rate=30", "-p", "count=100000",
                "-p", "vertices=200"]), \
            spawn(["depthpuppet", "bag", "record", "-o", str(small_tmpfs / "take.mcap"), "/mesh", "/skeleton",
                   "--chunk-seconds", "30", "--chunk-size", "65536"]) as recorder:
        recorder.wait_for_output("recording", timeout=60)
        wait_until(lambda: (small_tmpfs / "take.mcap").stat().st_size > 70_000, 30)  # a chunk or more
        filler = small_tmpfs / "filler"
        try:
            with open(filler, "wb") as f:  # take what is left of the disk
                while True:
                    f.write(b"\0" * 4096)
                    f.flush()
        except OSError:
            pass
        import time
        deadline = time.monotonic() + 3
        while time.monotonic() < deadline and recorder.popen.poll() is None:
            time.sleep(0.1)  # let a second of messages collect in the chunk in progress
        if recorder.popen.poll() is None:
            recorder.popen.send_signal(signal.SIGINT)
        code = recorder.wait(timeout=30)
    out = recorder.output
    print(out)
    assert "Traceback" not in out
    info = check_bag(small_tmpfs / "take.mcap")
    assert info["closed"] is True and info["messages"] > 30
    errors = [line for line in recorder.lines if "ERROR" in line]
    if code == 0:
        assert not errors
        import re
        assert f"wrote {small_tmpfs / 'take.mcap'}: {info['messages']} messages" in out  # all it received
    else:
        assert len(errors) == 1 and "write failed" in errors[0]


def _limit_file_size() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead of killing us
    resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))


def test_other_write_errors_take_the_same_path(tmp_path):
    """EFBIG (a file-size limit): another write error, the same clean stop."""
    script = f"""
import numpy as np, messages as msg, sys
from nodes.bag.bagfile import BagWriter, BagWriteError
w = BagWriter({str(tmp_path / 'big.mcap')!r}, chunk_size=16384)
try:
    for i in range(100000):
        w.add('/mesh', msg.MeshVertices(vertices=np.zeros((500, 3), np.float32), stamp=1000.0 + i / 30))
except BagWriteError as e:
    print('ERROR', e); sys.exit(2)
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, preexec_fn=_limit_file_size,
                       timeout=60)
    print(r.stdout, r.stderr)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "write failed (File too large)" in r.stdout
    info = check_bag(tmp_path / "big.mcap")
    assert info["closed"] and info["messages"] > 10


def test_writer_refuses_a_folder_and_an_unwritable_place(tmp_path):
    with pytest.raises(BagWriteError.__mro__[1], match="cannot write: is a directory"):
        BagWriter(tmp_path)
    with pytest.raises(BagWriteError.__mro__[1], match="cannot write: No such file or directory"):
        BagWriter(tmp_path / "missing" / "x.mcap")
