"""PNG frames, their index and the animated GIF, read back with Pillow."""

from __future__ import annotations

import json

import numpy as np
from PIL import Image

from nodes.viewer.output import FrameWriter, draw_readout


def test_frames_index_and_gif(tmp_path):
    (tmp_path / "frame_000099.png").write_bytes(b"stale")  # a previous run's frame goes away
    writer = FrameWriter(tmp_path, gif=True, gif_fps=10.0, gif_width=80)
    for i in range(30):  # 30 frames at 30 Hz: the GIF keeps every third, 100 ms apart
        image = np.zeros((60, 100, 3), np.uint8)
        image[:, i:i + 10] = 255
        writer.write(Image.fromarray(image), {"stamp": 100.0 + i / 30, "seq": i + 1})
    gif = writer.finish()
    pngs = sorted(tmp_path.glob("frame_*.png"))
    assert [p.name for p in pngs] == [f"frame_{i:06d}.png" for i in range(1, 31)]
    assert np.asarray(Image.open(pngs[4]))[0, 4:14].min() == 255  # frame 5 has its bar at x=4..13
    index = [json.loads(line) for line in (tmp_path / "frames.jsonl").read_text().splitlines()]
    assert [r["seq"] for r in index] == list(range(1, 31)) and index[0]["file"] == "frame_000001.png"
    with Image.open(gif) as g:
        assert g.n_frames == 10 and g.size == (80, 48)
        durations = []
        for k in range(g.n_frames):
            g.seek(k)
            durations.append(g.info["duration"])
        assert all(abs(d - 100) <= 10 for d in durations), durations


def test_readout_is_drawn_in_the_corner_only():
    image = np.full((120, 200, 3), 40, np.uint8)
    out = np.asarray(draw_readout(image, ["/mesh 30.0 Hz", "latency 3 ms"]))
    changed = np.any(out != image, axis=2)
    ys, xs = np.nonzero(changed)
    assert changed.sum() > 100 and ys.max() < 60 and xs.max() < 150
    assert np.array_equal(np.asarray(draw_readout(image, [])), image)
