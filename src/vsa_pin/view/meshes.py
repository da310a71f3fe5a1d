"""Light meshes for the views: what the browser is sent, not what the physics uses.

meshcat embeds a mesh file as it is on disk, once per object that shows it. A replay of an
arm with four views of it (the arm and three ghosts) and large COLLADA files ran to hundreds
of MB. Two rules keep views light, and leave the look of ordinary arms unchanged:

* the solid arm keeps its mesh files, but a file larger than :data:`MAX_FILE_BYTES` is sent
  as its triangles instead (COLLADA text is about ten times its triangles), decimated to at
  most :data:`MAX_FACES` faces, in the mesh's main colour;
* a ghost is a translucent envelope: each of its meshes is sent as its convex hull.

Pure Python (trimesh and fast-simplification); it runs once per viewer, not per frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

__all__ = ["MAX_FACES", "MAX_FILE_BYTES", "ghost_geometry", "light_geometry"]

MAX_FILE_BYTES = 2_500_000
"""A mesh file larger than this [bytes] is sent as triangles."""

MAX_FACES = 50_000
"""Most faces of a mesh sent as triangles (more are decimated, quadric error metric)."""


def _load(obj: Any) -> Any:
    """The geometry object's mesh file as one trimesh mesh (scaled), or None if it has none."""
    path = obj.meshPath
    if not path or not Path(path).is_file():
        return None
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception:  # a format trimesh cannot read: keep the file
        return None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        return None
    mesh.apply_scale(np.asarray(obj.meshScale, dtype=float))
    return mesh


def _bvh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    """A coal mesh of the triangles, which the meshcat loader sends as vertex and face arrays."""
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(faces), len(vertices))
    bvh.addVertices(np.ascontiguousarray(vertices, dtype=float))
    bvh.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def _replace(obj: Any, vertices: np.ndarray, faces: np.ndarray, color: Any = None) -> Any:
    """A copy of the geometry object drawn from these triangles (no file, unit scale)."""
    new = obj.copy()
    new.geometry = _bvh(vertices, faces)
    new.meshPath = ""
    new.meshScale = np.ones(3)
    if color is not None:
        new.meshColor = np.asarray(color, dtype=float)
    return new


def _model_of(objects: list[Any]) -> pin.GeometryModel:
    """A geometry model holding these objects."""
    out = pin.GeometryModel()
    for obj in objects:
        out.addGeometryObject(obj)
    return out


def light_geometry(geom: pin.GeometryModel, max_file_bytes: int = MAX_FILE_BYTES, max_faces: int = MAX_FACES) -> pin.GeometryModel:
    """``geom`` with its mesh files over ``max_file_bytes`` replaced by (decimated) triangles."""
    objects = []
    for obj in geom.geometryObjects:
        path = obj.meshPath
        mesh = _load(obj) if path and Path(path).is_file() and Path(path).stat().st_size > max_file_bytes else None
        if mesh is None:
            objects.append(obj.copy())
            continue
        vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        if len(faces) > max_faces:
            import fast_simplification

            vertices, faces = fast_simplification.simplify(
                vertices.astype(np.float32), faces.astype(np.int64), target_reduction=1.0 - max_faces / len(faces)
            )
        color = None
        if not obj.overrideMaterial:
            try:
                color = np.asarray(mesh.visual.main_color, dtype=float) / 255.0
            except Exception:  # no colour in the file: the URDF's
                color = None
        objects.append(_replace(obj, vertices, faces, color))
    return _model_of(objects)


def ghost_geometry(geom: pin.GeometryModel) -> pin.GeometryModel:
    """``geom`` with every mesh replaced by its convex hull (primitives are kept)."""
    objects = []
    for obj in geom.geometryObjects:
        mesh = _load(obj)
        if mesh is None:
            objects.append(obj.copy())
            continue
        hull = mesh.convex_hull
        objects.append(_replace(obj, np.asarray(hull.vertices), np.asarray(hull.faces)))
    return _model_of(objects)
