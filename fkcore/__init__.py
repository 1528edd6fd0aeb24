"""fkcore: forward kinematics on a batched matrix stack.

The public API (used by scripts outside the project; keep these names)::

    scene = fkcore.load("samples/arm4/arm4.json")          # Scene
    poses = fkcore.read_angles("samples/arm4/arm4.angles.csv", scene.skeleton)
    world = fkcore.forward(scene.skeleton, poses)           # (F, J, 4, 4)
    positions = world[..., 3, :3]                           # (F, J, 3)

Conventions (row vectors, rotation sign, yaw-pitch-roll, quaternion order,
units) are stated once, in ``fkcore.transforms`` and the README.
"""

from .errors import FkError, InputError, StackUnderflowError
from .formats import load
from .kinematics import forward, local_transforms
from .poses import Poses, read_angles
from .scene import Scene
from .skeleton import Channels, JointSpec, Skeleton
from .stack import MatrixStack

__version__ = "0.1.0"

__all__ = [
    "Channels", "FkError", "InputError", "JointSpec", "MatrixStack", "Poses", "Scene",
    "Skeleton", "StackUnderflowError", "forward", "load", "local_transforms", "read_angles",
    "__version__",
]
