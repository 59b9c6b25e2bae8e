"""skin: /pose → /mesh — the character's surface following its skeleton (paper §2.2)."""

from __future__ import annotations

import time

import numpy as np

import messages as msg
from nodes.rig.forward_kinematics import skinning_matrices
from nodes.runtime import Node, Parameter
from nodes.paths import resolve


def _one_blas_thread() -> None:
    """Multi-threaded BLAS spin-waits on a shared 2-core machine: an 0.1 ms product then takes
    8 ms at p95. A node is one process doing small products, so one thread is always faster."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


class SkinNode(Node):
    """Deforms the rig's mesh by each /pose (LBS or DQS with heat or artist weights) onto /mesh."""

    parameters = [
        Parameter("rig", str, "rigs/makehuman/rig.yaml", description="rig file (its mesh is skinned)"),
        Parameter("skinning", str, "dqs", choices=("lbs", "dqs"),
                  description="linear blend (the paper) or dual quaternion (no twist collapse)"),
        Parameter("normals", bool, False, description="also publish unit vertex normals"),
        Parameter("weights", str, "heat", choices=("heat", "artist"),
                  description="bone heat (cached next to the rig) or the rig's artist weights"),
    ]

    def setup(self) -> None:
        from nodes.rig import load_rig
        from nodes.skin.rig_weights import rig_weights

        _one_blas_thread()
        p = self.params
        self.rig = load_rig(resolve(p.rig, "rig file"))
        t0 = time.perf_counter()
        sw = rig_weights(self.rig, p.weights)
        self.log.info("%s weights for %d vertices %s in %.2f s", p.weights, len(sw.vertices),
                      "read from cache" if sw.from_cache else "computed", time.perf_counter() - t0)
        rest = sw.vertices.astype(np.float32)
        rest_normals = None
        if p.normals:
            from nodes.skin.mesh_cleanup import vertex_normals   # no trimesh import at start-up
            rest_normals = vertex_normals(sw.vertices, sw.faces)
        if p.skinning == "dqs":      # import only the skinner used (dqs pulls in scipy's Rotation)
            from nodes.skin.dqs import DualQuaternionSkinner as skinner
        else:
            from nodes.skin.lbs import LinearBlendSkinner as skinner
        self.skin = skinner(rest, sw.indices, sw.weights, self.rig.n_joints, rest_normals=rest_normals)
        self.parents = self.rig.parents
        self.rest_positions = self.rig.rest_positions
        self.mesh_pub = self.publisher("/mesh", msg.MeshVertices)
        self.topology_pub = self.publisher("/mesh/topology", msg.MeshTopology, latched=True)
        self.topology_pub.publish(msg.MeshTopology(rig=self.rig.name, faces=sw.faces.astype(np.int32),
                                                   rest_vertices=rest, stamp=time.time()))
        # a short reliable queue, not "latest": skinning takes ~1 ms, so a backlog never builds,
        # and a burst must not lose its newest pose (the "latest" policy keeps the oldest one)
        self.subscribe("/pose", msg.Pose, self.on_pose, queue=4)
        self.dropped = {"wrong_rig": 0, "invalid": 0}
        self.skin_ms: list[float] = []
        self.diagnostics_extra["dropped"] = self.dropped
        self.timer(1.0, self._report)

    def on_pose(self, m: msg.Pose) -> None:
        problem = self._check(m)
        if problem:
            self._drop(problem, m)
            return
        t0 = time.perf_counter()
        M = skinning_matrices(self.parents, self.rest_positions, m.rotations, m.root_translation)
        vertices, normals = self.skin(M, normals=self.params.normals)
        self.skin_ms.append((time.perf_counter() - t0) * 1e3)
        self.mesh_pub.publish(msg.MeshVertices(vertices=vertices, normals=normals, stamp=m.stamp))

    def _check(self, m: msg.Pose) -> str | None:
        if m.rig != self.rig.name:
            return "wrong_rig"
        q = m.rotations
        if q.shape != (self.rig.n_joints, 4) or not (np.isfinite(q).all() and np.isfinite(m.root_translation).all()):
            return "invalid"
        norms = np.linalg.norm(q, axis=1)
        if (np.abs(norms - 1) > 1e-3).any():
            return "invalid"
        return None

    def _drop(self, kind: str, m: msg.Pose) -> None:
        self.dropped[kind] += 1
        if self.dropped[kind] in (1, 10, 100, 1000) or self.dropped[kind] % 10000 == 0:
            expected = (f"rig '{self.rig.name}'" if kind == "wrong_rig"
                        else f"{self.rig.n_joints} finite unit quaternions")
            self.log.warning("dropped %d /pose message(s) (%s): expected %s, got rig '%s' with rotations %s",
                             self.dropped[kind], kind, expected, m.rig, m.rotations.shape)

    def _report(self) -> None:
        if self.skin_ms:
            ms = np.asarray(self.skin_ms[-300:])
            self.diagnostics_extra["skin_ms"] = {"median": round(float(np.median(ms)), 3),
                                                 "p99": round(float(np.percentile(ms, 99)), 3)}
            del self.skin_ms[:-300]
