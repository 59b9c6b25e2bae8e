"""Item 2: importers refuse bad numbers — NaN/inf anywhere, impossible frame counts and frame
times — with one line naming file, line and field, exit non-zero, and write no bag."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

pytestmark = pytest.mark.timeout(120)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nodes.cli", *args], capture_output=True, text=True, timeout=60)


def motion_line(lines: list[str]) -> int:
    return next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time")) + 1  # 0-based first frame


def mutate(text: str, case: str) -> str:
    lines = text.splitlines()
    first = motion_line(lines)
    frames_at = first - 2
    if case == "nan":
        row = lines[first + 40].split()
        row[7] = "nan"
        lines[first + 40] = " ".join(row)
    elif case == "inf":
        row = lines[first + 3].split()
        row[0] = "inf"
        lines[first + 3] = " ".join(row)
    elif case == "overflow":
        row = lines[first].split()
        row[2] = "1e400"
        lines[first] = " ".join(row)
    elif case == "negative_frame_time":
        lines[first - 1] = "Frame Time: -0.01"
    elif case == "zero_frame_time":
        lines[first - 1] = "Frame Time: 0"
    elif case == "nan_frame_time":
        lines[first - 1] = "Frame Time: nan"
    elif case == "zero_frames":
        lines[frames_at] = "Frames: 0"
    elif case == "negative_frames":
        lines[frames_at] = "Frames: -5"
    elif case == "too_many_frames":
        lines[frames_at] = "Frames: 99999999"
    elif case == "word_in_data":
        row = lines[first + 1].split()
        row[4] = "oops"
        lines[first + 1] = " ".join(row)
    elif case == "nan_offset":
        i = next(i for i, ln in enumerate(lines) if "OFFSET" in ln and i > 5)
        lines[i] = "OFFSET nan 0 0"
    return "\n".join(lines) + "\n"


EXPECTED = {
    "nan": r"line (\d+): MOTION: value 8 \(joint LHipJoint, Yrotation\) is 'nan'; every value must be a finite number",
    "inf": r"line (\d+): MOTION: value 1 \(joint Hips, Xposition\) is 'inf'",
    "overflow": r"line (\d+): MOTION: value 3 \(joint Hips, Zposition\) is '1e400'",
    "negative_frame_time": r"line (\d+): Frame Time: -0.01: expected seconds per frame between",
    "zero_frame_time": r"line (\d+): Frame Time: 0: expected seconds per frame",
    "nan_frame_time": r"line (\d+): Frame Time: nan: expected seconds per frame",
    "zero_frames": r"line (\d+): Frames: 0: expected at least 1 frame",
    "negative_frames": r"line (\d+): Frames: -5: expected at least 1 frame",
    "too_many_frames": r"MOTION: header says 99999999 frames, file has \d+",
    "word_in_data": r"line (\d+): MOTION: value 5 \(joint Hips, Yrotation\) is 'oops', not a number",
    "nan_offset": r"OFFSET",
}


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_bad_bvh_numbers_are_one_line_errors_and_no_bag(shared_data, tmp_path, case):
    src = (shared_data / "mocap" / "cmu" / "09_01.bvh").read_text()
    bad = tmp_path / "bad.bvh"
    bad.write_text(mutate(src, case))
    out = tmp_path / "out.mcap"
    r = cli("bag", "import", "bvh", str(bad), "-o", str(out))
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr[-1500:])
    assert "Traceback" not in r.stderr and "Warning" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    m = re.search(EXPECTED[case], r.stderr)
    assert m and str(bad) in r.stderr, r.stderr
    if m.groups():  # the line named is the line changed
        assert mutate(src, case).splitlines()[int(m.group(1)) - 1] != src.splitlines()[int(m.group(1)) - 1]
    assert not out.exists()


@pytest.mark.parametrize("args, pattern", [
    (["--rate-hz", "0"], r"--rate-hz 0.0: expected frames per second"),
    (["--rate-hz", "-30"], r"--rate-hz -30.0"),
    (["--rate-hz", "nan"], r"--rate-hz nan"),
    (["--start", "nan"], r"--start nan: expected seconds since the epoch"),
    (["--start", "-1"], r"--start -1.0"),
])
def test_bad_import_options_are_one_line_errors(shared_data, tmp_path, args, pattern):
    r = cli("bag", "import", "bvh", str(shared_data / "mocap" / "cmu" / "09_01.bvh"), "-o", str(tmp_path / "o.mcap"), *args)
    assert r.returncode == 2 and re.search(pattern, r.stderr) and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_dataset_rows_with_non_finite_numbers_are_refused(tmp_path, value):
    """cad60-style rows: the same rule for the other importers."""
    from nodes.bag.datasets import _numbers
    from nodes.errors import UserError
    with pytest.raises(UserError, match=rf"f.txt: line 7: value 2 is '{re.escape(value)}', not a finite number \(joint\)"):
        _numbers(tmp_path / "f.txt", 7, ["1.0", value, "3"], 3, "joint")


def test_a_good_clip_still_imports(shared_data, tmp_path):
    r = cli("bag", "import", "bvh", str(shared_data / "mocap" / "cmu" / "09_01.bvh"), "-o", str(tmp_path / "ok.mcap"))
    assert r.returncode == 0, r.stderr
    from nodes.bag.bagfile import BagReader
    import numpy as np
    sk = [m.decode() for m in BagReader(tmp_path / "ok.mcap").messages({"/skeleton/truth"})]
    assert len(sk) > 10 and all(np.isfinite(m.positions).all() for m in sk)
    import time
    # stamped from the time of the import, not from 1970 (a latency readout of 1.8e12 ms on playback)
    assert abs(sk[0].stamp - time.time()) < 600, sk[0].stamp
