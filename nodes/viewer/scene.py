"""The viewer's 3D scene: the skinned character, a floor, and stick figures beside it.

Two renderers draw the same picture — character, floor grid, the sensor's and the rig's stick
figures — and return it as an H×W×3 uint8 array, together with the camera's OpenGL view and
projection matrices so that anyone can project 3D points into the picture:

* :class:`RasterScene` (the default): the software rasteriser of :mod:`nodes.viewer.raster`.
  ≈ 4–6 ms a 640×480 frame on this machine (2 shared cores), so drawing keeps up with a 30 Hz
  stream with most of a core to spare (writing the PNG frame costs more, ≈ 20 ms, and overlaps).
* :class:`CharacterScene`: Open3D's Filament ``OffscreenRenderer`` (EGL, no window needed), the
  physically based look. Cost on llvmpipe (2 shared cores, MakeHuman body, 640×480), measured:
  open3d-cpu 0.19 ≈ 21 ms a frame for the draw alone with post-processing off, ≈ 86 ms with it on;
  45–76 ms with the per-frame geometry upload; 0.20 (Vulkan/llvmpipe) ≈ 40 ms with it off and
  *minutes* with it on. So post-processing (tone mapping, SSAO, anti-aliasing, shadows) is off:
  none of it helps a monitoring view.

:class:`SceneLayout` is what both share (and the on-screen :class:`nodes.viewer.window.WindowScene`):
where the floor is, where the stick figures stand, and the follow camera.
"""

from __future__ import annotations

import os

import numpy as np

#: colours (linear RGB 0..1); the character is the only warm, saturated thing in the picture
BACKGROUND = (0.15, 0.17, 0.21)
CHARACTER = (0.85, 0.55, 0.36)
FLOOR = (0.38, 0.40, 0.43)
GRID = (0.55, 0.57, 0.60)
SENSOR_SKELETON = (0.25, 0.85, 0.35)
RIG_SKELETON = (0.30, 0.60, 1.00)

#: how far beside the character the stick figures stand (m, along the character's left axis)
SIDE_OFFSET = 0.9
#: how far the follow camera may trail the character (m per axis)
MAX_TRAIL = 0.3


def prepare_headless_environment() -> None:
    """Select Mesa's surfaceless EGL platform before Open3D creates its renderer.

    Without it, Open3D 0.19's headless EGL path calls ``eglInitialize`` on the default
    (X11) platform and fails with "eglInitialize failed" when there is no display."""
    os.environ.setdefault("EGL_PLATFORM", "surfaceless")
    if not os.environ.get("XDG_RUNTIME_DIR"):  # else Mesa prints "XDG_RUNTIME_DIR is invalid"
        import tempfile
        # one folder per user, reused (a fresh mkdtemp per render process left dozens behind)
        xdg = os.path.join(tempfile.gettempdir(), f"depthpuppet-xdg-{os.getuid()}")
        try:
            os.mkdir(xdg, 0o700)
        except FileExistsError:
            pass
        st = os.lstat(xdg)
        if not (os.path.isdir(xdg) and not os.path.islink(xdg) and st.st_uid == os.getuid() and st.st_mode & 0o077 == 0):
            xdg = tempfile.mkdtemp(prefix="depthpuppet-xdg-")  # someone else's: use a private one
        os.environ["XDG_RUNTIME_DIR"] = xdg


def bone_segments(parents: np.ndarray) -> np.ndarray:
    """(K, 2) index pairs child–parent for every non-root joint of a parents array."""
    parents = np.asarray(parents)
    child = np.flatnonzero(parents >= 0)
    return np.stack([child, parents[child]], axis=1).astype(np.int32)


#: NiTE-15 bones (messages.joint_sets order: HEAD, NECK, L_SHOULDER, R_SHOULDER, L_ELBOW,
#: R_ELBOW, L_HAND, R_HAND, TORSO, L_HIP, R_HIP, L_KNEE, R_KNEE, L_FOOT, R_FOOT)
NITE15_BONES = np.array([[0, 1], [1, 2], [1, 3], [2, 4], [4, 6], [3, 5], [5, 7], [1, 8], [8, 9], [8, 10],
                         [9, 11], [11, 13], [10, 12], [12, 14], [9, 10], [2, 3]], dtype=np.int32)


def sensor_points_beside(points_camera: np.ndarray, anchor: np.ndarray, pelvis0: np.ndarray,
                         floor_y: float, pelvis_rest_height: float) -> np.ndarray:
    """Place a camera-frame NiTE skeleton in the character frame, standing ``anchor`` (x, z).

    The performer faces the sensor, so turning the camera frame half a turn about the vertical
    makes the skeleton face the viewer like the character (character +z = towards the sensor,
    character left +x = camera -x). Vertically it keeps its own motion relative to its first
    frame (``pelvis0``, turned like the points), starting with the pelvis at the character's rest pelvis height."""
    p = np.asarray(points_camera, dtype=np.float64) * np.array([-1.0, 1.0, -1.0])
    pelvis = 0.5 * (p[9] + p[10])   # L_HIP, R_HIP
    out = p - pelvis
    out[:, 0] += anchor[0]
    out[:, 2] += anchor[1]
    out[:, 1] += floor_y + pelvis_rest_height + (pelvis[1] - pelvis0[1])
    return out


class SceneLayout:
    """The layout every scene shares: the floor under the rest pose, the stick figures beside the
    character, and a follow camera. Subclasses draw; this class only places things."""

    fov: float = 40.0
    distance: float = 3.8

    def _reset_layout(self, rest_vertices: np.ndarray) -> np.ndarray:
        rest = np.asarray(rest_vertices, dtype=np.float64)
        self.floor_y = float(rest[:, 1].min())
        self.pelvis_height = 0.53 * float(rest[:, 1].max() - self.floor_y)  # human proportions
        self.floor_centre = (float(rest[:, 0].mean()), float(rest[:, 2].mean()))
        self.centre: np.ndarray | None = None
        self._pelvis0 = None
        self._last_vertices = rest
        return rest

    def set_sensor_skeleton(self, points_camera: np.ndarray | None) -> None:
        """The sensor's NiTE-15 skeleton (camera frame), standing beside the character (its left)."""
        points = None if points_camera is None else self.sensor_points(points_camera)
        self.set_lines("sensor", points, NITE15_BONES, SENSOR_SKELETON)

    def set_rig_skeleton(self, joints: np.ndarray | None, parents: np.ndarray | None) -> None:
        """The retargeted rig's joints (character frame, posed), drawn beside the character (its right)."""
        if joints is None or parents is None:
            return self.set_lines("rig", None, None, RIG_SKELETON)
        self.set_lines("rig", self.rig_points(joints), bone_segments(parents), RIG_SKELETON)

    def sensor_points(self, points_camera: np.ndarray) -> np.ndarray:
        """The sensor's NiTE-15 skeleton (camera frame) placed beside the character (its left)."""
        p = np.asarray(points_camera, dtype=np.float64) * np.array([-1.0, 1.0, -1.0])
        if self._pelvis0 is None:
            self._pelvis0 = 0.5 * (p[9] + p[10])
        v = self._last_vertices
        anchor = np.array([float(v[:, 0].mean()) + SIDE_OFFSET, float(v[:, 2].mean())])
        return sensor_points_beside(points_camera, anchor, self._pelvis0, self.floor_y, self.pelvis_height)

    @staticmethod
    def rig_points(joints: np.ndarray) -> np.ndarray:
        """The retargeted rig's joints (character frame) placed beside the character (its right)."""
        return np.asarray(joints, dtype=np.float64) - [SIDE_OFFSET, 0.0, 0.0]

    def _follow(self, vertices: np.ndarray) -> None:
        """Keep the character in the middle: the camera's target glides after its centre, but never
        trails it by more than ``MAX_TRAIL`` metres, so that even a jump stays in the picture."""
        centre = vertices.mean(axis=0)  # one pass over the vertices, not two
        target = np.array([float(centre[0]), self.floor_y + 0.85, float(centre[2])])
        if self.centre is None:
            self.centre = target
        glided = self.centre + 0.25 * (target - self.centre)
        self.centre = target + np.clip(glided - target, -MAX_TRAIL, MAX_TRAIL)

    def camera_points(self) -> tuple[np.ndarray, np.ndarray]:
        """(target, eye): looking at the character from the front (+z), slightly from above."""
        centre = self.centre if self.centre is not None else np.array([0.0, self.floor_y + 0.85, 0.0])
        eye = centre + np.array([0.0, 0.45, self.distance])
        return centre, eye


def _rgb8(colour) -> np.ndarray:
    """RGB 0..1 → 8 bits, written as they are (no transfer curve), as Filament writes unlit
    colours with post-processing off."""
    return np.round(np.clip(np.asarray(colour, dtype=np.float64), 0.0, 1.0) * 255).astype(np.uint8)


class RasterScene(SceneLayout):
    """The scene drawn by the software rasteriser; ``render`` returns (image, view, projection).

    Lighting imitates the Filament scene's: one sun from above-front-left plus an even ambient
    term, Lambert-shaded per vertex, in about the same range of brightness (Filament's character
    pixels: 0.2–0.7 of the base colour, 5th–95th percentile). Lines are 3 pixels wide, as
    Filament's ``unlitLine``."""

    #: light direction (towards the light, world frame) and its split into ambient and diffuse
    LIGHT = -np.array([-0.4, -1.0, -0.6]) / np.linalg.norm([-0.4, -1.0, -0.6])
    AMBIENT, DIFFUSE = 0.25, 0.6
    LINE_PX = 3
    #: grid lines closer than this (pixels) are not drawn (far away)
    GRID_MIN_GAP_PX = 7
    NEAR, FAR = 0.05, 100.0

    def __init__(self, width: int = 640, height: int = 480, floor: bool = True, fov_deg: float = 40.0,
                 distance: float = 3.8) -> None:
        from . import raster

        self.r = raster
        self.width, self.height = width, height
        self.fov, self.distance, self.show_floor = fov_deg, distance, floor
        self.color = np.empty((height, width, 3), dtype=np.uint8)
        self.depth = np.empty((height, width), dtype=np.float32)
        self.background = _rgb8(BACKGROUND)
        self._blank = np.empty_like(self.color)
        self._blank[:] = self.background
        self.floor_rgb, self.grid_rgb = _rgb8(FLOOR), _rgb8(GRID)
        self.lut = _rgb8(np.outer(np.linspace(0.0, 1.0, 256), CHARACTER))  # intensity → colour
        self.lines: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.faces = None
        self._reset_layout(np.zeros((1, 3)))
        self.vertices = None
        self.normals = None
        self._warm_up()

    def _warm_up(self) -> None:
        """Run every kernel once on a tiny scene: numba compiles (or loads from its cache) now, at
        start-up, not on the first frame."""
        faces = np.array([[0, 1, 2]], dtype=np.int32)
        self.set_topology(faces, np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]))
        self.set_vertices(np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]], dtype=np.float32))
        self.set_rig_skeleton(np.zeros((2, 3)), np.array([-1, 0]))
        self.render()
        self.set_rig_skeleton(None, None)
        self.faces = None

    def set_topology(self, faces: np.ndarray, rest_vertices: np.ndarray) -> None:
        """(Re)build the character from a mesh's triangles and rest shape; reset the camera."""
        self.faces = np.ascontiguousarray(faces, dtype=np.int32)
        rest = self._reset_layout(rest_vertices)
        self.vertices = np.ascontiguousarray(rest, dtype=np.float32)
        n = len(rest)
        self.normals = np.empty((n, 3), dtype=np.float32)
        self.intensity = np.empty(n, dtype=np.float32)
        self.screen = np.empty((n, 3), dtype=np.float64)
        self._normals_given = False

    def set_vertices(self, vertices: np.ndarray, normals: np.ndarray | None = None) -> None:
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float32)
        if normals is not None:
            self.normals = np.ascontiguousarray(normals, dtype=np.float32)
            self._normals_given = True
        else:
            if self._normals_given or self.normals.shape != self.vertices.shape:
                self.normals = np.empty_like(self.vertices)
                self._normals_given = False
            self.r.vertex_normals(self.vertices, self.faces, self.normals)
        self._last_vertices = self.vertices
        self._follow(self.vertices)

    def set_lines(self, name: str, points: np.ndarray | None, segments: np.ndarray | None,
                  colour: tuple[float, float, float]) -> None:
        """A stick figure (``points`` (N, 3), ``segments`` (K, 2)); None removes it."""
        if points is None or segments is None or len(points) == 0:
            self.lines.pop(name, None)
            return
        self.lines[name] = (np.ascontiguousarray(points, dtype=np.float64),
                            np.ascontiguousarray(segments, dtype=np.int32), _rgb8(colour))

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera's 4×4 view and projection matrices (OpenGL conventions)."""
        from .raster import look_at, perspective
        centre, eye = self.camera_points()
        return (look_at(eye, centre, np.array([0.0, 1.0, 0.0])),
                perspective(self.fov, self.width / self.height, self.NEAR, self.FAR))

    def render(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The frame (H, W, 3) uint8 — a new array — and the view and projection matrices."""
        r = self.r
        view, projection = self.matrices()
        np.copyto(self.color, self._blank)  # a copy, not a broadcast: ~20x cheaper
        self.depth.fill(0.0)
        if self.show_floor:
            _, eye = self.camera_points()
            rot = view[:3, :3]
            tan_y = np.tan(np.radians(self.fov) / 2)
            r.draw_floor(self.color, self.depth, eye, -rot[2], rot[0], rot[1], tan_y * self.width / self.height, tan_y,
                         self.floor_y, self.floor_centre[0], self.floor_centre[1], 6.0, 0.5, float(self.LINE_PX),
                         float(self.GRID_MIN_GAP_PX), self.floor_rgb, self.grid_rgb)
        if self.faces is not None and len(self.faces):
            r.project(self.vertices, projection @ view, self.width, self.height, self.screen)
            r.shade(self.normals, self.LIGHT, self.AMBIENT, self.DIFFUSE, self.intensity)
            r.draw_mesh(self.color, self.depth, self.screen, self.intensity, self.faces, self.lut)
        for points, segments, rgb in self.lines.values():
            r.draw_segments(self.color, self.depth, points, view, projection, self.LINE_PX, self.NEAR, segments, rgb)
        return self.color.copy(), view, projection


class CharacterScene(SceneLayout):
    """Open3D (Filament) scene of one character; ``render`` returns (image, view matrix, projection matrix)."""

    def __init__(self, width: int = 640, height: int = 480, floor: bool = True, fov_deg: float = 40.0,
                 distance: float = 3.8) -> None:
        prepare_headless_environment()
        import open3d as o3d

        self.o3d = o3d
        rendering = o3d.visualization.rendering
        self.width, self.height = width, height
        self.renderer = rendering.OffscreenRenderer(width, height)
        scene = self.renderer.scene
        view = scene.view
        view.set_post_processing(False)
        view.set_antialiasing(False)
        view.set_shadowing(False)
        view.set_ambient_occlusion(False)
        scene.set_background(list(BACKGROUND) + [1.0])
        scene.scene.set_sun_light([-0.4, -1.0, -0.6], [1.0, 1.0, 1.0], 90000)
        scene.scene.enable_sun_light(True)
        self.fov, self.distance, self.show_floor = fov_deg, distance, floor
        self.mesh_material = rendering.MaterialRecord()
        self.mesh_material.shader = "defaultLit"
        self.mesh_material.base_color = list(CHARACTER) + [1.0]
        self.mesh_material.base_roughness = 0.7
        self.line_material = rendering.MaterialRecord()
        self.line_material.shader = "unlitLine"
        self.line_material.line_width = 3.0
        self.flat_material = rendering.MaterialRecord()
        self.flat_material.shader = "defaultUnlit"
        self.mesh = None
        self.faces = None
        self._reset_layout(np.zeros((1, 3)))
        self._has = set()

    # ---------------------------------------------------------------- geometry
    def set_topology(self, faces: np.ndarray, rest_vertices: np.ndarray) -> None:
        """(Re)build the character from a mesh's triangles and rest shape; reset the camera."""
        o3d = self.o3d
        self._remove("character")
        self.faces = np.ascontiguousarray(faces, dtype=np.int32)
        self.mesh = o3d.geometry.TriangleMesh()
        self.mesh.triangles = o3d.utility.Vector3iVector(self.faces)
        self._reset_layout(rest_vertices)
        if self.show_floor:
            self._build_floor(*self.floor_centre)

    def _build_floor(self, cx: float, cz: float, size: float = 12.0, step: float = 0.5) -> None:
        o3d = self.o3d
        for name in ("floor", "grid"):
            self._remove(name)
        plane = o3d.geometry.TriangleMesh.create_box(size, 0.01, size)
        plane.translate([cx - size / 2, self.floor_y - 0.012, cz - size / 2])
        plane.paint_uniform_color(FLOOR)
        plane.compute_vertex_normals()
        ticks = np.arange(-size / 2, size / 2 + 1e-9, step)
        y = self.floor_y + 0.001
        starts = [[cx + t, y, cz - size / 2] for t in ticks] + [[cx - size / 2, y, cz + t] for t in ticks]
        ends = [[cx + t, y, cz + size / 2] for t in ticks] + [[cx + size / 2, y, cz + t] for t in ticks]
        grid = o3d.geometry.LineSet()
        grid.points = o3d.utility.Vector3dVector(np.array(starts + ends))
        n = len(starts)
        grid.lines = o3d.utility.Vector2iVector(np.stack([np.arange(n), np.arange(n) + n], axis=1))
        grid.paint_uniform_color(GRID)
        self._add("floor", plane, self.flat_material)
        self._add("grid", grid, self.line_material)

    def set_vertices(self, vertices: np.ndarray, normals: np.ndarray | None = None) -> None:
        update_mesh(self.o3d, self.mesh, vertices, normals)
        self._remove("character")
        self._add("character", self.mesh, self.mesh_material)
        self._last_vertices = np.asarray(vertices)
        self._follow(self._last_vertices)

    def set_lines(self, name: str, points: np.ndarray | None, segments: np.ndarray | None,
                  colour: tuple[float, float, float]) -> None:
        """A stick figure (``points`` (N, 3), ``segments`` (K, 2)); None removes it."""
        self._remove(name)
        if points is None or segments is None or len(points) == 0:
            return
        o3d = self.o3d
        ls = o3d.geometry.LineSet()
        ls.points = o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64))
        ls.lines = o3d.utility.Vector2iVector(np.asarray(segments, dtype=np.int32))
        ls.paint_uniform_color(colour)
        self._add(name, ls, self.line_material)

    def _add(self, name, geometry, material) -> None:
        self.renderer.scene.add_geometry(name, geometry, material)
        self._has.add(name)

    def _remove(self, name: str) -> None:
        if name in self._has:
            self.renderer.scene.remove_geometry(name)
            self._has.discard(name)

    # ---------------------------------------------------------------- camera
    def render(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The frame (H, W, 3) uint8, and the 4×4 view and projection matrices it was drawn with."""
        centre, eye = self.camera_points()
        self.renderer.setup_camera(self.fov, centre, eye, [0.0, 1.0, 0.0])
        image = np.asarray(self.renderer.render_to_image())
        camera = self.renderer.scene.camera
        return image, np.asarray(camera.get_view_matrix()), np.asarray(camera.get_projection_matrix())


def update_mesh(o3d, mesh, vertices: np.ndarray, normals: np.ndarray | None) -> None:
    """Load one /mesh frame into an Open3D triangle mesh (computing normals when none came)."""
    mesh.vertices = o3d.utility.Vector3dVector(np.asarray(vertices, dtype=np.float64))
    if normals is not None:
        mesh.vertex_normals = o3d.utility.Vector3dVector(np.asarray(normals, dtype=np.float64))
    else:
        mesh.compute_vertex_normals()
