"""A rest-pose picture of a rigged mesh: front and side views, each triangle coloured by the bone
that dominates its vertices (flat shading, painter's algorithm over depth-sorted triangles with
Pillow), joints drawn as dots and bones as lines. What ``rig check`` shows; no GPU, no Open3D."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["dominant_bone_picture", "PALETTE"]

PALETTE = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48],
                    [145, 30, 180], [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212],
                    [0, 128, 128], [220, 190, 255], [170, 110, 40], [255, 250, 200], [128, 0, 0],
                    [170, 255, 195], [128, 128, 0], [255, 215, 180], [0, 0, 128], [128, 128, 128]])


def dominant_bone_picture(path, V, F, dominant, up, forward, heads=None, tails=None, size=512) -> Path:
    """Write a PNG of the mesh seen from the front and from its left, ``dominant`` (V,) bone ids."""
    from PIL import Image, ImageDraw
    up = np.asarray(up, float)
    forward = np.asarray(forward, float)
    left = np.cross(up, forward)
    img = Image.new("RGB", (2 * size, size), (32, 32, 40))
    draw = ImageDraw.Draw(img)
    V = np.asarray(V, float)
    lo, hi = V.min(0), V.max(0)
    centre = 0.5 * (lo + hi)
    extent = max(np.ptp(V @ up), np.ptp(V @ left), np.ptp(V @ forward)) * 1.08
    k = size / extent
    light = np.array([0.3, 0.5, 0.8])
    light /= np.linalg.norm(light)
    for view, (right_ax, depth_ax) in enumerate([(-left, forward), (-forward, -left)]):
        # screen x = right, screen y = -up, depth toward the viewer = depth_ax
        sx = ((V - centre) @ right_ax) * k + size / 2 + view * size
        sy = size / 2 - ((V - centre) @ up) * k
        d = (V - centre) @ depth_ax
        tri_d = d[F].mean(1)
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        nl = np.stack([n @ right_ax, n @ up, n @ depth_ax], 1)
        shade = 0.35 + 0.65 * np.abs(nl @ light)
        bone = dominant[F[:, 0]]
        colour = (PALETTE[bone % len(PALETTE)] * shade[:, None]).astype(int)
        for t in np.argsort(tri_d):
            a, b, c = F[t]
            draw.polygon([(sx[a], sy[a]), (sx[b], sy[b]), (sx[c], sy[c])], fill=tuple(colour[t]))
        if heads is not None:
            for h, tl in zip(heads, tails):
                p = [(((q - centre) @ right_ax) * k + size / 2 + view * size, size / 2 - ((q - centre) @ up) * k)
                     for q in (h, tl)]
                draw.line(p, fill=(255, 255, 255), width=2)
                draw.ellipse([p[0][0] - 3, p[0][1] - 3, p[0][0] + 3, p[0][1] + 3], fill=(0, 0, 0), outline=(255, 255, 255))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path)
    return path
