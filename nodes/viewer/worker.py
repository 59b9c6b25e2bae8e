"""The render process of the viewer node.

Open3D holds Python's GIL while it renders (measured: a 1 ms ticker thread stalls for the whole
20–90 ms of ``render_to_image``), so rendering on the node's own loop would delay every message
the node receives. The node therefore renders in a child process: it hands over the newest frame
whenever the renderer is free (one frame in flight, the rest skipped) and its loop stays free to
receive, measure latency and answer the graph.

Protocol (one-way pipes, pickled tuples; numpy arrays ride along)::

    node → worker: ("topology", faces, rest_vertices) | ("frame", meta, vertices, normals,
                   sensor_points, rig_joints, rig_parents, readout_lines) | ("close",)
    worker → node: ("ready", text) | ("error", text) | ("rendered", info) | ("closed", info)
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import sys
import signal
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable


#: where SCHED_IDLE is not available: the render process's niceness (larger = yields more)
NICENESS = 19
#: render priority "low": the niceness
LOW_NICENESS = 10


@dataclass
class RenderConfig:
    width: int = 640
    height: int = 480
    window: bool = False          # an on-screen window (needs a display) instead of offscreen
    output_dir: str = ""          # "" = write no frames
    gif: bool = True
    floor: bool = True
    renderer: str = "raster"      # offscreen: "raster" (software, nodes.viewer.raster) or "filament" (Open3D)
    priority: str = "low"         # the render process's CPU priority: idle | low | normal (see _lower_priority)


def _make_scene(cfg: RenderConfig):
    if cfg.window:
        from .window import WindowScene
        return WindowScene(cfg.width, cfg.height, floor=cfg.floor)
    if cfg.renderer == "filament":
        from .scene import CharacterScene
        return CharacterScene(cfg.width, cfg.height, floor=cfg.floor)
    from .scene import RasterScene
    return RasterScene(cfg.width, cfg.height, floor=cfg.floor)


@contextlib.contextmanager
def _quiet_stdout():
    """Filament greets on stdout ("FEngine (64 bits) created at …", "EGL(1.5)"): not the user's
    business. Errors still go to stderr."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _lower_priority(priority: str) -> None:
    """``idle``: run only when no other process wants the CPU (SCHED_IDLE: on a busy machine that
    can mean not at all); ``low``: niceness 10, a tenth of a normal process's share when they
    compete, and woken pipeline nodes preempt it; ``normal``: unchanged. Applies to this thread and
    the threads it starts later."""
    if priority == "idle":
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
            return
        except (AttributeError, OSError):
            priority = "lowest"
    if priority in ("low", "lowest"):
        os.nice(max(0, (LOW_NICENESS if priority == "low" else NICENESS) - os.nice(0)))


def worker_main(inbox, outbox, cfg: RenderConfig) -> None:
    """Entry point of the render process."""
    # the launcher stops a node by signalling its whole process group: the node, not this
    # process, decides when rendering ends (so the GIF is finished)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # llvmpipe rasterises with one thread per core by default: leave one core to the pipeline
    os.environ.setdefault("LP_NUM_THREADS", str(max(1, (os.cpu_count() or 2) - 1)))
    # drawing must not delay the pipeline it shows: on a 2-core machine the renderer would
    # otherwise take a core from retarget/filter/skin. Filament starts its render threads when it
    # is created, so its priority drops first (threads inherit it); the rasteriser has no threads
    # and starts (imports, loads its compiled kernels) at normal priority, alongside the other
    # nodes' start-up, and drops once ready — at idle priority it would wait for all of them.
    software = not cfg.window and cfg.renderer != "filament"
    if not software:
        _lower_priority(cfg.priority)
    try:
        with _quiet_stdout():
            scene = _make_scene(cfg)
    except Exception as e:  # e.g. no EGL/OpenGL library, or no display for a window
        outbox.send(("error", f"{type(e).__name__}: {e}"))
        return
    if software:
        _lower_priority(cfg.priority)
    from .output import FrameWriter
    writer = FrameWriter(cfg.output_dir, gif=cfg.gif) if cfg.output_dir else None
    saver = _FrameSaver(writer) if writer is not None else None
    kind = "window" if cfg.window else f"offscreen ({cfg.renderer})"
    outbox.send(("ready", f"{kind} {cfg.width}x{cfg.height}"))
    frames = 0
    try:
        while True:
            try:
                item = inbox.recv()
            except (EOFError, OSError):  # the node is gone
                break
            kind = item[0]
            if kind == "close":
                break
            if kind == "topology":
                scene.set_topology(item[1], item[2])
                continue
            _, meta, vertices, normals, sensor_points, rig_joints, rig_parents, lines = item
            t0 = time.perf_counter()
            scene.set_vertices(vertices, normals)
            scene.set_sensor_skeleton(sensor_points)
            scene.set_rig_skeleton(rig_joints, rig_parents)
            image, view, projection = scene.render()
            render_ms = (time.perf_counter() - t0) * 1e3
            frames += 1
            if saver is not None:
                meta = dict(meta, render_ms=round(render_ms, 2), width=int(image.shape[1]), height=int(image.shape[0]))
                if view is not None:
                    meta.update(view=view.tolist(), projection=projection.tolist())
                saver.put(image, lines, meta)  # waits only while the one before is still being written
            outbox.send(("rendered", {"frames": frames, "render_ms": render_ms,
                                      "write_ms": saver.last_ms if saver is not None else 0.0}))
    except (BrokenPipeError, ConnectionResetError, EOFError):
        pass  # the node is gone (killed): nobody to tell, no traceback; the GIF on disk is complete
    except Exception:
        try:
            outbox.send(("error", traceback.format_exc().rstrip()))
        except OSError:
            pass
    finally:
        try:
            if saver is not None:
                saver.close()
            gif = writer.finish() if writer is not None else None
        except Exception:
            gif = None
            try:
                outbox.send(("error", traceback.format_exc().rstrip()))
            except OSError:
                pass
        close = getattr(scene, "close", None)
        if close:
            close()
        try:
            outbox.send(("closed", {"frames": frames, "gif": str(gif) if gif else None,
                                    "folder": cfg.output_dir or None}))
        except (OSError, ValueError):
            pass


class _FrameSaver:
    """Writes the rendered frames (readout, PNG, index) on a thread of its own, in order, so that
    the next frame is drawn while the last one is being compressed (PNG encoding and the numba
    kernels release the GIL). One frame waits at most: a writer that falls behind holds the
    renderer back, and the node then skips (and counts) frames instead of queueing them."""

    def __init__(self, writer) -> None:
        import queue
        self.writer = writer
        self.queue: queue.Queue = queue.Queue(maxsize=1)
        self.error: BaseException | None = None
        self.last_ms = 0.0
        self.thread = threading.Thread(target=self._run, name="viewer-frame-writer", daemon=True)
        self.thread.start()

    def put(self, image, lines, meta) -> None:
        if self.error is not None:
            raise RuntimeError(f"writing frames failed: {self.error}") from self.error
        self.queue.put((image, lines, meta))

    def _run(self) -> None:
        from .output import draw_readout
        while True:
            item = self.queue.get()
            if item is None:
                return
            if self.error is not None:
                continue
            t0 = time.perf_counter()
            try:
                image, lines, meta = item
                self.writer.write(draw_readout(image, lines), meta)
            except Exception as e:  # a full disk: reported by the render loop, which stops
                self.error = e
            self.last_ms = (time.perf_counter() - t0) * 1e3

    def close(self) -> None:
        """Write what is queued, then stop."""
        self.queue.put(None)
        self.thread.join()
        if self.error is not None:
            raise RuntimeError(f"writing frames failed: {self.error}") from self.error


class RenderWorker:
    """The node's handle on its render process: latest-frame hand-over and replies.

    Nothing here blocks the node's loop: a pipe write blocks while the render process is busy
    or not yet reading (a 160 kB frame is more than a pipe holds), so a sender thread does the
    writing and the loop only drops the newest frame into a one-frame slot."""

    def __init__(self, cfg: RenderConfig, on_reply: Callable[[tuple], Any]) -> None:
        ctx = mp.get_context("spawn")  # a fresh interpreter: no copy of the node's sockets
        self._inbox_r, self._inbox_w = ctx.Pipe(duplex=False)
        self._outbox_r, self._outbox_w = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=worker_main, args=(self._inbox_r, self._outbox_w, cfg),
                                   name="viewer-render", daemon=True)
        self.process.start()
        self._inbox_r.close()
        self._outbox_w.close()
        self._cond = threading.Condition()
        self._busy = True              # until "ready": the renderer is being created
        self._slot: tuple | None = None  # the newest frame not yet handed over
        self._control: list[tuple] = []  # topology and close messages, in order, before frames
        self.skipped = 0
        self.closed = threading.Event()
        self.closed_info: dict = {}
        self._on_reply = on_reply
        self._reader = threading.Thread(target=self._read, name="viewer-render-replies", daemon=True)
        self._reader.start()
        self._sender = threading.Thread(target=self._send, name="viewer-render-sender", daemon=True)
        self._sender.start()

    @property
    def busy(self) -> bool:
        """A frame is being rendered or waits to be: the renderer is not idle."""
        with self._cond:
            return self._busy or self._slot is not None

    def _read(self) -> None:
        while True:
            try:
                reply = self._outbox_r.recv()
            except (EOFError, OSError):
                break
            if reply[0] == "closed":
                self.closed_info = reply[1]
                self.closed.set()
            self._on_reply(reply)
        if not self.closed.is_set():  # it died without a word (a crash in the GL driver, a kill)
            self.process.join(timeout=2.0)
            self._on_reply(("error", f"the render process exited unexpectedly (exit code {self.process.exitcode})"))
        self.closed.set()

    def _send(self) -> None:
        while True:
            with self._cond:
                while not self._control and (self._slot is None or self._busy):
                    self._cond.wait()
                if self._control:
                    item = self._control.pop(0)
                else:
                    item, self._slot, self._busy = self._slot, None, True
            try:
                self._inbox_w.send(item)
            except (OSError, ValueError):  # the render process is gone
                return
            if item[0] == "close":
                return

    def send_topology(self, faces, rest_vertices) -> None:
        with self._cond:
            self._control.append(("topology", faces, rest_vertices))
            self._cond.notify()

    def offer(self, frame: tuple) -> bool:
        """Make ``frame`` the next one to draw; False if it replaced one that was never drawn."""
        with self._cond:
            replaced = self._slot is not None
            self._slot = frame
            self.skipped += replaced
            self._cond.notify()
        return not replaced

    def done_one(self) -> None:
        """A render finished (or the renderer became ready): the next frame may go."""
        with self._cond:
            self._busy = False
            self._cond.notify()

    def close(self, timeout: float = 20.0) -> None:
        """Ask the renderer to finish (write the GIF) and wait for it; kill it if it hangs."""
        if self.process.is_alive():
            with self._cond:
                self._slot = None
                self._control.append(("close",))
                self._cond.notify()
            self.closed.wait(timeout)
            # its files are complete once it said "closed"; the interpreter's exit (Open3D's
            # teardown) takes 1-2 s on a loaded machine: give it that before a kill
            self.process.join(timeout=10.0 if self.closed.is_set() else 2.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=2.0)
        self._sender.join(timeout=1.0)
        self._inbox_w.close()
