"""viewer: draws the character (/mesh on /mesh/topology), optionally the sensor skeleton and the
retargeted rig beside it, a floor, and a readout of rate and latency.

With a display it opens a window; without one (or ``headless: true``) it renders offscreen
(Open3D/Filament on EGL) and writes PNG frames, ``frames.jsonl`` and ``viewer.gif`` into
``output_dir``. It keeps up by drawing only the newest frame: /mesh is subscribed with the
"latest" policy and rendering happens in a child process (see :mod:`nodes.viewer.worker`), so
the node's loop only receives and measures. Headless, the default software rasteriser draws a
640×480 frame in a few milliseconds (``renderer: raster``; Open3D's Filament on Mesa's llvmpipe,
``renderer: filament``, takes 20–60 ms), so every frame of a 30 Hz stream is drawn when the CPU is
not taken by others. What was not drawn is counted and shown: the readout's "dropped" and the
``viewer`` entry of /diagnostics (``dropped``: /mesh messages received or missed but never drawn;
``drawn_fps``). ``viewer.gif`` keeps the first 300 drawn frames at up to 15 per second.
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict, deque
from pathlib import Path

import numpy as np

import messages as msg
from nodes.runtime import Node, Parameter, UserError


#: recent messages kept per topic to find the one with a mesh frame's stamp
KEEP = 60


def _keep(store: OrderedDict, m) -> None:
    store[m.stamp] = m
    while len(store) > KEEP:
        store.popitem(last=False)


def _at(store: OrderedDict, stamp: float):
    """The message with ``stamp``, else the newest one (None if there is none)."""
    return store.get(stamp) or (next(reversed(store.values())) if store else None)


RENDER_HINT = ("\n  headless rendering needs EGL and Mesa's software OpenGL: "
               "apt-get install libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri")


def display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class ViewerNode(Node):
    """Draws /mesh (+ /skeleton, /rig + /pose) in a window, or headless into PNG frames and a GIF."""

    parameters = [
        Parameter("headless", str, "auto", choices=("auto", "true", "false"),
                  description="auto: offscreen when there is no DISPLAY; true: always offscreen; false: a window"),
        Parameter("output_dir", str, "out/viewer",
                  description="folder for the frames, frames.jsonl, receipts.csv and viewer.gif (see write_frames)"),
        Parameter("width", int, 640, range=(64, 4096), description="image width (pixels)"),
        Parameter("height", int, 480, range=(64, 4096), description="image height (pixels)"),
        Parameter("every_n", int, 1, range=(1, 10000), description="draw every n-th /mesh message received"),
        Parameter("max_frames", int, 0, range=(0, 10**9), description="stop drawing after this many (0: no limit)"),
        Parameter("exit_after", bool, False, description="exit when max_frames have been drawn"),
        Parameter("idle_exit", float, 0.0, range=(0.0, 1e6),
                  description="exit this many seconds after /mesh stops (0: never); ends a demo"),
        Parameter("gif", bool, True, description="headless: also write viewer.gif"),
        Parameter("floor", bool, True, description="draw a floor"),
        Parameter("renderer", str, "raster", choices=("raster", "filament"),
                  description="offscreen: the software rasteriser (fast) or Open3D's Filament (slow on llvmpipe)"),
        Parameter("render_priority", str, "low", choices=("idle", "low", "normal"),
                  description="CPU priority of the render process: idle (only spare CPU; starves on a busy "
                              "machine), low (niceness 10; the pipeline comes first), normal"),
        Parameter("skeleton", bool, True, description="draw the sensor skeleton (/skeleton) beside the character"),
        Parameter("rig", bool, True, description="draw the retargeted rig (/rig + /pose) beside the character"),
        Parameter("readout", bool, True, description="overlay rate and latency on the frames"),
        Parameter("write_frames", str, "auto", choices=("auto", "true", "false"),
                  description="auto: headless writes frames, a window does not"),
    ]

    def setup(self) -> None:
        from nodes.viewer.worker import RenderConfig, RenderWorker

        p = self.params
        if p.headless == "false" and not display_available():
            raise UserError(f"node '{self.name}': parameter 'headless': false needs a display "
                            "(DISPLAY is not set); use headless:=true or auto")
        window = p.headless == "false" or (p.headless == "auto" and display_available())
        write = p.write_frames == "true" or (p.write_frames == "auto" and not window)
        self.output_dir = Path(p.output_dir).resolve() if write else None
        self.receipts = None
        if self.output_dir:
            try:
                self.output_dir.mkdir(parents=True, exist_ok=True)
                self.receipts = open(self.output_dir / "receipts.csv", "w", buffering=1)  # a line at a time: tail -f
            except OSError as e:
                raise UserError(f"node '{self.name}': parameter 'output_dir': cannot write to {p.output_dir} "
                                f"({e.strerror})") from None
            self.receipts.write("stamp,seq,receipt,latency_ms\n")
        self.worker = RenderWorker(RenderConfig(width=p.width, height=p.height, window=window,
                                                output_dir=str(self.output_dir or ""), gif=p.gif, floor=p.floor,
                                                renderer=p.renderer, priority=p.render_priority),
                                   lambda reply: self.call_soon_threadsafe(self._on_worker, reply))
        self.topology: msg.MeshTopology | None = None
        self.topology_key = None
        self.rig: msg.Rig | None = None
        self.poses: OrderedDict[float, msg.Pose] = OrderedDict()
        self.received = 0
        self.drawn = 0
        self.rendered = 0
        self.render_ms: list[float] = []
        self.last_mesh_time = None
        self.counts = {"no_topology": 0, "wrong_size": 0, "skipped": 0, "dropped": 0, "drawn_fps": 0.0}
        self.drawn_times: deque[float] = deque(maxlen=60)  # when the renderer finished each frame
        self.diagnostics_extra["viewer"] = self.counts
        self.mesh_sub = self.subscribe("/mesh", msg.MeshVertices, self.on_mesh, queue="latest")
        self.subscribe("/mesh/topology", msg.MeshTopology, self.on_topology, queue=4)
        # skeletons and labels are kept by stamp, to draw the ones of the frame the mesh comes from
        # (the filter's lag puts the mesh frames behind the sensor's)
        self.skeletons: OrderedDict[float, msg.Skeleton] = OrderedDict()
        self.labels: OrderedDict[float, msg.FrameLabel] = OrderedDict()
        if p.skeleton:
            self.subscribe("/skeleton", msg.Skeleton, self.on_skeleton, queue=100)
        self.label_sub = None  # subscribed once the viewer can draw (see _maybe_ready)
        self.renderer_ready = False
        if p.rig:
            self.subscribe("/rig", msg.Rig, self.on_rig, queue=4)
            self.subscribe("/pose", msg.Pose, self.on_pose, queue=100)
        if p.idle_exit > 0 or p.exit_after:
            self.timer(0.1, self._check_exit)
        if window:
            self.log.info("drawing in a window (%dx%d)", p.width, p.height)
        else:
            self.log.info("no display: rendering offscreen (%dx%d) into %s", p.width, p.height,
                          self.output_dir or "nowhere (write_frames false)")

    # ------------------------------------------------------------------ callbacks
    def on_topology(self, m: msg.MeshTopology) -> None:
        key = (m.publisher, m.seq)
        if key == self.topology_key:
            return
        self.topology, self.topology_key = m, key
        self.worker.send_topology(np.array(m.faces), np.array(m.rest_vertices))
        self.log.info("topology of '%s': %d vertices, %d faces", m.rig, len(m.rest_vertices), len(m.faces))
        self._maybe_ready()

    def _maybe_ready(self) -> None:
        """Once the renderer is up and the character known, subscribe to the sensor model's frame
        labels (shown in the readout). A replay can wait for that subscriber (``wait_for:
        [/skeleton/label]``) so that a take is drawn from its first frame."""
        if self.renderer_ready and self.topology is not None and self.label_sub is None:
            self.label_sub = self.subscribe("/skeleton/label", msg.FrameLabel, self.on_label, queue=100)

    def on_label(self, m: msg.FrameLabel) -> None:
        _keep(self.labels, m)

    def on_skeleton(self, m: msg.Skeleton) -> None:
        _keep(self.skeletons, m)

    def on_rig(self, m: msg.Rig) -> None:
        self.rig = m

    def on_pose(self, m: msg.Pose) -> None:
        _keep(self.poses, m)

    def on_mesh(self, m: msg.MeshVertices) -> None:
        now = time.time()
        self.last_mesh_time = time.monotonic()
        self.received += 1
        if self.receipts:
            self.receipts.write(f"{m.stamp:.6f},{m.seq},{now:.6f},{(now - m.stamp) * 1e3:.3f}\n")
        if self.topology is None:
            self.counts["no_topology"] += 1
            return
        if m.vertices.shape != self.topology.rest_vertices.shape:
            self.counts["wrong_size"] += 1
            if self.counts["wrong_size"] in (1, 100):
                self.log.warning("/mesh has %d vertices, the topology %d: dropped (%d so far)",
                                 len(m.vertices), len(self.topology.rest_vertices), self.counts["wrong_size"])
            return
        p = self.params
        if (self.received - 1) % p.every_n or (p.max_frames and self.drawn >= p.max_frames):
            return
        if not self.worker.offer(self._frame(m, now)):
            self.counts["skipped"] += 1  # replaced before the renderer was free: newest only
        self.drawn += 1

    def _frame(self, m: msg.MeshVertices, now: float) -> tuple:
        rig_joints = rig_parents = None
        pose = _at(self.poses, m.stamp)
        if self.rig is not None and pose is not None and len(pose.rotations) == len(self.rig.parents):
            from nodes.rig.forward_kinematics import global_rotations_positions
            _, rig_joints = global_rotations_positions(self.rig.parents, self.rig.rest_positions,
                                                       pose.rotations, pose.root_translation)
            rig_parents = np.array(self.rig.parents)
        skeleton = None
        sk = _at(self.skeletons, m.stamp)
        if sk is not None and sk.positions.shape == (15, 3):
            skeleton = np.array(sk.positions)
        lines = []
        if self.params.readout:
            st = self.mesh_sub.stats
            lat = np.fromiter(st.latency, float) * 1e3 if st.latency else np.zeros(1)
            render = f"{np.median(self.render_ms[-30:]):.0f} ms" if self.render_ms else "-"
            lines = [f"/mesh {st.rate():5.1f} Hz   latency {np.median(lat):5.1f} ms (p99 {np.percentile(lat, 99):.1f})",
                     f"frame {m.seq}   drawn {self.counts['drawn_fps']:4.1f} fps   dropped {self._dropped()}"
                     f"   render {render}"]
            label = self.labels.get(m.stamp)
            if label is not None and label.kind != "ok":
                lines.append(f"sensor model: {label.kind} frame (joints {', '.join(map(str, label.joints.tolist()))})")
        meta = {"stamp": m.stamp, "seq": m.seq, "received": now, "latency_ms": round((now - m.stamp) * 1e3, 3),
                "pose_stamp": pose.stamp if pose is not None else None}
        normals = np.array(m.normals) if m.normals is not None else None
        return ("frame", meta, np.array(m.vertices), normals, skeleton, rig_joints, rig_parents, lines)

    def _dropped(self) -> int:
        """/mesh frames never drawn: lost on the way (sequence gaps), superseded on arrival
        ("latest" queue), or replaced while the renderer was busy. ``every_n`` and ``max_frames``
        are choices, not drops."""
        st = self.mesh_sub.stats
        return st.missed + st.skipped + self.counts["skipped"]

    def _on_worker(self, reply: tuple) -> None:
        kind, info = reply
        if kind == "error":
            self.log.error("renderer: %s%s", info, "" if self.renderer_ready else RENDER_HINT)
            self.shutdown(1)
        elif kind == "ready":
            self.log.info("renderer ready: %s", info)
            self.renderer_ready = True
            self.worker.done_one()
            self._maybe_ready()
        elif kind == "rendered":
            self.rendered = info["frames"]
            self.render_ms.append(info["render_ms"])
            t = self.drawn_times
            t.append(time.monotonic())
            self.counts["drawn_fps"] = round((len(t) - 1) / (t[-1] - t[0]), 2) if len(t) > 1 and t[-1] > t[0] else 0.0
            self.counts["dropped"] = self._dropped()
            del self.render_ms[:-300]
            self.diagnostics_extra["render_ms_median"] = round(float(np.median(self.render_ms)), 2)
            self.diagnostics_extra["write_ms_last"] = round(float(info.get("write_ms", 0.0)), 2)
            self.diagnostics_extra["rendered"] = self.rendered
            self.worker.done_one()

    def _check_exit(self) -> None:
        p = self.params
        if p.exit_after and p.max_frames and self.rendered >= p.max_frames:
            self.log.info("drew %d frames (max_frames): exiting", self.rendered)
            self.shutdown(0)
        elif p.idle_exit > 0 and self.last_mesh_time is not None and not self.worker.busy \
                and time.monotonic() - self.last_mesh_time > p.idle_exit:
            self.log.info("no /mesh for %.1f s: exiting", p.idle_exit)
            self.shutdown(0)

    def teardown(self) -> None:
        if self.receipts:
            self.receipts.close()
        worker = getattr(self, "worker", None)
        if worker is None:  # setup failed before the renderer started
            return
        worker.close()
        info = worker.closed_info
        if self.output_dir:
            gif = info.get("gif")
            self.log.info("wrote %d frames to %s%s", info.get("frames", 0), self.output_dir,
                          f" (animation: {gif})" if gif else "")
