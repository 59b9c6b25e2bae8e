"""What the headless viewer leaves on disk: PNG frames, an index of them, an animated GIF.

``frames.jsonl`` has one line per written frame: its file, the source stamp and sequence number
of the /mesh message drawn, the receipt latency, and the camera's view and projection matrices
(OpenGL convention, as Open3D reports them; offscreen rendering only) so that a test or a user can
project 3D points into the picture.

``viewer.gif`` is written **as the frames come** (a subsample at up to ``gif_fps``, reduced size):
after every frame the file on disk is a complete GIF, so a viewer stopped by Ctrl-C — or killed
by the launcher when its grace period runs out — leaves the animation up to its last frame. A
previous run's GIF is replaced only once the new run has drawn a frame. PNG frames are bounded
on long runs (``loop:=true``): the newest ``max_files`` are kept, and ``frames.jsonl`` lists them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from PIL import GifImagePlugin, Image, ImageDraw, ImageFont


def draw_readout(image: np.ndarray, lines: list[str]) -> Image.Image:
    """The frame as a PIL image with ``lines`` of text in its top-left corner, on a dark band."""
    img = Image.fromarray(image)
    if not lines:
        return img
    draw = ImageDraw.Draw(img, "RGBA")
    size = max(11, img.height // 36)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size
        font = ImageFont.load_default()
    pad, step = 6, size + 4
    width = max(draw.textlength(t, font=font) for t in lines)
    draw.rectangle([0, 0, width + 2 * pad, pad + step * len(lines)], fill=(0, 0, 0, 150))
    for i, text in enumerate(lines):
        draw.text((pad, pad // 2 + i * step), text, fill=(235, 235, 235, 255), font=font)
    return img


class GifStream:
    """An animated GIF written frame by frame, complete on disk after every frame.

    Every frame is quantised to the first frame's palette (one global colour table: the scene,
    its floor and the character keep their colours) and appended followed by the GIF trailer;
    the next frame overwrites the trailer. A frame's delay is known only when the next one
    arrives: it is written provisionally and patched in place then."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.fps = path, fps
        self.fd = -1
        self.palette: Image.Image | None = None
        self.frames = 0
        self.end = 0                # offset of the trailer
        self._last_delay_at = -1    # offset of the previous frame's delay field
        self._last_stamp: float | None = None
        self._last_delay = round(1000 / fps)

    def add(self, image: Image.Image, stamp: float) -> None:
        if image.mode != "RGB":  # (a renderer may hand RGBA; GIF has no alpha here)
            image = image.convert("RGB")
        if self.palette is None:
            first = image.quantize(colors=128, method=Image.Quantize.MEDIANCUT)
            self.palette = first
            tmp = self.path.with_name(self.path.name + ".new")
            self.fd = os.open(tmp, os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
            header, _ = GifImagePlugin.getheader(first, info={"loop": 0, "duration": self._last_delay})
            head = b"".join(header)
            os.write(self.fd, head + b";")
            self.end = len(head)
            os.replace(tmp, self.path)  # the previous run's GIF goes only now, replaced by a valid one
            frame = first
        else:
            frame = image.quantize(palette=self.palette, dither=Image.Dither.NONE)
            delay = min(500, max(20, round((stamp - self._last_stamp) * 1000)))
            self._patch_last_delay(delay)
        data = b"".join(GifImagePlugin.getdata(frame, duration=self._last_delay))
        os.pwrite(self.fd, data + b";", self.end)
        # the graphic control extension comes first: b"!\xf9\x04", flags, then the delay (1/100 s)
        self._last_delay_at = self.end + 4 if data[:3] == b"!\xf9\x04" else -1
        self.end += len(data)
        self._last_stamp = stamp
        self.frames += 1

    def _patch_last_delay(self, delay_ms: int) -> None:
        self._last_delay = delay_ms
        if self._last_delay_at >= 0:
            os.pwrite(self.fd, int(round(delay_ms / 10)).to_bytes(2, "little"), self._last_delay_at)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class FrameWriter:
    """Writes numbered PNG frames and their index into ``folder``, and ``viewer.gif`` as it goes."""

    def __init__(self, folder: str | Path, gif: bool = True, gif_fps: float = 15.0,
                 gif_width: int = 320, gif_max_frames: int = 300, max_files: int = 1000) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        for old in self.folder.glob("frame_*.png"):  # a previous run's frames would mix in
            old.unlink(missing_ok=True)
        self.index_path = self.folder / "frames.jsonl"
        self.index = open(self.index_path, "w")
        self.index_lines = 0
        self.count = 0
        self.max_files = max_files
        self.gif, self.gif_fps, self.gif_width, self.gif_max = gif, gif_fps, gif_width, gif_max_frames
        self._gif = GifStream(self.folder / "viewer.gif", gif_fps) if gif else None

    def write(self, image: Image.Image, meta: dict) -> Path:
        self.count += 1
        path = self.folder / f"frame_{self.count:06d}.png"
        image.save(path, compress_level=1)
        if self.max_files and self.count > self.max_files:  # a loop runs for hours: keep the newest
            (self.folder / f"frame_{self.count - self.max_files:06d}.png").unlink(missing_ok=True)
        self.index.write(json.dumps({"file": path.name, "frame": self.count, **meta}) + "\n")
        self.index.flush()
        self.index_lines += 1
        if self.max_files and self.index_lines >= 2 * self.max_files:
            self._trim_index()
        stamp = float(meta.get("stamp", 0.0))
        g = self._gif
        if g is not None and g.frames < self.gif_max and (
                g._last_stamp is None or stamp - g._last_stamp >= 1.0 / self.gif_fps - 1e-3):
            h = round(image.height * self.gif_width / image.width)
            g.add(image.resize((self.gif_width, h)), stamp)  # keeps the GIF's frame rate below the render rate
        return path

    def _trim_index(self) -> None:
        """Keep the index lines of the frames still on disk (atomically)."""
        self.index.close()
        lines = self.index_path.read_text().splitlines(keepends=True)[-self.max_files:]
        tmp = self.index_path.with_name("frames.jsonl.new")
        tmp.write_text("".join(lines))
        os.replace(tmp, self.index_path)
        self.index = open(self.index_path, "a")
        self.index_lines = len(lines)

    def finish(self) -> Path | None:
        """Close the index and the GIF (complete already); its path, if it has a frame."""
        self.index.close()
        g = self._gif
        if g is None or not g.frames:
            return None
        g.close()
        return g.path
