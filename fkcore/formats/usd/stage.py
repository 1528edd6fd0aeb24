"""New USD stages, written whole or not at all, and the names in them."""

from __future__ import annotations

import contextlib
import errno
import re
import shutil
import tempfile
from pathlib import Path


@contextlib.contextmanager
def new_stage(path: str, suffix: str | None = None):
    """A new stage to fill, saved to ``path`` (.usda, .usdc, or .usdz,
    packaged; ``suffix`` says which for a path without one, such as ``-``)
    whole or not at all: built in a scratch folder, then written as
    ``fkcore.output`` writes every file."""
    from pxr import Sdf, Usd, UsdUtils

    from ...output import output_path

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


def prim_name(text: str, fallback: str = "_") -> str:
    """``text`` as a USD prim name or path element: characters USD does not
    allow become ``_``, a leading digit gets a ``_`` before it."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", text) or fallback
    return "_" + name if name[0].isdigit() else name


def unique_prim_name(text: str, taken: set, fallback: str = "_") -> str:
    """``prim_name(text)``, with ``_`` appended until it is not in ``taken``
    (names that sanitise alike, or a sibling fk itself defines); added to it."""
    name = prim_name(text, fallback)
    while name in taken:
        name += "_"
    taken.add(name)
    return name


def set_units(stage, up_axis: str, meters_per_unit: float) -> None:
    from pxr import UsdGeom

    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up_axis == "z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
