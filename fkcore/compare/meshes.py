"""Meshes compared vertex by vertex, after their vertex and face counts:
reading a mesh file's vertices (USD with pxr, the rest with trimesh, both
imported when first used). A mesh whose faces use a vertex it does not have
is bad input.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .. import diagnostics, limits
from ..errors import InputError
from ..files import read_input, read_named_file
from .comparison import Comparison, beyond_tolerance


def read_mesh(path) -> tuple[np.ndarray, int]:
    """(vertices (V, 3) in file order, face count) of a mesh file; several
    meshes in one file follow one another."""
    source = str(path)
    if not Path(source).is_file():
        raise InputError("no such file" if not Path(source).exists() else "is not a file", source)
    suffix = Path(source).suffix.lower()
    if suffix.startswith(".usd"):
        return _read_usd_mesh(source)
    return _read_trimesh(source, suffix)


def _read_usd_mesh(source: str) -> tuple[np.ndarray, int]:
    from pxr import UsdGeom

    from ..formats.usd import numeric_array, open_stage

    with diagnostics.library_output():
        stage = open_stage(source, source)
        meshes = [UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
        if not meshes:
            raise InputError("has no Mesh prims", source)
        points, faces, total = [], 0, 0
        for mesh in meshes:
            what = f"mesh {mesh.GetPath()}: points"
            value = mesh.GetPointsAttr().Get()
            if value is None:
                raise InputError(f"{what} are missing", source)
            total += len(value)
            limits.check("elements", total, "vertices", source)
            points.append(numeric_array(value, (3,), what, source))
            indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
            _check_face_indices(indices, len(value), f"mesh {mesh.GetPath()}: faceVertexIndices", source)
            faces += len(mesh.GetFaceVertexCountsAttr().Get() or [])
    return np.concatenate(points), faces


def _read_trimesh(source: str, suffix: str) -> tuple[np.ndarray, int]:
    import trimesh

    data = read_input(source, what="a mesh")
    resolver = _confined_resolver(Path(source).resolve().parent, source)
    try:
        with diagnostics.library_output():
            loaded = trimesh.load(io.BytesIO(data), file_type=suffix.lstrip("."), process=False, resolver=resolver)
    except InputError:
        raise
    except Exception as err:  # trimesh raises many kinds  # noqa: BLE001
        raise InputError(f"cannot read the mesh: {type(err).__name__}: {' '.join(str(err).split())[:200]}",
                         source) from None
    geoms = list(loaded.geometry.values()) if hasattr(loaded, "geometry") else [loaded]
    if not all(hasattr(g, "vertices") and hasattr(g, "faces") for g in geoms):
        raise InputError("holds geometry that is not a triangle mesh", source)
    limits.check("elements", sum(len(g.vertices) for g in geoms), "vertices", source)
    for k, g in enumerate(geoms):
        _check_face_indices(np.asarray(g.faces, dtype=np.int64), len(g.vertices),
                            f"mesh {k + 1}: faces" if len(geoms) > 1 else "faces", source)
    vertices = [np.asarray(g.vertices, dtype=np.float64).reshape(-1, 3) for g in geoms]
    if not vertices:
        raise InputError("has no meshes", source)
    return np.concatenate(vertices), sum(len(g.faces) for g in geoms)


def _check_face_indices(indices: np.ndarray, n_vertices: int, what: str, source: str) -> None:
    """Refuse faces that use a vertex the mesh does not have (a PLY face
    ``3 0 1 99999`` of a 3-vertex mesh): the mesh is broken, and comparing
    its vertices alone would call it equal."""
    if not indices.size:
        return
    bad = (indices < 0) | (indices >= n_vertices)
    if bad.any():
        at = np.unravel_index(int(np.argmax(bad)), indices.shape)
        place = f"face {at[0]}" if indices.ndim == 2 else f"index {at[0]}"
        raise InputError(f"{what}: {place} uses vertex {int(indices[at])}, but the mesh has "
                         f"{n_vertices:,} vertices (0 to {n_vertices - 1:,})", source)


def _confined_resolver(folder: Path, source: str):
    """A trimesh resolver that reads only files inside ``folder`` (a glTF's
    buffers, an OBJ's materials): ``..``, absolute paths and symlinks out are
    refused, as fk's own glTF reader refuses them."""
    from trimesh.resolvers import Resolver

    class Confined(Resolver):
        def __init__(self):
            pass

        def get(self, name):
            target = (folder / str(name).strip()).resolve()
            if folder not in target.parents:
                raise InputError(f"refers to {name!r}, outside its folder", source)
            try:
                return read_named_file(target, what="a file the mesh refers to")      # (a FIFO would wait)
            except InputError as err:
                raise InputError(f"refers to {name!r}: {err.message}", source) from None

        def write(self, name, data):
            raise InputError("trimesh tried to write beside the mesh", source)

        def namespaced(self, namespace):
            return self

        def keys(self):
            return []

    return Confined()


def compare_meshes(a, b, atol, rtol, worst=5) -> Comparison:
    va, fa = read_mesh(a)
    vb, fb = read_mesh(b)
    if va.shape != vb.shape or fa != fb:
        return Comparison(False, f"meshes differ in size: {len(va)} vertices, {fa} faces against "
                                 f"{len(vb)} vertices, {fb} faces")
    with np.errstate(invalid="ignore", over="ignore"):
        distance = np.linalg.norm(va - vb, axis=1)
        scale = np.linalg.norm(vb, axis=1)
    same = np.all(va == vb, axis=1)       # identical vertices (infinite ones too) are equal
    finite = np.all(np.isfinite(va), axis=1) & np.all(np.isfinite(vb), axis=1)
    bad, distance = beyond_tolerance(np.where(same, 0.0, distance), np.zeros_like(distance), scale, atol, rtol,
                                      finite=finite | same)
    n_bad = int(bad.sum())
    order = np.argsort(-distance, kind="stable")[:worst]
    worst_rows = [{"vertex": int(i), "distance": float(distance[i])} for i in order]
    biggest = float(distance.max()) if len(distance) else 0.0
    if n_bad:
        return Comparison(False, f"meshes differ: {n_bad} of {len(va)} vertices move more than the tolerance "
                                 f"(worst: vertex {int(order[0])}, {biggest:.3g})", worst_rows)
    return Comparison(True, f"meshes equal: {len(va)} vertices, {fa} faces, largest distance {biggest:.3g}",
                      worst_rows)
