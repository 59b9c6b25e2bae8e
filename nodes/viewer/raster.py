"""A software rasteriser for the headless viewer's one scene, compiled with numba.

The picture is simple — one Gouraud-shaded triangle mesh (the character), a floor with a grid,
and a few thick 3D line segments (stick figures) — and at 640×480 drawing it on the CPU directly
is an order of magnitude cheaper than going through OpenGL on Mesa's llvmpipe (measured on 2 shared
cores, load ≈ 5, MakeHuman body, 13k vertices / 27k triangles, 640×480: Open3D's Filament offscreen
renderer ≈ 76 ms a frame — its geometry replaced each frame, as Open3D 0.19 updates buffers in
place only for point clouds — this rasteriser ≈ 6 ms; ``tests/benchmarks/bench_viewer.py``).

Conventions are OpenGL's, so that the view and projection matrices mean what they mean for
Open3D: right-handed world, the camera looks down its −z axis, clip space −w..w, pixel (0, 0) is
the top-left corner and pixel centres sit at half-integers. Depth is kept as 1/w (the reciprocal of
the view-space distance), which is exactly linear in screen space: larger is nearer, 0 is empty.

Algorithms: edge functions over each triangle's bounding box (Pineda, "A parallel algorithm for
polygon rasterization", SIGGRAPH 1988) with a z-buffer; per-vertex Lambert shading interpolated
across the triangle (Gouraud 1971); the floor is ray-cast per pixel (one ray–plane intersection;
the grid's lines are a fixed width in pixels, from the screen-space derivative of the floor
coordinates, the usual "fwidth" grid).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """4×4 OpenGL view matrix (world → camera; the camera looks down −z)."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = r, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """4×4 OpenGL projection matrix (vertical field of view, width/height)."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2)
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1] = f / aspect, f
    p[2, 2], p[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    p[3, 2] = -1.0
    return p


@njit(cache=True, nogil=True)
def vertex_normals(vertices, faces, out):
    """Area-weighted vertex normals (the sum of the adjacent faces' cross products), unit length."""
    out[:] = 0.0
    for t in range(faces.shape[0]):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        e1x = vertices[b, 0] - vertices[a, 0]
        e1y = vertices[b, 1] - vertices[a, 1]
        e1z = vertices[b, 2] - vertices[a, 2]
        e2x = vertices[c, 0] - vertices[a, 0]
        e2y = vertices[c, 1] - vertices[a, 1]
        e2z = vertices[c, 2] - vertices[a, 2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        for v in (a, b, c):
            out[v, 0] += nx
            out[v, 1] += ny
            out[v, 2] += nz
    for v in range(out.shape[0]):
        n = math.sqrt(out[v, 0] ** 2 + out[v, 1] ** 2 + out[v, 2] ** 2)
        if n > 0.0:
            out[v, 0] /= n
            out[v, 1] /= n
            out[v, 2] /= n


@njit(cache=True, nogil=True)
def project(points, mvp, width, height, screen):
    """``screen[i] = (x, y, 1/w)`` in pixels for world points; 1/w ≤ 0 marks a point behind the camera."""
    for i in range(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        cx = mvp[0, 0] * x + mvp[0, 1] * y + mvp[0, 2] * z + mvp[0, 3]
        cy = mvp[1, 0] * x + mvp[1, 1] * y + mvp[1, 2] * z + mvp[1, 3]
        cw = mvp[3, 0] * x + mvp[3, 1] * y + mvp[3, 2] * z + mvp[3, 3]
        if cw <= 1e-6:
            screen[i, 0] = screen[i, 1] = 0.0
            screen[i, 2] = -1.0
            continue
        iw = 1.0 / cw
        screen[i, 0] = (cx * iw + 1.0) * 0.5 * width
        screen[i, 1] = (1.0 - cy * iw) * 0.5 * height
        screen[i, 2] = iw


@njit(cache=True, nogil=True)
def draw_floor(color, depth, eye, forward, right, up, tan_x, tan_y, floor_y, centre_x, centre_z,
               half_size, step, line_px, min_gap, floor_rgb, grid_rgb):
    """The square floor ``|x − centre_x|, |z − centre_z| ≤ half_size`` at height ``floor_y``, with
    grid lines every ``step`` metres ``line_px`` pixels wide, ray-cast through every pixel.

    The camera does not roll (its right axis is horizontal), so along a row of pixels the ray's
    height, hence its distance t to the floor, is constant, and the floor point is linear in the
    column: P(px) = P0 + px·dP/dpx. A pixel is on a grid line when its distance to the nearest
    line, in pixels (world distance / |∇ floor coordinate|), is under half the line width, and
    the lines of that direction are at least ``min_gap`` pixels apart there."""
    height, width = depth.shape
    h2 = (0.5 * line_px) ** 2
    gap2 = min_gap * min_gap
    inv_step = 1.0 / step
    sx = 2.0 * tan_x / width  # ray direction per pixel column, along the camera's right axis
    for py in range(height):
        ny0 = 1.0 - 2.0 * (py + 0.5) / height
        ny1 = ny0 - 2.0 / height
        dy0 = forward[1] + ny0 * tan_y * up[1]
        dy1 = forward[1] + ny1 * tan_y * up[1]
        if dy0 >= 0.0:
            continue  # at or above the horizon
        t0 = (floor_y - eye[1]) / dy0
        if t0 <= 0.0:
            continue
        t1 = (floor_y - eye[1]) / dy1 if dy1 < 0.0 else t0
        iw = np.float32(1.0 / t0)  # the ray's forward component is 1: t is the view-space depth
        # floor coordinates (relative to the centre) at column −0.5 (so px + 0.5 is the pixel
        # centre), for this row (t0) and the next (t1); and their steps per column
        nx = -1.0
        bx0 = forward[0] + nx * tan_x * right[0] + ny0 * tan_y * up[0]
        bz0 = forward[2] + nx * tan_x * right[2] + ny0 * tan_y * up[2]
        bx1 = forward[0] + nx * tan_x * right[0] + ny1 * tan_y * up[0]
        bz1 = forward[2] + nx * tan_x * right[2] + ny1 * tan_y * up[2]
        fx0, fz0 = eye[0] + t0 * bx0 - centre_x, eye[2] + t0 * bz0 - centre_z
        gx0, gz0 = eye[0] + t1 * bx1 - centre_x, eye[2] + t1 * bz1 - centre_z
        kx0, kz0 = t0 * sx * right[0], t0 * sx * right[2]
        kx1, kz1 = t1 * sx * right[0], t1 * sx * right[2]
        for px in range(width):
            c = px + 0.5
            fx = fx0 + c * kx0
            fz = fz0 + c * kz0
            if abs(fx) > half_size or abs(fz) > half_size:
                continue
            depth[py, px] = iw
            # |∇x|² and |∇z|² over the screen: one column right (k·0), one row down (next row − this)
            ex = gx0 + c * kx1 - fx
            ez = gz0 + c * kz1 - fz
            ux = fx * inv_step
            uz = fz * inv_step
            dx = (ux - math.floor(ux + 0.5)) * step
            dz = (uz - math.floor(uz + 0.5)) * step
            gx2 = kx0 * kx0 + ex * ex  # |∇x|²: metres per pixel, squared
            gz2 = kz0 * kz0 + ez * ez
            # far away, where lines would come closer than min_gap pixels, they are left out: an
            # aliased moiré there says nothing (and costs the PNG encoder dearly)
            on_line = ((dx * dx < h2 * gx2 and step * step > gap2 * gx2)
                       or (dz * dz < h2 * gz2 and step * step > gap2 * gz2))
            rgb = grid_rgb if on_line else floor_rgb
            color[py, px, 0], color[py, px, 1], color[py, px, 2] = rgb[0], rgb[1], rgb[2]


@njit(cache=True, nogil=True)
def shade(normals, light, ambient, diffuse, out):
    """Per-vertex Lambert intensity ``ambient + diffuse · max(0, n · light)`` (``light`` points
    towards the light)."""
    for i in range(normals.shape[0]):
        d = normals[i, 0] * light[0] + normals[i, 1] * light[1] + normals[i, 2] * light[2]
        out[i] = ambient + diffuse * (d if d > 0.0 else 0.0)


@njit(cache=True, nogil=True)
def draw_mesh(color, depth, screen, intensity, faces, lut):
    """Z-buffered front-facing triangles (counter-clockwise on screen in OpenGL's y-up sense, as
    Filament culls), intensities interpolated across them; ``lut`` (256, 3) uint8 maps an intensity
    0..1 to the pixel colour. Triangles with a corner behind the camera are skipped (the character
    is never that close). The edge functions step by constant increments across each row."""
    height, width = depth.shape
    for t in range(faces.shape[0]):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        za, zb, zc = screen[a, 2], screen[b, 2], screen[c, 2]
        if za <= 0.0 or zb <= 0.0 or zc <= 0.0:
            continue
        ax, ay = screen[a, 0], screen[a, 1]
        bx, by = screen[b, 0], screen[b, 1]
        cx, cy = screen[c, 0], screen[c, 1]
        # twice the signed area in pixel coordinates (y down): negative = counter-clockwise in y-up
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area >= 0.0:
            continue  # back-facing or degenerate
        x0 = max(int(math.floor(min(ax, bx, cx) - 0.5)) + 1, 0)
        x1 = min(int(math.floor(max(ax, bx, cx) - 0.5)), width - 1)
        y0 = max(int(math.floor(min(ay, by, cy) - 0.5)) + 1, 0)
        y1 = min(int(math.floor(max(ay, by, cy) - 0.5)), height - 1)
        if x0 > x1 or y0 > y1:
            continue  # covers no pixel centre
        inv = 1.0 / area
        ia, ib, ic = intensity[a], intensity[b], intensity[c]
        # e_a(p) = (c − b) × (p − b) etc.: each vertex's barycentric weight times the area; all
        # three ≤ 0 inside (the area is negative). Steps per column (dx) and row (dy).
        ea_dx, ea_dy = -(cy - by), (cx - bx)
        eb_dx, eb_dy = -(ay - cy), (ax - cx)
        ec_dx, ec_dy = -(by - ay), (bx - ax)
        px, py = x0 + 0.5, y0 + 0.5
        ea_row = (cx - bx) * (py - by) - (cy - by) * (px - bx)
        eb_row = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
        ec_row = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        for y in range(y0, y1 + 1):
            ea, eb, ec = ea_row, eb_row, ec_row
            for x in range(x0, x1 + 1):
                if ea <= 0.0 and eb <= 0.0 and ec <= 0.0:
                    wa, wb = ea * inv, eb * inv
                    wc = 1.0 - wa - wb
                    z = wa * za + wb * zb + wc * zc
                    if z > depth[y, x]:
                        depth[y, x] = z
                        k = int((wa * ia + wb * ib + wc * ic) * 255.0 + 0.5)
                        k = 0 if k < 0 else (255 if k > 255 else k)
                        color[y, x, 0], color[y, x, 1], color[y, x, 2] = lut[k, 0], lut[k, 1], lut[k, 2]
                ea += ea_dx
                eb += eb_dx
                ec += ec_dx
            ea_row += ea_dy
            eb_row += eb_dy
            ec_row += ec_dy


@njit(cache=True, nogil=True)
def draw_segments(color, depth, points, view, proj, width_px, near, segments, rgb):
    """Depth-tested 3D segments ``width_px`` pixels wide; clipped at the ``near`` plane."""
    height, width = depth.shape
    r = width_px // 2
    for s in range(segments.shape[0]):
        p = points[segments[s, 0]]
        q = points[segments[s, 1]]
        # to camera space; clip to the part in front of the near plane
        pc = np.empty(3)
        qc = np.empty(3)
        for k in range(3):
            pc[k] = view[k, 0] * p[0] + view[k, 1] * p[1] + view[k, 2] * p[2] + view[k, 3]
            qc[k] = view[k, 0] * q[0] + view[k, 1] * q[1] + view[k, 2] * q[2] + view[k, 3]
        dp, dq = -pc[2] - near, -qc[2] - near
        if dp < 0.0 and dq < 0.0:
            continue
        if dp < 0.0 or dq < 0.0:
            f = dp / (dp - dq)
            m = np.empty(3)
            for k in range(3):
                m[k] = pc[k] + f * (qc[k] - pc[k])
            if dp < 0.0:
                pc = m
            else:
                qc = m
        # to pixels (x, y, 1/w)
        wp, wq = -pc[2], -qc[2]
        xp = (proj[0, 0] * pc[0] + proj[0, 2] * pc[2]) / wp
        yp = (proj[1, 1] * pc[1] + proj[1, 2] * pc[2]) / wp
        xq = (proj[0, 0] * qc[0] + proj[0, 2] * qc[2]) / wq
        yq = (proj[1, 1] * qc[1] + proj[1, 2] * qc[2]) / wq
        x0, y0 = (xp + 1.0) * 0.5 * width, (1.0 - yp) * 0.5 * height
        x1, y1 = (xq + 1.0) * 0.5 * width, (1.0 - yq) * 0.5 * height
        z0, z1 = 1.0 / wp, 1.0 / wq
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        if n > 4 * (width + height):  # a segment reaching far off screen: only its visible part matters
            n = 4 * (width + height)
        for i in range(n + 1):
            f = i / n
            cx = int(x0 + f * (x1 - x0))
            cy = int(y0 + f * (y1 - y0))
            z = z0 + f * (z1 - z0) + 1e-4  # lines win against the surface they lie on
            for yy in range(cy - r, cy - r + width_px):
                if yy < 0 or yy >= height:
                    continue
                for xx in range(cx - r, cx - r + width_px):
                    if xx < 0 or xx >= width or z <= depth[yy, xx]:
                        continue
                    depth[yy, xx] = z
                    color[yy, xx, 0], color[yy, xx, 1], color[yy, xx, 2] = rgb[0], rgb[1], rgb[2]
