"""Reading rendered frames back, independently of the viewer's code: which pixels are the
character, and where 3D points land in the picture."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def character_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the skin-coloured character: warm and saturated (r > g > b, r − b > 30 % of r),
    however dark the shading.
    Background, floor and grid are grey, the stick figures green and blue, the readout white."""
    rgb = image[..., :3].astype(np.int16)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return (r > g) & (g > b) & (10 * (r - b) > 3 * r) & (r > 25)


def project(points: np.ndarray, view: np.ndarray, projection: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel (x right, y down) of world points under OpenGL view and projection matrices."""
    p = np.c_[np.asarray(points, float), np.ones(len(points))]
    clip = (np.asarray(projection) @ np.asarray(view) @ p.T).T
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height], axis=1)


def read_index(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (Path(folder) / "frames.jsonl").read_text().splitlines() if line]


def dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    from scipy.ndimage import binary_dilation
    return binary_dilation(mask, iterations=radius)
