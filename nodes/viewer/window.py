"""On-screen viewer window (Open3D's classic ``Visualizer``, OpenGL through GLFW; needs a display).

Same interface as :class:`nodes.viewer.scene.CharacterScene`, so the render process can use either.
The user can orbit and zoom with the mouse; the camera is set once per topology, not every frame.
"""

from __future__ import annotations

import numpy as np

from .scene import (update_mesh, BACKGROUND, CHARACTER, FLOOR, NITE15_BONES, RIG_SKELETON, SENSOR_SKELETON,
                    SceneLayout, bone_segments)


class WindowScene(SceneLayout):
    def __init__(self, width: int = 640, height: int = 480, floor: bool = True) -> None:
        import open3d as o3d

        self.o3d = o3d
        self.vis = o3d.visualization.Visualizer()
        if not self.vis.create_window("depthpuppet", width, height):
            raise RuntimeError("could not open a window (is DISPLAY set to a running X server?)")
        opt = self.vis.get_render_option()
        opt.background_color = np.asarray(BACKGROUND)
        opt.line_width = 3.0
        self.show_floor = floor
        self.mesh = None
        self.lines: dict[str, object] = {}
        self._reset_layout(np.zeros((1, 3)))

    def set_topology(self, faces, rest_vertices) -> None:
        o3d = self.o3d
        self.vis.clear_geometries()
        self.lines.clear()
        rest = self._reset_layout(rest_vertices)
        self.mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(rest),
                                              o3d.utility.Vector3iVector(np.asarray(faces, dtype=np.int32)))
        self.mesh.paint_uniform_color(CHARACTER)
        self.mesh.compute_vertex_normals()
        self.vis.add_geometry(self.mesh, reset_bounding_box=True)
        if self.show_floor:
            plane = o3d.geometry.TriangleMesh.create_box(8.0, 0.01, 8.0)
            plane.translate([rest[:, 0].mean() - 4.0, self.floor_y - 0.012, rest[:, 2].mean() - 4.0])
            plane.paint_uniform_color(FLOOR)
            plane.compute_vertex_normals()
            self.vis.add_geometry(plane, reset_bounding_box=False)
        ctl = self.vis.get_view_control()
        ctl.set_front([0.0, 0.12, 1.0])
        ctl.set_up([0.0, 1.0, 0.0])
        ctl.set_lookat([float(rest[:, 0].mean()), self.floor_y + 0.85, float(rest[:, 2].mean())])
        ctl.set_zoom(1.4)

    def set_vertices(self, vertices, normals=None) -> None:
        update_mesh(self.o3d, self.mesh, vertices, normals)
        self.vis.update_geometry(self.mesh)
        self._last_vertices = np.asarray(vertices)

    def _set_lines(self, name, points, segments, colour) -> None:
        o3d = self.o3d
        ls = self.lines.get(name)
        if points is None:
            if ls is not None:
                self.vis.remove_geometry(ls, reset_bounding_box=False)
                del self.lines[name]
            return
        if ls is None:
            ls = self.lines[name] = o3d.geometry.LineSet()
            ls.points = o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64))
            ls.lines = o3d.utility.Vector2iVector(np.asarray(segments, dtype=np.int32))
            ls.paint_uniform_color(colour)
            self.vis.add_geometry(ls, reset_bounding_box=False)
        else:
            ls.points = o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64))
            self.vis.update_geometry(ls)

    def set_sensor_skeleton(self, points_camera) -> None:
        if points_camera is None:
            return self._set_lines("sensor", None, None, SENSOR_SKELETON)
        self._set_lines("sensor", self.sensor_points(points_camera), NITE15_BONES, SENSOR_SKELETON)

    def set_rig_skeleton(self, joints, parents) -> None:
        if joints is None or parents is None:
            return self._set_lines("rig", None, None, RIG_SKELETON)
        self._set_lines("rig", self.rig_points(joints), bone_segments(parents), RIG_SKELETON)

    def render(self):
        """The window's picture; no camera matrices (the classic Visualizer's pinhole export does
        not reproduce its own projection exactly), so frames.jsonl has none in window mode."""
        self.vis.poll_events()
        self.vis.update_renderer()
        image = (np.asarray(self.vis.capture_screen_float_buffer(do_render=True)) * 255).astype(np.uint8)
        return image, None, None

    def close(self) -> None:
        self.vis.destroy_window()
