"""fkcore: forward kinematics on a batched matrix stack.

The public API (used by scripts outside the project; keep these names)::

    scene = fkcore.load("samples/arm4/arm4.json")          # Scene
    poses = fkcore.read_angles("samples/arm4/arm4.angles.csv", scene.skeleton)
    world = fkcore.forward(scene.skeleton, poses)           # (F, J, 4, 4)
    positions = world[..., 3, :3]                           # (F, J, 3)

    fkcore.forward(scene.skeleton, {"link0": 30})           # one pose, degrees: (1, J, 4, 4)
    fkcore.forward(scene.skeleton, [{"link0": 0}, {"link0": 90}])   # frames: (2, J, 4, 4)

``forward`` and ``local_transforms`` take a ``Poses``, a mapping of joint ->
value(s) read as an angle-set JSON pose (degrees; checked as a file is), a
list of such mappings, a numpy array (F, n_values) or (n_values,) in radians,
or None (the rest pose); anything else is a TypeError.

Conventions (row vectors, rotation sign, yaw-pitch-roll, quaternion order,
units) are stated once, in ``fkcore.transforms`` and the README.

Names are imported on first use (PEP 562), so ``import fkcore`` and
``fkcore.errors`` cost nothing until numpy is needed: ``fk --version`` and
error paths start fast.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    "FkError": "fkcore.errors",
    "InputError": "fkcore.errors",
    "StackUnderflowError": "fkcore.errors",
    "load": "fkcore.formats",
    "forward": "fkcore.kinematics",
    "local_transforms": "fkcore.kinematics",
    "Poses": "fkcore.poses",
    "read_angles": "fkcore.poses",
    "Scene": "fkcore.scene",
    "Channels": "fkcore.skeleton",
    "JointSpec": "fkcore.skeleton",
    "Skeleton": "fkcore.skeleton",
    "MatrixStack": "fkcore.stack",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'fkcore' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
