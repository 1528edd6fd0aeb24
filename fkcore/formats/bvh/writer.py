"""Writing BVH from any skeleton and its frames (``SceneExport``).

Each joint becomes a ROOT or JOINT whose OFFSET is its rest translation;
every frame's local matrix is written as rotation channels (degrees, in an
order per joint, see ``rotation_orders``) and, where the joint moves away
from its offset (always for a root), position channels holding the whole
local translation over an OFFSET of 0 0 0: readers differ on whether
position channels add to the OFFSET (fk, as BVH's description says) or
replace it (bvhio), and agree when it is zero. A joint without children, no channels and a
fixed offset, named ``<parent>_end``, is written as its parent's End Site
(so a BVH read and written keeps its shape); any other joint without
children is a JOINT whose rotation channels stay at zero (its rotation
moves no point), closed by a zero-length End Site, so readers keep its name.

BVH holds no rest rotation and no scale: a source's rest rotations go into
the rotation channels (every frame's positions are kept, the zero pose is
not), and a scaled joint is refused.
"""

from __future__ import annotations

import re

import numpy as np

from ...errors import InputError
from ..base import require_trs
from .reader import MAX_DEPTH

ORDERS = ("ZXY", "XYZ", "XZY", "YXZ", "YZX", "ZYX")
DEFAULT_ORDER = "ZXY"
GIMBAL_DEGREES = 80.0         # a middle angle beyond this (in any frame) picks another order
_AXIS = {"X": 0, "Y": 1, "Z": 2}
_BAD_NAME = re.compile(r"[{}\s]")


def euler(rotations: np.ndarray, order: str) -> np.ndarray:
    """Angles (F, 3), radians, in BVH ``order`` ("ZXY": the first listed
    first) with ``rotations`` (F, 3, 3, column vectors) = R_A(a) R_B(b) R_C(c)."""
    i, j, k = (_AXIS[c] for c in order)
    s = 1.0 if (j - i) % 3 == 1 else -1.0          # an even permutation of x, y, z
    m = rotations
    sin_b = np.clip(s * m[:, i, k], -1.0, 1.0)
    b = np.arcsin(sin_b)
    a = np.arctan2(-s * m[:, j, k], m[:, k, k])
    c = np.arctan2(-s * m[:, i, j], m[:, i, i])
    locked = np.hypot(m[:, i, i], m[:, i, j]) < 1e-9
    if np.any(locked):                               # gimbal lock: c = 0, a takes the whole turn
        a = np.where(locked, np.arctan2(s * m[:, k, j], m[:, j, j]), a)
        c = np.where(locked, 0.0, c)
    return np.stack([a, b, c], axis=1)


def axis_matrix(axis: str, angle: np.ndarray) -> np.ndarray:
    """R_axis(angle) for column vectors, (F, 3, 3)."""
    cos, sin = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(angle) + (3, 3))
    p = _AXIS[axis]
    q, r = (p + 1) % 3, (p + 2) % 3
    out[..., p, p] = 1.0
    out[..., q, q] = cos
    out[..., r, r] = cos
    out[..., q, r] = -sin
    out[..., r, q] = sin
    return out


def _unwrap(angles: np.ndarray) -> np.ndarray:
    """Each angle's track without jumps of a full turn between frames."""
    return np.unwrap(angles, axis=0) if len(angles) > 1 else angles


def rotation_orders(skeleton, rotations: np.ndarray, wanted: str | None) -> list[str]:
    """The BVH rotation order of each joint: ``wanted`` (``--bvh-order``) for
    all; else a joint whose fk channels are three rotations about its own
    axes (a BVH or JSON source, no rest rotation) keeps their order, and a
    joint with full rotations (glTF, USD) takes ZXY unless its middle angle
    comes within 10 degrees of +-90 in some frame: then the order keeping
    it furthest from there."""
    if wanted is not None:
        return [wanted] * skeleton.n_joints
    orders = []
    for j, ch in enumerate(skeleton.channels):
        rotate = "zxy" if ch.rotate == "ypr" else ch.rotate
        plain = np.allclose(skeleton.rest_local[j, :3, :3], np.eye(3), atol=1e-12, rtol=0)
        if plain and isinstance(rotate, str) and len(set(rotate)) == 3 and len(rotate) == 3:
            orders.append(rotate[::-1].upper())
            continue
        middle = np.degrees(np.abs(euler(rotations[:, j], DEFAULT_ORDER)[:, 1])).max(initial=0.0)
        if middle <= GIMBAL_DEGREES:
            orders.append(DEFAULT_ORDER)
            continue
        margins = {order: np.abs(euler(rotations[:, j], order)[:, 1]).max(initial=0.0) for order in ORDERS}
        orders.append(min(ORDERS, key=lambda order: (margins[order] - 1e-9 * (order != DEFAULT_ORDER))))
    return orders


def _number(value: float) -> str:
    text = f"{value:.15g}"
    return "0" if text in ("0", "-0") else text


def write(target: str, export) -> None:
    """The skeleton and every frame of ``export`` as a BVH file at ``target``."""
    import fkcore

    from ...output import all_or_nothing, open_output

    skeleton = export.skeleton
    source = export.source
    names = written_names(skeleton)
    for name in names:
        if not name or _BAD_NAME.search(name.replace(" ", "_")) or name != " ".join(name.split()):
            raise InputError(f"joint {name!r}: BVH cannot hold this name (it has braces, tabs, line breaks or "
                             "spaces at its ends)", source)
    frames = export.local_frames
    if frames is None:
        frames = fkcore.local_transforms(skeleton, export.poses)
    n_frames, n_joints = frames.shape[:2]
    with np.errstate(all="ignore"):
        translations, _, scales = require_trs(frames.reshape(-1, 4, 4), source, "BVH")
    if not np.allclose(scales, 1.0, atol=1e-5, rtol=0):
        raise InputError("a joint transform has scale, which BVH cannot hold", source)
    translations = translations.reshape(n_frames, n_joints, 3)
    rows = frames[:, :, :3, :3] / np.linalg.norm(frames[:, :, :3, :3], axis=3, keepdims=True)
    rotations = np.swapaxes(rows, 2, 3)             # column vectors: R_col = R_row^T
    offsets = skeleton.rest_local[:, 3, :3]
    if not np.all(np.isfinite(offsets)) or not np.all(np.isfinite(translations)):
        raise InputError("a joint transform is not finite", source)
    size = max(1.0, float(np.abs(translations).max(initial=0.0)), float(np.abs(offsets).max(initial=0.0)))
    moving = np.abs(translations - offsets).max(axis=0, initial=0.0).max(axis=1) > 1e-12 * size
    orders = rotation_orders(skeleton, rotations, getattr(export, "rotation_order", None))

    end_site = [_is_end_site(skeleton, names, j, moving) for j in range(n_joints)]
    taken = set(names)
    for j in range(n_joints):
        if not skeleton.children[j] and not end_site[j] and f"{names[j]}_end" in taken:
            raise InputError(f"joint {names[j]!r} has no children: BVH closes it with an End Site, which readers "
                             f"name {names[j]}_end, as another joint is named", source)
    lines = ["HIERARCHY"]
    columns = []                                    # (F,) arrays, in channel order
    # an explicit stack (nesting may be deep): (joint, depth, "open" or "close")
    stack: list = [(r, 0, "open") for r in reversed(skeleton.roots)]
    while stack:
        j, depth, what = stack.pop()
        if depth >= MAX_DEPTH:
            raise InputError(f"joints nest deeper than the {MAX_DEPTH:,} levels fk reads back from BVH", source)
        pad = "\t" * min(depth, 40)                # deeper joints line up at 40 tabs: the file stays linear
        if what == "close":
            lines.append(pad + "}")
            continue
        if end_site[j]:
            lines += [pad + "End Site", pad + "{", pad + "\tOFFSET " + " ".join(map(_number, offsets[j])), pad + "}"]
            continue
        keyword = "ROOT" if skeleton.parents[j] < 0 else "JOINT"
        positions = bool(skeleton.parents[j] < 0 or moving[j])
        offset = np.zeros(3) if positions else offsets[j]
        lines += [f"{pad}{keyword} {names[j]}", pad + "{", pad + "\tOFFSET " + " ".join(map(_number, offset))]
        channels = []
        if positions:
            channels += ["Xposition", "Yposition", "Zposition"]
            columns += [translations[:, j, d] for d in range(3)]
        order = orders[j]
        channels += [f"{axis}rotation" for axis in order]
        if skeleton.children[j]:
            angles = np.degrees(_unwrap(euler(rotations[:, j], order)))
            columns += [angles[:, d] for d in range(3)]
        else:
            columns += [np.zeros(n_frames)] * 3
        lines.append(f"{pad}\tCHANNELS {len(channels)} " + " ".join(channels))
        stack.append((j, depth, "close"))
        kids = skeleton.children[j]
        if not kids:
            lines += [pad + "\tEnd Site", pad + "\t{", pad + "\t\tOFFSET 0 0 0", pad + "\t}"]
        stack += [(k, depth + 1, "open") for k in reversed(kids)]
    table = np.stack(columns, axis=1) if columns else np.zeros((n_frames, 0))
    if not np.all(np.isfinite(table)):
        raise InputError("a joint transform is not finite", source)
    fps = float(export.fps)
    lines += ["MOTION", f"Frames: {n_frames}", f"Frame Time: {_number(1.0 / fps)}"]
    body = "\n".join(lines) + "\n"
    motion = "".join(" ".join(map(_number, row)) + "\n" for row in table.tolist())
    with all_or_nothing():
        with open_output(target) as out:
            out.write((body + motion).encode())


def written_names(skeleton) -> list[str]:
    """Each joint's name in the file: its shortest other name where it has
    one (USD's unique short names for its joint paths), else its name."""
    names = list(skeleton.names)
    for alias, j in skeleton.aliases.items():
        if len(alias) < len(names[j]):
            names[j] = alias
    return names


def _is_end_site(skeleton, names, j, moving) -> bool:
    """A fixed leaf named ``<parent>_end``: what a BVH's End Site reads as."""
    p = int(skeleton.parents[j])
    return (p >= 0 and not skeleton.children[j] and skeleton.channels[j].count == 0 and not moving[j]
            and names[j] == f"{names[p]}_end")
