"""export: /pose → a BVH written while the graph runs, and an animated GLB character.

An extra subscriber like ``bag record`` (``include: [launch/export.yaml]`` in any launch file, or
``depthpuppet run export -p bvh=take.bvh``). Every /pose that reaches it is one BVH frame, written
and flushed at once; the GLB is rewritten every ``checkpoint`` seconds and at the end. SIGINT /
SIGTERM (Ctrl-C on the launch) finalise both files; after a crash the BVH holds every frame
written and the GLB the last checkpoint. The files' conventions: :mod:`nodes.export.bvh_writer`,
:mod:`nodes.export.gltf_writer`; gap handling: :mod:`nodes.export.take_writer`.
"""

from __future__ import annotations

import time

import numpy as np

import messages as msg
from nodes.errors import UserError
from nodes.paths import resolve
from nodes.runtime import Node, Parameter


def default_output(suffix: str) -> str:
    return time.strftime(f"export-%Y%m%d-%H%M%S.{suffix}")


class ExportNode(Node):
    """Writes /pose to a BVH (incrementally) and an animated, skinned GLB of the rig's character."""

    parameters = [
        Parameter("rig", str, "rigs/makehuman/rig.yaml", description="rig file of the poses (its mesh goes in the GLB)"),
        Parameter("bvh", str, "auto", description="BVH file to write; auto = export-DATE-TIME.bvh, empty = none"),
        Parameter("gltf", str, "auto", description="GLB file to write; auto = export-DATE-TIME.glb, empty = none"),
        Parameter("units", str, "m", choices=("m", "cm"), description="BVH length unit"),
        Parameter("weights", str, "heat", choices=("heat", "artist"), description="GLB skin weights"),
        Parameter("rate", float, 0.0, range=(0.0, 1000.0),
                  description="frame rate in Hz for the BVH frame time; 0 = learn it from the stamps"),
        Parameter("checkpoint", float, 10.0, range=(0.0, 3600.0),
                  description="rewrite the GLB this often (s) so a crash keeps it; 0 = only at the end"),
        Parameter("queue", int, 1000, range=(1, 1_000_000), description="receive queue (poses)"),
    ]

    def setup(self) -> None:
        from nodes.export.take_writer import TakeWriter
        from nodes.rig import load_rig

        p = self.params
        self.rig = load_rig(resolve(p.rig, "rig file"))
        bvh = default_output("bvh") if p.bvh == "auto" else (p.bvh or None)
        gltf = default_output("glb") if p.gltf == "auto" else (p.gltf or None)
        if bvh is None and gltf is None:
            raise UserError(f"node '{self.name}': parameters 'bvh' and 'gltf': expected at least one output file")
        self.writer = TakeWriter(self.rig, bvh=bvh, gltf=gltf, units=p.units, weights=p.weights,
                                 period=1.0 / p.rate if p.rate > 0 else 0.0)
        self.received = 0
        self.missed = 0
        self.dropped = {"wrong_rig": 0, "invalid": 0, "stamp": 0}
        self._last_seq: dict[int, int] = {}
        self.subscribe("/pose", msg.Pose, self.on_pose, queue=p.queue)
        self.subscribe("/rig", msg.Rig, self.on_rig, queue=4)
        if gltf is not None and p.checkpoint > 0:
            self.timer(p.checkpoint, self._checkpoint)
        self.timer(1.0, self._update_diagnostics)
        self.log.info("exporting /pose of rig %s to %s", self.rig.name,
                      " and ".join(str(x) for x in (self.writer.bvh_path, self.writer.gltf_path) if x))

    def on_rig(self, m: msg.Rig) -> None:
        """The graph's rig (latched, from the retarget) must be the one exported: say so at once."""
        rest = np.asarray(m.rest_positions, dtype=np.float64)
        if (m.name != self.rig.name or tuple(m.joint_names) != tuple(self.rig.joint_names)
                or rest.shape != self.rig.rest_positions.shape
                or not np.allclose(rest, self.rig.rest_positions, atol=1e-5)):
            self.log.warning("the graph's /rig is '%s' (%d joints), this exporter's rig file %s is '%s' (%d joints): "
                             "its poses will be dropped; run with -p rig=<that rig's file>", m.name,
                             len(m.joint_names), self.rig.path, self.rig.name, self.rig.n_joints)

    def on_pose(self, m: msg.Pose) -> None:
        self.received += 1
        last = self._last_seq.get(m.publisher)
        if last is not None and m.seq > last + 1:
            self.missed += m.seq - last - 1
        self._last_seq[m.publisher] = m.seq
        if m.rig != self.rig.name or m.rotations.shape != (self.rig.n_joints, 4):
            self._drop("wrong_rig", f"rig '{m.rig}' with {len(m.rotations)} joints; expected "
                                    f"'{self.rig.name}' with {self.rig.n_joints}")
            return
        q = np.asarray(m.rotations, dtype=np.float64)
        if not (np.isfinite(q).all() and np.isfinite(m.root_translation).all()
                and (np.abs(np.linalg.norm(q, axis=1) - 1.0) < 1e-3).all()):
            self._drop("invalid", "non-finite values or non-unit quaternions")
            return
        if not self.writer.add(m.stamp, m.rotations, m.root_translation):
            self._drop("stamp", f"stamp {m.stamp:.6f} not after the previous pose's")

    def _checkpoint(self) -> None:
        try:
            self.writer.checkpoint()
        except UserError as e:     # e.g. disk full: the BVH goes on; the GLB is tried again later
            self.log.warning("GLB checkpoint failed: %s", e)

    def _drop(self, kind: str, why: str) -> None:
        self.dropped[kind] += 1
        n = self.dropped[kind]
        if n in (1, 10, 100, 1000) or n % 10000 == 0:
            self.log.warning("dropped %d /pose message(s) (%s): %s", n, kind, why)

    def _update_diagnostics(self) -> None:
        self.diagnostics_extra.update(received=self.received, written=self.writer.frames, missed=self.missed,
                                      held=self.writer.held, dropped=dict(self.dropped))

    def teardown(self) -> None:
        if not hasattr(self, "writer"):
            return
        t0 = time.perf_counter()
        self.writer.close()
        self.log.info("wrote %s; received %d /pose, %d missed (sequence gaps), %d dropped; finalised in %.0f ms",
                      self.writer.summary(), self.received, self.missed, sum(self.dropped.values()),
                      (time.perf_counter() - t0) * 1e3)
