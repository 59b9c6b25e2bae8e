"""What the headless viewer leaves on disk: PNG frames, an index of them, an animated GIF.

``frames.jsonl`` has one line per written frame: its file, the source stamp and sequence number
of the /mesh message drawn, the receipt latency, and the camera's view and projection matrices
(OpenGL convention, as Open3D reports them; offscreen rendering only) so that a test or a user can
project 3D points into the picture. The GIF is assembled at the end from a subsample of the frames, at reduced size.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont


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


class FrameWriter:
    """Writes numbered PNG frames and their index into ``folder``; keeps GIF frames in memory."""

    def __init__(self, folder: str | Path, gif: bool = True, gif_fps: float = 15.0,
                 gif_width: int = 320, gif_max_frames: int = 300) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        for old in [*self.folder.glob("frame_*.png"), self.folder / "viewer.gif"]:  # a previous run's frames would mix in
            old.unlink(missing_ok=True)
        self.index = open(self.folder / "frames.jsonl", "w")
        self.count = 0
        self.gif, self.gif_fps, self.gif_width, self.gif_max = gif, gif_fps, gif_width, gif_max_frames
        self._gif_frames: list[tuple[float, Image.Image]] = []

    def write(self, image: Image.Image, meta: dict) -> Path:
        self.count += 1
        path = self.folder / f"frame_{self.count:06d}.png"
        image.save(path, compress_level=1)
        self.index.write(json.dumps({"file": path.name, "frame": self.count, **meta}) + "\n")
        self.index.flush()
        if self.gif and len(self._gif_frames) < self.gif_max:
            h = round(image.height * self.gif_width / image.width)
            self._gif_frames.append((float(meta.get("stamp", 0.0)), image.resize((self.gif_width, h))))
        return path

    def finish(self) -> Path | None:
        """Close the index; write ``viewer.gif`` (at most ``gif_fps``, timed by the stamps)."""
        self.index.close()
        if not (self.gif and self._gif_frames):
            return None
        frames, durations, last = [], [], None
        for stamp, img in self._gif_frames:
            if last is not None and stamp - last < 1.0 / self.gif_fps - 1e-3 and len(frames) > 0:
                continue  # keep the GIF's frame rate even when more frames were rendered
            frames.append(img.quantize(colors=128, method=Image.Quantize.MEDIANCUT))
            if last is not None:
                durations.append(min(500, max(20, round((stamp - last) * 1000))))
            last = stamp
        durations.append(durations[-1] if durations else round(1000 / self.gif_fps))
        path = self.folder / "viewer.gif"
        frames[0].save(path, save_all=True, append_images=frames[1:], duration=durations, loop=0)
        return path
