"""The skeleton: joints as arrays, parents first, with their channels.

Every reader (JSON, glTF, USD, BVH, URDF) builds one ``Skeleton`` through
``Skeleton.from_joints``, which is where hierarchies are validated: duplicate
names, unknown parents (with a did-you-mean), cycles.

A joint's local matrix is its motion from the angle set, applied in the
joint's own rest-oriented frame, then its rest transform (row vectors):

    L_j = Motion_j(values) @ Rest_j          World_j = L_j @ World_parent(j)

and ``Motion_j = R(rotation values) @ T(translation values)``. Zero values
give ``Motion_j = I``, the rest pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from .errors import InputError

# Value names per channel, usable as CSV column suffixes (``j1.yaw``) beside
# the value index (``j1.0``).
_YPR_NAMES = ("yaw", "pitch", "roll")


@dataclass(frozen=True)
class Channels:
    """What moves a joint: a rotation, a translation, both, or neither.

    ``rotate`` is ``None``, ``"ypr"``, an axis order of one to three letters
    ("x", "zxy", ...: one angle per letter, applied in that order), or a unit
    axis (3-tuple: one angle about it). ``translate`` is ``None``, one to three
    distinct letters (one distance along each), or a unit axis (one distance).
    """

    rotate: str | tuple[float, float, float] | None = None
    translate: str | tuple[float, float, float] | None = None

    @cached_property     # (a frozen dataclass: fixed, and read per joint by every skeleton built)
    def rotation_count(self) -> int:
        if self.rotate is None:
            return 0
        if isinstance(self.rotate, tuple):
            return 1
        return 3 if self.rotate == "ypr" else len(self.rotate)

    @cached_property
    def translation_count(self) -> int:
        if self.translate is None:
            return 0
        return 1 if isinstance(self.translate, tuple) else len(self.translate)

    @cached_property
    def count(self) -> int:
        return self.rotation_count + self.translation_count

    def value_names(self) -> tuple[str, ...]:
        names: list[str] = []
        if self.rotate == "ypr":
            names += _YPR_NAMES
        elif isinstance(self.rotate, tuple):
            names.append("angle")
        elif self.rotate:
            names += ["r" + c for c in self.rotate]
        if isinstance(self.translate, tuple):
            names.append("distance")
        elif self.translate:
            names += ["t" + c for c in self.translate]
        return tuple(names)

    def describe(self) -> str:
        parts = []
        if self.rotate is not None:
            axis = self.rotate if isinstance(self.rotate, str) else _fmt_axis(self.rotate)
            parts.append(f"rotate {axis}")
        if self.translate is not None:
            axis = self.translate if isinstance(self.translate, str) else _fmt_axis(self.translate)
            parts.append(f"translate {axis}")
        return ", ".join(parts) if parts else "fixed"


def _fmt_axis(axis: tuple[float, float, float]) -> str:
    return "[" + ", ".join(f"{v:g}" for v in axis) + "]"


@dataclass(frozen=True)
class JointSpec:
    """One joint as a reader found it, before the skeleton orders them.

    ``rest_local`` is the joint's rest transform relative to its parent
    (4x4, row vectors). ``limits`` holds one (min, max) pair per value in
    internal units (radians for angles, lengths for distances), or None.
    """

    name: str
    parent: str | None
    rest_local: np.ndarray
    channels: Channels = Channels()
    limits: tuple[tuple[float, float], ...] | None = None
    attributes: Mapping[str, object] = field(default_factory=dict)


class Skeleton:
    """Joints in topological order (parents first), as arrays.

    Attributes
    ----------
    names : tuple of str, length J
    parents : ndarray of int, shape (J,); -1 marks a root
    rest_local : ndarray, shape (J, 4, 4); each joint's rest transform
        relative to its parent
    channels : tuple of Channels, length J
    value_start : ndarray of int, shape (J,); where each joint's values begin
        in a pose vector of ``n_values`` values (rotation values first)
    limits : ndarray, shape (n_values, 2); -inf/inf where unlimited
    value_is_angle : ndarray of bool, shape (n_values,)
    attributes : dict of per-joint columns a format adds (e.g. glTF ``node``)

    Joints, rest transforms and channels do not change once built:
    ``fkcore.kinematics`` keeps what it derives from them (its walk plan)
    for as long as the skeleton lives.
    """

    def __init__(self, names, parents, rest_local, channels, limits=None, attributes=None):
        self.names: tuple[str, ...] = tuple(names)
        self.parents = np.asarray(parents, dtype=np.int64)
        self.rest_local = np.ascontiguousarray(rest_local, dtype=np.float64)
        self.channels: tuple[Channels, ...] = tuple(channels)
        counts = np.array([c.count for c in self.channels], dtype=np.int64)
        self.value_start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64) if len(counts) else np.zeros(0, np.int64)
        self.n_values = int(counts.sum())
        self.limits = (np.asarray(limits, dtype=np.float64) if limits is not None
                       else np.tile([-np.inf, np.inf], (self.n_values, 1)))
        # A joint's rotation values come first among its values.
        rotations = np.array([c.rotation_count for c in self.channels], dtype=np.int64)
        joint_of_value = np.repeat(np.arange(len(counts)), counts)
        self.value_is_angle = np.arange(self.n_values) - self.value_start[joint_of_value] < rotations[joint_of_value]
        self.attributes: dict[str, tuple] = dict(attributes or {})
        self.index = {name: i for i, name in enumerate(self.names)}
        # Other names a joint answers to (USD: unique short names), and
        # names several joints would answer to (USD: a short name or joint
        # path that two skeletons share): those are refused as ambiguous.
        self.aliases: dict[str, int] = {}
        self.ambiguous: dict[str, tuple[int, ...]] = {}
        # Values that follow others (URDF mimic joints): (value, source
        # value, multiplier, offset), sources before what follows them;
        # ``derive`` sets them, whatever an angle set gave.
        self.mimics: tuple[tuple[int, int, float, float], ...] = ()
        self.children: tuple[tuple[int, ...], ...] = _children(self.parents)
        self.roots = tuple(int(j) for j in np.flatnonzero(self.parents < 0))
        # True where the rest transform is a pure translation (the common
        # case): the core then needs only TranslateLocal for it.
        self.rest_is_translation = np.all(
            np.abs(self.rest_local[:, :3, :3] - np.eye(3)) == 0, axis=(1, 2)
        ) & np.all(self.rest_local[:, :3, 3] == 0, axis=1) & (self.rest_local[:, 3, 3] == 1)

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def derive(self, values: np.ndarray) -> np.ndarray:
        """``values`` (F, n_values) with every mimic value set from its
        source, ``source * multiplier + offset`` (itself when there are none)."""
        if not self.mimics:
            return values
        values = np.array(values, dtype=np.float64)
        # an overflow (a multiplier of 1e308) is left to forward's check of
        # the positions, which names the joint: no numpy warning before it
        with np.errstate(over="ignore", invalid="ignore"):
            for target, source, multiplier, offset in self.mimics:
                values[:, target] = values[:, source] * multiplier + offset
        return values

    def depth_first(self) -> tuple[tuple[int, int], ...]:
        """The walk of the matrix stack: (joint, pops after it) in preorder.

        After visiting joint j the walk pops once for j itself and once for
        every ancestor whose last child's subtree ends at j.
        """
        order: list[tuple[int, int]] = []
        pending = [(r, 1) for r in reversed(self.roots)]
        while pending:
            j, pops = pending.pop()
            kids = self.children[j]
            if not kids:
                order.append((j, pops))
                continue
            order.append((j, 0))
            # The last child closes this joint's subtree too.
            pending.append((kids[-1], pops + 1))
            pending.extend((k, 1) for k in reversed(kids[:-1]))
        return tuple(order)

    def end_effectors(self) -> tuple[int, ...]:
        return tuple(j for j in range(self.n_joints) if not self.children[j])

    def value_labels(self) -> tuple[str, ...]:
        """``joint.i`` for every value, in pose-vector order."""
        labels: list[str] = []
        for name, ch in zip(self.names, self.channels):
            labels += [f"{name}.{i}" for i in range(ch.count)]
        return tuple(labels)

    def lookup(self, name: str) -> int | None:
        """Index of a joint by name or alias; None if there is none."""
        j = self.index.get(name)
        return self.aliases.get(name) if j is None else j

    def resolve(self, name: str, source: str | None = None) -> int:
        """Index of a joint by name or alias, or an error with a did-you-mean."""
        j = self.lookup(name)
        if j is None:
            raise InputError(self.not_found(name), source)
        return j

    def not_found(self, name: str) -> str:
        """Why ``name`` names no joint: ambiguous (the joints it could be),
        or unknown (with a did-you-mean)."""
        if name in self.ambiguous:
            joints = [self.names[k] for k in self.ambiguous[name]]
            shown = ", ".join(map(repr, joints[:3])) + (f" and {len(joints) - 3} more" if len(joints) > 3 else "")
            return f"joint name {name!r} is ambiguous: {len(joints)} joints answer to it ({shown}); give the full name"
        return f"unknown joint {name!r}{did_you_mean(name, list(self.names) + list(self.aliases))}"

    def resolve_list(self, names, option: str | None = None) -> list[int]:
        """Indices of the joints a comma-separated list names (``"a, b"``, or
        a list of names), in its order, for an option such as ``--joints``:
        every name resolved as ``resolve`` does; a list naming no joint
        (``","``) or one joint twice (by name or alias) is an InputError
        naming ``option``."""
        items = names.split(",") if isinstance(names, str) else list(names)
        items = [str(item).strip() for item in items]
        items = [item for item in items if item]
        if not items:
            raise InputError(f"names no joint (give a comma-separated list of joint names, got {names!r})", option)
        found: dict[int, str] = {}
        for item in items:
            j = self.resolve(item, option)
            if j in found:
                same = f"{item!r}" if found[j] == item else f"{found[j]!r} and {item!r}"
                raise InputError(f"joint {self.names[j]!r} is named twice ({same}); name each joint once", option)
            found[j] = item
        return list(found)

    @classmethod
    def from_joints(cls, joints: Sequence[JointSpec], source: str | None = None) -> "Skeleton":
        """Validate and order joints: parents first, otherwise as given."""
        if not joints:
            raise InputError("the hierarchy has no joints", source)
        by_name: dict[str, int] = {}
        for i, joint in enumerate(joints):
            if joint.name in by_name:
                raise InputError(f"joint {joint.name!r}: duplicate name (joints {by_name[joint.name]} and {i})", source)
            by_name[joint.name] = i
        names = list(by_name)
        for joint in joints:
            if joint.parent is not None and joint.parent not in by_name:
                raise InputError(
                    f"joint {joint.name!r}: unknown parent {joint.parent!r}{did_you_mean(joint.parent, names)}", source)
            if joint.parent == joint.name:
                raise InputError(f"joint {joint.name!r}: is its own parent", source)
        order = _parents_first(joints, by_name, source)
        new_index = {joints[i].name: k for k, i in enumerate(order)}
        ordered = [joints[i] for i in order]
        parents = [new_index[j.parent] if j.parent is not None else -1 for j in ordered]
        rest = np.stack([np.asarray(j.rest_local, dtype=np.float64) for j in ordered])
        if not np.all(np.isfinite(rest)):
            bad = next(j.name for j in ordered if not np.all(np.isfinite(j.rest_local)))
            raise InputError(f"joint {bad!r}: rest transform is not finite", source)
        limits = []
        for j in ordered:
            if j.limits is None:
                limits += [(-np.inf, np.inf)] * j.channels.count
            else:
                limits += list(j.limits)
        attr_keys = sorted({k for j in ordered for k in j.attributes})
        attributes = {k: tuple(j.attributes.get(k) for j in ordered) for k in attr_keys}
        return cls([j.name for j in ordered], parents, rest, [j.channels for j in ordered],
                   np.array(limits, dtype=np.float64).reshape(-1, 2), attributes)


def _children(parents: np.ndarray) -> tuple[tuple[int, ...], ...]:
    kids: list[list[int]] = [[] for _ in range(len(parents))]
    for j, p in enumerate(parents.tolist()):
        if p >= 0:
            kids[p].append(j)
    return tuple(tuple(k) for k in kids)


def _parents_first(joints: Sequence[JointSpec], by_name: dict[str, int], source) -> list[int]:
    """Stable topological order: file order wherever it already has parents first."""
    n = len(joints)
    if all(by_name[joint.parent] < i for i, joint in enumerate(joints) if joint.parent is not None):
        return list(range(n))          # parents first already (every reader's usual case)
    kids: list[list[int]] = [[] for _ in range(n)]
    pending = [0] * n
    for i, joint in enumerate(joints):
        if joint.parent is not None:
            kids[by_name[joint.parent]].append(i)
            pending[i] = 1
    import heapq

    ready = [i for i in range(n) if pending[i] == 0]
    heapq.heapify(ready)
    order: list[int] = []
    while ready:
        i = heapq.heappop(ready)
        order.append(i)
        for k in kids[i]:
            pending[k] = 0
            heapq.heappush(ready, k)
    if len(order) < n:
        cycle = _find_cycle(joints, by_name, set(order))
        raise InputError("joints form a cycle: " + " -> ".join(cycle), source)
    return order


def _find_cycle(joints, by_name, placed: set[int]) -> list[str]:
    start = next(i for i in range(len(joints)) if i not in placed)
    seen: dict[int, int] = {}          # joint -> its place on the walk (a dict: long cycles stay linear)
    i = start
    while i not in seen:
        seen[i] = len(seen)
        i = by_name[joints[i].parent]
    walk = list(seen)
    loop = walk[seen[i]:] + [i]
    if len(loop) > 12:                 # name a long cycle by its ends
        loop = loop[:5] + [f"... ({len(loop) - 10:,} more)"] + loop[-5:]
        return [joints[k].name if isinstance(k, int) else k for k in loop]
    return [joints[k].name for k in loop]


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and its noun for a message: '1 scene', '2 scenes', '1 mesh', '3
    meshes' (``plural`` where adding s is wrong; nouns ending in s, sh, ch or
    x take es)."""
    if n == 1:
        return f"{n:,} {noun}"
    return f"{n:,} {plural or noun + ('es' if noun.endswith(('s', 'sh', 'ch', 'x')) else 's')}"


def did_you_mean(word: str, choices) -> str:
    import difflib  # only on the way to an error message: not at start-up

    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""
