"""Writing posed meshes as a USD stage (.usda, .usdc, .usdz).

One Mesh prim per input mesh under the same prim path (parents become
Xforms), points in world space, identity transforms, the polygons as they
were, normals where known, and the input's upAxis and metersPerUnit. The
first root prim is the stage's defaultPrim.
"""

from __future__ import annotations

import contextlib
import errno
import shutil
import tempfile
from pathlib import Path

import numpy as np


@contextlib.contextmanager
def new_stage(path: str, suffix: str | None = None):
    """A new stage to fill, saved to ``path`` (.usda, .usdc, or .usdz,
    packaged; ``suffix`` says which for a path without one, such as ``-``)
    whole or not at all: built in a scratch folder, then written as
    ``fkcore.output`` writes every file."""
    from pxr import Sdf, Usd, UsdUtils

    from ..output import output_path

    suffix = (suffix or Path(path).suffix).lower()
    with output_path(path) as out, tempfile.TemporaryDirectory(prefix="fk-usd-") as scratch:
        layer_path = Path(scratch) / ("stage" + (".usdc" if suffix == ".usdz" else suffix))
        stage = Usd.Stage.CreateNew(str(layer_path))
        yield stage
        _save(stage)
        built = layer_path
        if suffix == ".usdz":
            built = Path(scratch) / "stage.usdz"
            if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_path)), str(built)):
                raise OSError(errno.EIO, f"could not package {path}")
        shutil.copyfile(built, out)


def _save(stage) -> None:
    """Save the root layer; any failure (a full disk) is an OSError saying
    USD's own first reason."""
    import re

    from pxr import Tf

    try:
        saved = stage.GetRootLayer().Save()
    except Tf.ErrorException as err:
        reasons = re.findall(r": '([^']*)'", str(err))
        raise OSError(errno.EIO, reasons[0] if reasons else "USD could not save the stage") from None
    if not saved:
        raise OSError(errno.EIO, "USD could not save the stage")


def write_usd(path: str, parts, *, up_axis: str = "y", meters_per_unit: float = 0.01,
              suffix: str | None = None) -> None:
    """Write ``parts`` (PosedPart with extras ``path``, ``face_counts``,
    ``face_indices``) to ``path``; the format follows the extension."""
    from pxr import Gf, Sdf, UsdGeom, Vt

    with new_stage(path, suffix) as stage:
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up_axis == "z" else UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
        for part in parts:
            prim_path = Sdf.Path(part.path)
            for ancestor in reversed(prim_path.GetParentPath().GetPrefixes()):
                if not stage.GetPrimAtPath(ancestor):
                    UsdGeom.Xform.Define(stage, ancestor)
            mesh = UsdGeom.Mesh.Define(stage, prim_path)
            points = np.asarray(part.positions, dtype=np.float32)
            mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
            mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(part.face_counts, dtype=np.int32)))
            mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(part.face_indices, dtype=np.int32)))
            lo, hi = points.min(axis=0), points.max(axis=0)
            mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
            if part.normals is not None:
                mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(part.normals, dtype=np.float32)))
                mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying if part.normals_per_corner
                                             else UsdGeom.Tokens.vertex)
            mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        roots = [p for p in stage.GetPseudoRoot().GetChildren()]
        if roots:
            stage.SetDefaultPrim(roots[0])
