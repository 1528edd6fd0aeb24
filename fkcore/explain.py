"""``fk pose --explain``: the matrix-stack operations that place one joint.

For one joint and frame, the walk from its root: each joint on the path
pushes, composes its rest transform (TranslateLocal of its offset, or its
rest matrix) and its motion (the *_local rotations and translations with
their values), and the top is that joint's world matrix. The tutorial's
formula p_i = 0 T_i R(theta_{i-1}) ... T_root becomes concrete.
"""

from __future__ import annotations

import math

import numpy as np

from . import transforms
from .kinematics import AxisRotation, PrincipalRotation, walk_plan


def explain(skeleton, values: np.ndarray, joint: int, base: dict | None = None) -> str:
    """A readable account (text) of how ``joint`` is placed for one frame.

    ``values`` is that frame's pose vector, shape (skeleton.n_values,);
    ``base`` maps joints to that frame's animated local matrix, (4, 4) each.
    The operations are the walk's (``fkcore.kinematics.walk_plan``).
    """
    values = skeleton.derive(np.asarray(values, dtype=np.float64)[np.newaxis])[0]     # mimic joints follow
    path = []
    j = joint
    while j >= 0:
        path.append(j)
        j = int(skeleton.parents[j])
    path.reverse()
    ops_of = {step.joint: step.ops for step in walk_plan(skeleton)}
    top = np.eye(4)
    lines = ["LoadIdentity()                                   top = I"]
    factors = []
    for j in path:
        name = skeleton.names[j]
        lines.append(f"Push()                                           -- joint {name!r}")
        if base and j in base:
            m = base[j]
            lines.append(f"MultiplyLocal(animated local matrix of {name!r})")
            factors.append(f"A_{name}")
        elif skeleton.rest_is_translation[j]:
            t = skeleton.rest_local[j, 3, :3]
            m = transforms.translation(t)
            lines.append(f"TranslateLocal({_v(t)})")
            factors.append(f"T({_v(t)})")
        else:
            m = skeleton.rest_local[j]
            lines.append(f"MultiplyLocal(rest matrix of {name!r})")
            factors.append(f"Rest_{name}")
        top = m @ top
        for op in ops_of[j]:
            if isinstance(op, PrincipalRotation):
                angle = values[op.value]
                r = transforms.principal_rotation(op.axis_index, angle)
                axis = "XYZ"[op.axis_index]
                lines.append(f"RotateAxisLocal({axis}, {math.degrees(angle):.6g} deg)")
                factors.append(f"R_{axis.lower()}({math.degrees(angle):.6g})")
                top = r @ top
            elif isinstance(op, AxisRotation):
                angle = values[op.value]
                r = transforms.rotation_axis(op.axis, angle)
                lines.append(f"RotateAxisLocal({_v(op.axis)}, {math.degrees(angle):.6g} deg)")
                factors.append(f"R({_v(op.axis)}, {math.degrees(angle):.6g})")
                top = r @ top
            else:                        # a Translation: a translation channel
                offset = sum((direction * values[v] for direction, v in op.terms), np.zeros(3))
                lines.append(f"TranslateLocal({_v(offset)})                (translation channel)")
                factors.append(f"T({_v(offset)})")
                top = transforms.translation(offset) @ top
        lines.append(f"  top = world matrix of {name!r}:")
        lines += ["    " + "  ".join(f"{v:12.6g}" for v in row) for row in top]
    position = top[3, :3]
    # Operations multiply on the left, so the product reads in reverse order.
    formula = "p = (0, 0, 0, 1) " + " ".join(reversed(factors))
    lines.append("")
    lines.append(f"{formula}")
    lines.append(f"  = ({_v(position)})   position of {skeleton.names[joint]!r}")
    lines.append(f"Pop() x {len(path)}")
    return "\n".join(lines) + "\n"


def _v(vec) -> str:
    return ", ".join(f"{float(x) + 0.0:.6g}" for x in np.asarray(vec).ravel())
