"""Bone weights for a rig: the glue between ``nodes.rig.Rig`` and the array functions.

* the rest mesh: ``rig.mesh_path`` — OBJ (vertex order kept, as the artist weights index it) or a
  skinned glTF (bind-pose world positions, :func:`~nodes.skin.artist_weights.read_gltf_skin`);
* the bones: one segment per joint, head → tail (``rig.rest_positions``, ``rig.rest_tails``);
* ``method="heat"``: :func:`~nodes.skin.bone_heat.bone_heat_weights`;
  ``method="artist"``: the rig's ``artist_weights`` summed onto its joints through
  ``artist_bones`` (glTF joints named like the rig's joints map to themselves);
* cached next to the rig as ``<rig dir>/weights.<method>.npz``, keyed by a hash of mesh file, bones and
  method and the source of the modules computing them (:mod:`~nodes.skin.weight_cache`):
  the second launch reads it in milliseconds, and an upgraded algorithm never reads stale weights.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from nodes.errors import UserError

from .artist_weights import coarsen_weights, read_gltf_skin, read_mhw
from .mesh_cleanup import read_obj_triangles
from .weight_cache import load_weights, save_weights, weights_key

__all__ = ["SkinWeights", "load_mesh", "rig_weights", "cache_path"]

log = logging.getLogger(__name__)
METHODS = ("heat", "artist")
INFLUENCES = 4


@dataclass
class SkinWeights:
    vertices: np.ndarray      # (V,3) float64 rest mesh, metres, character frame
    faces: np.ndarray         # (F,3) int64
    indices: np.ndarray       # (V,4) int32 joint indices, dominant first
    weights: np.ndarray       # (V,4) float32, rows sum to 1
    dense: np.ndarray         # (V,J) float32 before keeping the 4 largest
    cache: Path | None        # the file read or written, None if caching was off or failed
    from_cache: bool


def load_mesh(path: str | Path, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(V,3) float64 vertices (times ``scale``: the rig's ``units`` in metres) and (F,3) int64
    triangles of an OBJ/PLY/STL/OFF or skinned glTF."""
    path = Path(path)
    V, F = _read_mesh(path)
    return (V * scale if scale != 1.0 else V), F


def _read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    if path.suffix.lower() in (".glb", ".gltf"):
        g = read_gltf_skin(path)
        return g["vertices"], g["faces"]
    if path.suffix.lower() == ".obj":        # plain OBJ: no trimesh import (0.5-1 s) on the cold path
        try:
            fast = read_obj_triangles(path.read_text(errors="replace"))
        except OSError as e:
            raise UserError(f"{path}: cannot read mesh ({e.strerror})") from None
        if fast is not None:
            return fast
    import warnings

    import trimesh
    try:
        with warnings.catch_warnings():   # trimesh's UV handling warns about faces without UVs
            warnings.simplefilter("ignore", RuntimeWarning)
            m = trimesh.load(path, process=False, maintain_order=True, force="mesh")
    except Exception as e:   # trimesh raises many types for a bad file
        raise UserError(f"{path}: expected a triangle mesh ({type(e).__name__}: {e})") from None
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise UserError(f"{path}: expected a triangle mesh with faces")
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _check_same_frame(rig, V: np.ndarray) -> None:
    """Joints and mesh must share units and frame; weights computed otherwise look plausible
    and are garbage, so refuse when most joints lie outside the mesh's (padded) bounding box or
    the skeleton is far smaller or larger than the mesh (a units mistake)."""
    lo, hi = V.min(0), V.max(0)
    pad = 0.1 * np.linalg.norm(hi - lo)
    inside = np.all((rig.rest_positions >= lo - pad) & (rig.rest_positions <= hi + pad), axis=1)
    ends = np.vstack([rig.rest_positions, rig.rest_tails])
    ratio = np.linalg.norm(ends.max(0) - ends.min(0)) / max(np.linalg.norm(hi - lo), 1e-12)
    if len(ends) > 2 and not 0.25 <= ratio <= 2.0:
        raise UserError(f"{rig.path}: field 'mesh': expected the mesh in the joints' frame and units "
                        f"(metres); the skeleton spans {ratio:.3g} × the mesh's size")
    if inside.mean() < 0.5:
        raise UserError(f"{rig.path}: field 'mesh': expected the mesh in the joints' frame and units "
                        f"(metres); {int((~inside).sum())} of {len(inside)} joints lie outside its bounds "
                        f"{np.round(lo, 3).tolist()}..{np.round(hi, 3).tolist()}")


def _code_stamp(method: str) -> str:
    """The source of the modules that compute the weights: a new version misses the cache."""
    here = Path(__file__).parent
    names = (["bone_heat.py", "laplacian.py", "visibility.py", "segment_kernels.py", "mesh_cleanup.py",
                                    "accessories.py"]
             if method == "heat" else ["artist_weights.py", "../rig/gltf.py"])
    return weights_key(*[(here / n).read_bytes() for n in names])


def cache_path(rig, method: str) -> Path:
    return Path(rig.path).parent / f"weights.{method}.npz"


def _artist_dense(rig, n_vertices: int) -> np.ndarray:
    if rig.artist_weights is None:
        raise UserError(f"{rig.path}: field 'artist_weights': expected a file (weights=artist needs one)")
    joint_of = {b: rig.index(j) for j, bones in rig.artist_bones.items() for b in bones}
    if rig.artist_weights_format == "mhw":
        names, W = read_mhw(rig.artist_weights, n_vertices)
        parents = _mhskel_parents(rig.artist_weights)
    elif rig.artist_weights_format == "gltf":
        g = read_gltf_skin(rig.artist_weights)
        names, W, parents = g["joint_names"], g["weights"], g["joint_parents"]
        if W.shape[0] != n_vertices:
            raise UserError(f"{rig.artist_weights}: expected {n_vertices} skinned vertices like the rig's mesh, got {W.shape[0]}")
        joint_of = {**{n: rig.index(n) for n in names if n in rig.joint_names}, **joint_of}
    else:
        raise UserError(f"{rig.path}: field 'artist_weights.format': expected mhw or gltf")

    def mapped(bone, seen=()):
        return bone in joint_of or (bone in parents and bone not in seen and parents[bone] is not None
                                    and mapped(parents[bone], (*seen, bone)))

    unmapped = [b for b in names if not mapped(b)]
    if unmapped:
        log.warning("%s: %d artist bones not in 'artist_bones' (nor below one) go to the root joint: %s",
                    rig.path, len(unmapped), ", ".join(unmapped[:8]) + (" …" if len(unmapped) > 8 else ""))
    return coarsen_weights(W, names, parents, joint_of, rig.n_joints, default_joint=rig.root)


def _mhskel_parents(mhw_path: Path) -> dict[str, str | None]:
    """Bone hierarchy from a ``.mhskel`` next to the weights, so unlisted bones follow their
    nearest listed ancestor; empty if there is none (unlisted bones then go to the root)."""
    for candidate in sorted(Path(mhw_path).parent.glob("*.mhskel")):
        try:
            return {b: v.get("parent") for b, v in json.loads(candidate.read_text())["bones"].items()}
        except (OSError, ValueError, KeyError, AttributeError):
            continue
    return {}


def rig_weights(rig, method: str = "heat", *, use_cache: bool = True, force: bool = False,
                progress: Callable[[str], None] | None = None) -> SkinWeights:
    """Bone weights of ``rig``'s mesh, from the cache when it is current."""
    if method not in METHODS:
        raise UserError(f"weights: expected one of {', '.join(METHODS)}, got {method!r}")
    if rig.mesh_path is None:
        raise UserError(f"{rig.path}: field 'mesh': expected a mesh file to skin")
    heads = np.asarray(rig.rest_positions, dtype=np.float64)
    tails = np.asarray(rig.rest_tails, dtype=np.float64)
    constants = (INFLUENCES,)     # the solver's own constants are in its source, hashed by _code_stamp
    artist_stamp = ""
    if method == "artist" and rig.artist_weights is not None:
        artist_stamp = weights_key(Path(rig.artist_weights).read_bytes(), sorted(rig.artist_bones.items()))
    # keyed by the mesh *file*, and the parsed mesh is cached too: a hit never parses the OBJ
    key = weights_key(Path(rig.mesh_path).read_bytes(), rig.mesh_scale, heads, tails, list(rig.joint_names), method,
                      constants, artist_stamp, _code_stamp(method))
    path = cache_path(rig, method)
    if use_cache and not force:
        c = load_weights(path, key)
        if c is not None and {"vertices", "faces", "indices", "weights", "dense"} <= set(c):
            return SkinWeights(c["vertices"], c["faces"], c["indices"], c["weights"], c["dense"], path, True)
    V, F = load_mesh(rig.mesh_path, rig.mesh_scale)
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise UserError(f"{rig.mesh_path}: faces: expected vertex indices in [0, {len(V)})")
    _check_same_frame(rig, V)
    from .bone_heat import bone_heat_weights, top_influences   # not on the cached path
    if method == "heat":
        try:
            dense = bone_heat_weights(V, F, heads, tails, n_bones=rig.n_joints, progress=progress)
        except ValueError as e:
            raise UserError(f"{rig.mesh_path}: {e}") from None
    else:
        dense = _artist_dense(rig, len(V))
    idx, w = top_influences(dense, INFLUENCES)
    written = None
    if use_cache:
        try:
            written = save_weights(path, key, vertices=V, faces=F, indices=idx, weights=w,
                                   dense=dense.astype(np.float32))
        except OSError as e:
            log.warning("could not cache weights at %s: %s", path, e)
    return SkinWeights(V, F, idx, w, dense.astype(np.float32), written, False)
