"""Forward kinematics: one depth-first walk of the tree on the matrix stack.

For joint j with parent p (row vectors, see ``fkcore.skeleton``):

    World_j = Motion_j(values) @ Rest_j @ World_p

The walk is the tutorial's GetLinkTipPosition made general: push before a
joint, compose its rest transform and motion with the ``*_local`` operations
(TranslateLocal, RotateYawPitchRollLocal, ...), read the top as the joint's
world matrices, recurse into its children, pop after its subtree. The stack is
batched, so each operation runs over all frames at once.

Three ways to drive the same walk:

* few frames (``fkcore.few_frames``): per-call overhead, not arithmetic, is
  the cost here, so a fixed number of numpy calls does it whatever the
  number of joints: the local matrices of all joints in one batched product
  (monomials of cosines, sines and translation values times constants), then
  the same product as the walk's, composed by pointer jumping.
* many frames: frames are cut into chunks that stay in cache, and the walk
  applies each joint's operations in place on element-major arrays that live
  in the result array itself; chunks run on fk's threads (``fkcore.threads``:
  numpy releases the GIL inside its loops), which is how both cores get used. A rotation about
  an arbitrary axis is turned onto Z and back with constant products
  (``_Turn``), so it costs what a principal one does.
* an animation with no angles on top (every value zero): each joint's local
  matrix is its animated one, so the walk is one batched matmul per joint;
  the animation is sampled and composed a chunk of frames at a time
  (``fkcore.animation.LocalMatrices``) and walked chunk by chunk. A few
  frames of one (``fk pose STAGE --time T``) skip the few-frames program,
  whose motion would be the identity: the animated matrices are composed
  by its pointer jumping.

``walk_plan(skeleton)`` is the many-frames walk spelled out: per joint, the
stack operations of its motion (``PrincipalRotation``, ``AxisRotation``,
``Translation``), which ``fkcore.explain`` prints. What the walk derives from
a skeleton is built on first use and kept while the skeleton lives.
"""

from __future__ import annotations

import weakref
from typing import NamedTuple

import numpy as np

from . import transforms
from .animation import LocalMatrices
from .errors import InputError
from .few_frames import FewFramesProgram, compose_by_jumps, jumps
from .poses import Poses, as_poses
from .skeleton import Skeleton
from .stack import SMALL_BATCH, MatrixStack
from .threads import run_blocks

# Frames per chunk of the batched walk (default of forward's chunk_frames):
# large enough that numpy's per-call overhead is small, small enough that a
# chunk's working set stays in cache.
CHUNK_FRAMES = 16384


class PrincipalRotation(NamedTuple):
    """``RotateAxisLocal`` about X, Y or Z: ``top = R @ top``."""

    axis_index: int          # 0 X, 1 Y, 2 Z
    value: int               # the angle's index in the pose vector


class AxisRotation(NamedTuple):
    """``RotateAxisLocal`` about a unit axis: ``top = R(axis, angle) @ top``."""

    axis: tuple[float, float, float]
    value: int               # the angle's index in the pose vector


class Translation(NamedTuple):
    """``TranslateLocal`` by a translation channel: the sum over ``terms`` of
    ``direction * values[value]``."""

    terms: tuple[tuple[np.ndarray, int], ...]     # (direction, shape (3,); value index)


MotionOp = PrincipalRotation | AxisRotation | Translation


class JointStep(NamedTuple):
    """One joint of the walk: push, compose its rest transform, then apply
    ``ops`` in order; the top is the joint's world matrix; pop ``pops`` times.
    """

    joint: int
    pops: int                # 0 if it has children; else 1, and 1 per ancestor whose subtree it ends
    angles: slice | None     # its values whose cosines and sines the principal rotations take
    ops: tuple[MotionOp, ...]


class _Derived:
    """What the walk derives from one skeleton (``_derived``): the walk and
    its leaves at once, the rest on first use."""

    __slots__ = ("walk", "leaves", "few_frames", "jumps", "plan", "turns")

    def __init__(self, skeleton: Skeleton):
        self.walk = skeleton.depth_first()
        self.leaves = np.array(skeleton.end_effectors(), dtype=np.intp)
        self.few_frames: FewFramesProgram | None = None
        self.jumps: list | None = None          # pointer jumping's steps, without the program
        self.plan: tuple[JointStep, ...] | None = None
        self.turns: dict[int, _Turn] = {}       # built with the plan


# Keyed by the skeleton itself (identity): an entry goes with its skeleton.
# A skeleton's joints, rest transforms and channels do not change once built,
# so what is derived from them never goes stale.
_DERIVED: "weakref.WeakKeyDictionary[Skeleton, _Derived]" = weakref.WeakKeyDictionary()


def _derived(skeleton: Skeleton) -> _Derived:
    derived = _DERIVED.get(skeleton)
    if derived is None:
        derived = _DERIVED[skeleton] = _Derived(skeleton)
    return derived


def local_transforms(skeleton: Skeleton, poses=None, *, first_frame: int = 0) -> np.ndarray:
    """Each joint's local matrix ``Motion_j @ Rest_j``, shape (F, J, 4, 4).

    ``poses`` takes the same forms as in ``forward``: a ``Poses``, a mapping
    ``{"link0": 30}`` (one pose, degrees), a list of mappings (frames), a
    numpy array (F, n_values) or (n_values,) in radians, or None (rest).
    ``first_frame`` as in ``forward``.
    """
    poses = as_poses(poses, skeleton, what="local_transforms(poses)")
    values = _values(skeleton, poses)
    derived = _derived(skeleton)
    base = _base(poses, values)
    program = _few_frames(skeleton, derived)
    n_frames = values.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        if n_frames <= LOCAL_BLOCK_FRAMES:
            local = program.local(values, base)
        else:       # the program's monomials take up to 54 numbers a joint-frame: a block at a time
            local = np.empty((n_frames, skeleton.n_joints, 4, 4))
            for start in range(0, n_frames, LOCAL_BLOCK_FRAMES):
                stop = min(n_frames, start + LOCAL_BLOCK_FRAMES)
                local[start:stop] = program.local(values[start:stop], {j: base[j][start:stop] for j in base})
        return _finite(skeleton, derived, local, "local", first_frame)


# Frames whose local matrices are built at once (their monomials in cache).
LOCAL_BLOCK_FRAMES = 256


def _finite(skeleton: Skeleton, derived: _Derived, matrices: np.ndarray, space: str,
            first_frame: int = 0) -> np.ndarray:
    """``matrices``, once they are known to be finite.

    Finite offsets, scales and values can still overflow once composed
    (1e200 times 1e200); what would come out is inf or nan, which no table,
    mesh or plot can use. World matrices need only their end effectors'
    translations summed: a child's translation row is its local row times
    its parent's matrix, whose last column is (0, 0, 0, 1), so an inf or
    nan anywhere in a parent's matrix makes the child's translation inf or
    nan (times 0 too), down to the leaves; summing only theirs keeps the
    check cheap. Only a sum that is not finite gets the element-wise look,
    which names the first joint (or finds that the sum alone overflowed).
    Called under ``np.errstate(over="ignore", invalid="ignore")``."""
    positions = matrices[..., 3, :3]
    if space == "world" and matrices.shape[0] > SMALL_BATCH:
        checked = positions[:, derived.leaves]
    else:
        checked = positions                 # few frames: all at once is fewer calls
    if np.isfinite(np.sum(checked)):
        return matrices
    bad = ~np.isfinite(positions).all(axis=-1)                          # (F, J)
    if bad.any():
        frame, joint = np.argwhere(bad)[0]
        raise InputError(f"joint {skeleton.names[joint]!r}: its {space} position is not finite in frame {first_frame + frame} "
                         "(the offsets, scales or values overflow)")
    return matrices


def _few_frames(skeleton: Skeleton, derived: _Derived) -> FewFramesProgram:
    if derived.few_frames is None:
        derived.few_frames = FewFramesProgram(skeleton)
    return derived.few_frames


def forward(skeleton: Skeleton, poses=None, *, threads: int | None = None,
            chunk_frames: int | None = None, first_frame: int = 0) -> np.ndarray:
    """World matrices of every joint in every frame.

    ::

        world = fkcore.forward(skeleton, {"link0": 30, "link1": -45})   # (1, J, 4, 4)
        world = fkcore.forward(skeleton, [{"link0": 0}, {"link0": 90}])  # (2, J, 4, 4)

    Parameters
    ----------
    skeleton : Skeleton
    poses : optional; one of
        * ``Poses`` (``fkcore.read_angles``): values of shape
          (F, skeleton.n_values), radians for angles, with its animation's
          local matrices if it has them.
        * a mapping, one pose (F = 1), read as an angle-set JSON pose is:
          joint name -> a number or a list of numbers in the joint's value
          order (``skeleton.channels[j].value_names()``); angles in degrees
          (``"units": "rad"`` in the mapping says radians), translations in
          the hierarchy's length unit; joints not named stay at rest.
          ``{"frames": [...], "units": ..., "times": ...}`` is F frames.
          Names, units, value counts, finiteness and the joints' limits are
          checked as for a file (``InputError``).
        * a list (or tuple) of such mappings: F frames, one pose each.
        * a numpy array of shape (F, skeleton.n_values) or
          (skeleton.n_values,) (F = 1): values in pose-vector order
          (``skeleton.value_labels()``), radians for angles, lengths for
          translations; only the shape is checked (``ValueError``).
        * None: the rest pose (F = 1).
        Any other type is a ``TypeError`` naming these.
    threads : int, optional
        Worker threads for many frames with angles; default: all cores. (An
        animation with no angles on top is posed on one thread: faster here.)
    chunk_frames : int, optional
        At most this many frames per chunk (the threads' unit of work,
        ``chunk_bounds``) for more than ``fkcore.stack.SMALL_BATCH`` frames
        with angles; default ``CHUNK_FRAMES``. The result does not depend
        on it.
    first_frame : int, optional
        The number of the first of these frames in error messages (poses
        that are a block of a longer run).

    Returns
    -------
    world : ndarray, shape (F, J, 4, 4)
        Row-vector matrices; a joint's position is ``world[f, j, 3, :3]``.
        For many frames this is a strided view of frame-minor storage; use
        ``np.ascontiguousarray`` where C order matters.

    Raises
    ------
    TypeError
        ``poses`` is none of the forms above.
    ValueError
        An array (or ``Poses``) of the wrong shape; ``chunk_frames`` below 1.
    InputError
        A mapping that is not a valid pose (unknown joint, wrong number of
        values, a value outside its limits); or where a joint's position
        comes out inf or nan: finite offsets, scales or values that overflow
        once composed.
    """
    if chunk_frames is not None and int(chunk_frames) < 1:
        raise ValueError(f"chunk_frames must be at least 1, got {chunk_frames}")
    poses = as_poses(poses, skeleton, what="forward(poses)")
    values = _values(skeleton, poses)
    base = _base(poses, values)
    derived = _derived(skeleton)
    # (numpy's warnings on overflow would reach stderr: _finite says it once)
    with np.errstate(over="ignore", invalid="ignore"):
        if values.shape[0] <= SMALL_BATCH:
            world = _forward_few(skeleton, derived, values, base)
        elif base and not np.any(values):
            world = _forward_animated(skeleton, derived, values.shape[0], base)
        else:
            world = _forward_chunked(skeleton, derived, values, base, threads, int(chunk_frames or CHUNK_FRAMES))
        return _finite(skeleton, derived, world, "world", first_frame)


def _forward_animated(skeleton: Skeleton, derived: _Derived, n_frames: int, base) -> np.ndarray:
    """An animation with no angles on top: each joint's local matrix is its
    animated (or rest) matrix, so the walk is one batched matmul per joint.

    An animation's ``LocalMatrices`` are composed and walked a chunk of
    frames at a time, into one reused scratch buffer; the result is
    joint-major, so each joint's matmul reads and writes contiguous frames.
    One thread: numpy holds the GIL between these short calls, so threads
    do not pay here.
    """
    world = np.empty((skeleton.n_joints, n_frames, 4, 4))
    if isinstance(base, LocalMatrices):
        for start, stop, local in base.chunks():
            _walk_animated(skeleton, derived.walk, local, base.column, world, start, stop)
    else:
        column = {j: c for c, j in enumerate(base)}
        _walk_animated(skeleton, derived.walk, [base[j] for j in base], column, world, 0, n_frames)
    return world.transpose(1, 0, 2, 3)


def _walk_animated(skeleton: Skeleton, walk, local, column: dict, world: np.ndarray, start: int, stop: int) -> None:
    """The walk over frames [start, stop): ``local[column[j]]`` is joint j's
    local matrices there (rest for joints not in ``column``)."""
    stack = MatrixStack(stop - start)
    rest = skeleton.rest_local
    for j, pops in walk:
        stack.push()
        c = column.get(j)
        matrix = local[c] if c is not None else np.broadcast_to(rest[j], (stop - start, 4, 4))
        stack.multiply_local_into(matrix, world[j, start:stop])
        for _ in range(pops):
            stack.pop()


def _forward_few(skeleton: Skeleton, derived: _Derived, values: np.ndarray, base: dict) -> np.ndarray:
    if base and not np.any(values):
        # An animation with no angles on top (``fk pose STAGE --time T``):
        # the program's motion would be the identity, so the local matrices
        # are the animated ones and the rest, as ``_forward_animated`` takes
        # them; building the program would cost more than the pose.
        if derived.jumps is None:
            derived.jumps = jumps(skeleton.parents)
        return compose_by_jumps(derived.jumps, _animated_local(skeleton, values.shape[0], base))
    program = _few_frames(skeleton, derived)
    return program.compose(program.local(values, base))


def _animated_local(skeleton: Skeleton, n_frames: int, base) -> np.ndarray:
    """(F, J, 4, 4): each joint's animated local matrices, its rest
    transform where it has none."""
    local = np.empty((n_frames, skeleton.n_joints, 4, 4))
    local[:] = skeleton.rest_local
    if isinstance(base, LocalMatrices):
        local[:, base.joints] = base.joint_major().transpose(1, 0, 2, 3)
    else:
        for j, matrices in base.items():
            local[:, j] = matrices
    return local


def _forward_chunked(skeleton: Skeleton, derived: _Derived, values: np.ndarray, base: dict, threads: int | None,
                     chunk_frames: int) -> np.ndarray:
    n_frames = values.shape[0]
    storage = np.empty((skeleton.n_joints, 4, 4, n_frames))
    by_joint = storage.transpose(0, 3, 1, 2)                          # (J, F, 4, 4) view
    plan = _plan(skeleton, derived)
    turns = derived.turns
    if base:
        # An animated pose with no angles on a joint needs no motion ops there.
        moving = np.any(values != 0.0, axis=0)
        plan = [step if np.any(moving[_value_slice(skeleton, step.joint)])
                else JointStep(step.joint, step.pops, step.angles, ()) for step in plan]
    bounds = chunk_bounds(n_frames, chunk_frames)

    # (on fk's threads, with forward's numpy error handling)
    run_blocks(lambda bound: _walk_chunk(skeleton, plan, turns, values, base, by_joint, *bound), bounds, threads)
    return storage.transpose(3, 0, 1, 2)


def chunk_bounds(n_frames: int, chunk_frames: int) -> list[tuple[int, int]]:
    """[start, stop) of the walk's chunks: as few as hold at most
    ``chunk_frames`` each, equal in size (20,000 frames in 16,384 and 3,616
    kept one of two threads idle most of the walk; four chunks of 5,000 were
    slower than two of 10,000: the threads gain less than smaller chunks
    cost). The same on every machine."""
    count = max(-(-n_frames // chunk_frames), 1)
    size = -(-n_frames // count)
    return [(start, min(start + size, n_frames)) for start in range(0, n_frames, size)]


def _walk_chunk(skeleton, plan, turns, values, base, by_joint, start, stop):
    n = stop - start
    moves = values[start:stop].T                                       # (V, n) view
    stack = MatrixStack(n)
    rest = skeleton.rest_local
    work = None
    # Scratch for each joint's cosines and sines (``transforms.sincos``):
    # its principal rotations' rows, then a turned rotation's own.
    rows = max([0] + [a.stop - a.start for _, _, a, _ in plan if a is not None])
    trig = np.empty(3 * (rows + 1) * n)
    turned_trig = trig[3 * rows * n:]
    for j, pops, angles, ops in plan:
        stack.push()
        out = by_joint[j, start:stop]
        # A rotation about an arbitrary axis is turned onto Z and back
        # (``_Turn``): the rotation itself is then a principal one, in a
        # scratch entry between the two constant products.
        turn = turns.get(j) if ops else None
        if turn is not None and work is None:
            work = np.empty((4, 4, n)).transpose(2, 0, 1)
        if j in base:
            # An animated local matrix: one batched matmul, straight into place.
            stack.multiply_local_into(base[j][start:stop], out)
            if turn is not None:
                stack.multiply_local_constant_into(turn.onto_z, work)
        elif turn is not None:
            stack.multiply_local_constant_into(turn.rest_onto_z, work)
        elif skeleton.rest_is_translation[j]:
            stack.translate_local_into(rest[j, 3, :3], out)
        else:
            # The rest transform: one constant product into place.
            stack.multiply_local_constant_into(rest[j], out)
        if angles is not None and ops:
            # This joint's cosines and sines, computed here while in cache: a
            # principal rotation's are row ``value - angles.start``.
            cos, sin = transforms.sincos(moves[angles], work=trig)
            first = angles.start
        for op in ops:
            kind = type(op)
            if kind is PrincipalRotation:
                row = op.value - first
                stack.rotate_principal(op.axis_index, cos[row], sin[row], local=True)
            elif kind is AxisRotation:
                if turn is None:             # a principal axis, or its negation, given as a vector
                    stack.rotate_axis_local(op.axis, moves[op.value])
                else:
                    stack.rotate_principal(2, *transforms.sincos(moves[op.value], work=turned_trig), local=True)
            else:
                offset = np.zeros((3, n))
                for direction, v in (op.terms if turn is None else turn.terms):
                    offset += np.multiply.outer(direction, moves[v])
                stack.translate_local(*offset)
        if turn is not None:
            stack.multiply_local_constant_into(turn.back, out)
        else:
            stack.keep_top_in(out)      # an operation may have replaced the top's array
        for _ in range(pops):
            stack.pop()


class _Turn(NamedTuple):
    """A joint's rotation about a unit axis u that is not a principal one,
    as the many-frames walk runs it: ``R_u(t) = Q^T R_z(t) Q`` with Q a
    constant rotation taking u to Z (rows e1, e2, u, right-handed), so the
    rotation is the two-row principal one between constant products.
    Its motion ``R_u T`` then is ``Q^T R_z T' Q`` with T' translating
    along the directions turned by Q as well.
    """

    rest_onto_z: np.ndarray     # Q @ Rest_j
    onto_z: np.ndarray          # Q (after an animated local matrix)
    back: np.ndarray            # Q^T
    terms: tuple                # the joint's translation terms, directions times Q^T


def _turns(skeleton: Skeleton, plan) -> dict[int, _Turn]:
    turns = {}
    for step in plan:
        for op in step.ops:
            if type(op) is AxisRotation and not _is_principal(op.axis):
                q = _onto_z(np.array(op.axis, dtype=np.float64))
                terms = next((t.terms for t in step.ops if type(t) is Translation), ())
                turned = tuple((_read_only(direction @ q[:3, :3].T), v) for direction, v in terms)
                turns[step.joint] = _Turn(_read_only(q @ skeleton.rest_local[step.joint]), _read_only(q),
                                          _read_only(np.ascontiguousarray(q.T)), turned)
    return turns


def _is_principal(axis) -> bool:
    return sorted(abs(float(v)) for v in axis) == [0.0, 0.0, 1.0]


def _onto_z(u: np.ndarray) -> np.ndarray:
    """(4, 4): a rotation with rows e1, e2, u (right-handed), so that
    ``u @ Q^T`` is Z."""
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]      # the axis least along u
    e1 = helper - (helper @ u) * u
    e1 /= np.linalg.norm(e1)
    q = np.eye(4)
    q[:3, :3] = np.stack([e1, np.cross(u, e1), u])
    return q


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False        # shared by every call
    return array


def walk_plan(skeleton: Skeleton) -> tuple[JointStep, ...]:
    """The walk over many frames, one ``JointStep`` per joint in walk order.

    A step's operations follow its rest transform. Left-multiplication builds
    the product from the right, so they run in reverse order of the motion's
    factors: first the translation (the rightmost factor of R @ T), then the
    rotations, last letter first (yaw-pitch-roll: yaw, pitch, roll). Every
    ``value`` is an index into the pose vector. Built once per skeleton.
    """
    return _plan(skeleton, _derived(skeleton))


def _plan(skeleton: Skeleton, derived: _Derived) -> tuple[JointStep, ...]:
    if derived.plan is None:
        plan = tuple(_joint_step(skeleton, j, pops) for j, pops in derived.walk)
        derived.turns = _turns(skeleton, plan)
        derived.plan = plan
    return derived.plan


def _joint_step(skeleton: Skeleton, j: int, pops: int) -> JointStep:
    ch = skeleton.channels[j]
    start = int(skeleton.value_start[j])
    ops: list[MotionOp] = []
    if ch.translate is not None:
        first = start + ch.rotation_count
        if isinstance(ch.translate, tuple):
            terms = [(np.array(ch.translate), first)]
        else:
            terms = [(np.eye(3)[transforms.AXIS_INDEX[c]], first + i) for i, c in enumerate(ch.translate)]
        for direction, _ in terms:
            direction.flags.writeable = False        # the plan is shared by every call
        ops.append(Translation(tuple(terms)))
    spec = ch.rotate
    angles = None
    if spec == "ypr":
        # R_z(roll) R_x(pitch) R_y(yaw): yaw goes on first.
        angles = slice(start, start + 3)
        ops += [PrincipalRotation(1, start), PrincipalRotation(0, start + 1), PrincipalRotation(2, start + 2)]
    elif isinstance(spec, tuple):
        ops.append(AxisRotation(spec, start))
    elif spec:
        angles = slice(start, start + len(spec))
        ops += [PrincipalRotation(transforms.AXIS_INDEX[spec[i]], start + i) for i in reversed(range(len(spec)))]
    return JointStep(j, int(pops), angles, tuple(ops))


def _value_slice(skeleton: Skeleton, j: int) -> slice:
    start = int(skeleton.value_start[j])
    return slice(start, start + skeleton.channels[j].count)


def _base(poses: Poses | None, values: np.ndarray):
    base = (poses.base_local if poses is not None else None) or {}
    if isinstance(base, LocalMatrices):
        if base.n_frames != values.shape[0]:
            raise ValueError(f"the animation is sampled at {base.n_frames} times; the poses have {values.shape[0]} frames")
        return base
    for j, mats in base.items():
        if np.shape(mats) != (values.shape[0], 4, 4):
            raise ValueError(f"base_local[{j}] has shape {np.shape(mats)}; expected ({values.shape[0]}, 4, 4)")
    return base


def _values(skeleton: Skeleton, poses: Poses | None) -> np.ndarray:
    if poses is None:
        return skeleton.derive(np.zeros((1, skeleton.n_values)))
    values = np.asarray(poses.values, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != skeleton.n_values:
        raise ValueError(f"poses have shape {values.shape}; the skeleton takes (frames, {skeleton.n_values})")
    if values.shape[0] == 0:
        raise ValueError("poses hold no frames")
    return skeleton.derive(values)
