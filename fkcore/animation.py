"""Keyframed animation of joints' translation, rotation and scale.

A reader turns a file's animation into ``Track``s (one animated property of
one joint); ``Animation.local_matrices`` samples them at many times at once,
vectorised over time, and composes each animated joint's local matrix from
its sampled and rest components:

    Local_j(t) = S(t) @ R(t) @ T(t)      (row vectors; glTF's T * R * S)

Interpolation follows glTF 2.0 Appendix C: STEP holds the previous key,
LINEAR interpolates (rotations: normalised keys, slerp on the shortest path),
CUBICSPLINE is the cubic Hermite spline with tangents scaled by the key
interval (rotations normalised afterwards). Times before the first key or
after the last clamp; a time equal to a key gives the stored value.
Quaternions are (w, x, y, z) here.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import transforms
from .errors import InputError

INTERPOLATIONS = ("STEP", "LINEAR", "CUBICSPLINE")
# Local matrices composed per chunk of frames (8 MB): bounded memory; large,
# since numpy's per-call cost outweighs the cache gain of smaller ones.
CHUNK_MATRICES = 65536


class Track:
    """One animated property of one joint.

    times : ndarray, shape (K,), strictly increasing seconds
    values : ndarray, shape (K, n); for CUBICSPLINE (K, 3, n) holding
        (in-tangent, value, out-tangent) per key
    """

    label = "a CUBICSPLINE rotation"     # subclasses that build their own values keep this

    def __init__(self, joint: int, path: str, times: np.ndarray, values: np.ndarray, interpolation: str,
                 normalize: bool = True, value_dtype=None, label: str | None = None):
        self.joint = joint
        # how an error names the track (the reader knows its file's words)
        self.label = label or f"the {interpolation} {path} of joint {joint}"
        self.path = path
        self.times = np.asarray(times, dtype=np.float64)
        # Read-only: ``sample`` may hand out views of the keys.
        self.values = np.array(values, dtype=np.float64)
        self.values.flags.writeable = False
        self.interpolation = interpolation
        # glTF rotations are unit quaternions by definition and normalised;
        # USD uses its quaternions as authored (normalize=False).
        self.normalize = normalize
        # USD interpolates in the attribute's own type (half3 scales, quatf
        # rotations): sampled values are rounded to it, as USD rounds them.
        self.value_dtype = value_dtype

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Values at times ``t`` (shape (F,)): shape (F,) + one key's shape,
        i.e. (F, n), or (F, J, n) for a track of several joints at once."""
        times, n_keys = self.times, len(self.times)
        cubic = self.interpolation == "CUBICSPLINE"
        points = self.values[:, 1] if cubic else self.values
        if n_keys == 1:
            return np.repeat(points[:1], len(t), axis=0)
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, n_keys - 2)
        t0, t1 = times[k], times[k + 1]
        span = (t1 - t0).reshape((-1,) + (1,) * (points.ndim - 1))
        s = np.clip((t - t0).reshape(span.shape) / span, 0.0, 1.0)
        at = s.reshape(-1)
        if self.interpolation == "STEP" or np.all((at == 0.0) | (at == 1.0)):
            # Held values, or every time on a key: the stored values, exactly;
            # a run of consecutive keys (baked animation sampled at its own
            # time codes) is a read-only view of them, not a copy.
            key = np.where(at >= 1.0, k + 1, k)
            if key[-1] - key[0] == len(key) - 1 and np.all(np.diff(key) == 1):
                out = points[key[0]:key[-1] + 1]
            else:
                out = points[key]
            if self.path == "rotation" and self.normalize:
                out = _unit(out)
            return out
        v0, v1 = points[k], points[k + 1]
        if cubic:
            s2, s3 = s * s, s * s * s
            b0 = self.values[k, 2] * span                   # out-tangent of key k
            a1 = self.values[k + 1, 0] * span               # in-tangent of key k + 1
            out = ((2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * b0
                   + (-2 * s3 + 3 * s2) * v1 + (s3 - s2) * a1)
            out = np.where(s <= 0.0, v0, np.where(s >= 1.0, v1, out))
            if self.path == "rotation" and self.normalize:
                _refuse_zero_rotations(out, t, self.label)
        elif self.path == "rotation":
            unit = _unit if self.normalize else (lambda q: q)
            out = slerp(unit(v0), unit(v1), s[..., 0])
            out = np.where(s <= 0.0, unit(v0), np.where(s >= 1.0, unit(v1), out))
        elif self.value_dtype is not None:
            # USD's GfLerp in the value's own type: (1 - s) a + s b with the
            # weights in float, each product and the sum rounded to the type
            # (matches USD bit for bit on half3; half scales round visibly).
            dt, f32 = self.value_dtype, np.float32
            p0 = (1.0 - s).astype(f32) * v0.astype(dt).astype(f32)
            p1 = s.astype(f32) * v1.astype(dt).astype(f32)
            out = (p0.astype(dt).astype(f32) + p1.astype(dt).astype(f32)).astype(dt)
            out = np.where(s >= 1.0, v1, out.astype(np.float64))
        else:
            out = v0 + (v1 - v0) * s
            out = np.where(s >= 1.0, v1, out)
        if self.path == "rotation" and self.normalize:
            out = _unit(out)
        if self.value_dtype is not None:
            out = out.astype(self.value_dtype).astype(np.float64)
        return out


class Animation:
    """Named tracks over a skeleton, with the rest components they replace.

    rest_trs : (translation (J, 3), rotation wxyz (J, 4), scale (J, 3)) of
        every joint at rest, used for the components a joint does not animate.
    """

    def __init__(self, name: str, tracks: list[Track], rest_trs):
        self.name = name
        self.tracks = tracks
        self.rest_trs = rest_trs
        # USD folds the skeleton prim's world transform into its roots:
        # roots_to_world(times) -> (F, 4, 4) multiplies every root's local
        # matrix on the right, animated or not.
        self.roots: list[int] = []
        self.roots_to_world = None
        self.rest_local: np.ndarray | None = None     # (J, 4, 4), for unanimated roots
        self.normalize = all(tr.normalize for tr in tracks)
        keys = [tr.times for tr in tracks]
        self.start = float(min(k[0] for k in keys)) if keys else 0.0
        self.end = float(max(k[-1] for k in keys)) if keys else 0.0

    @property
    def duration(self) -> float:
        return self.end - self.start

    def joints(self) -> list[int]:
        return sorted({j for tr in self.tracks for j in np.atleast_1d(tr.joint).tolist()})

    def local_matrices(self, times) -> LocalMatrices:
        """{joint: local matrices (F, 4, 4)} of every animated joint at ``times``
        (and of every root, when roots carry a world transform), composed on
        demand; see ``LocalMatrices``."""
        return LocalMatrices(self, times)

    def composed_joints(self) -> list[int]:
        """The joints ``compose`` gives matrices for, in its column order:
        the animated ones, then unanimated roots that carry a world transform."""
        animated = self.joints()
        if self.roots_to_world is None:
            return animated
        return animated + sorted(set(self.roots) - set(animated))

    def scratch_size(self, n_frames: int) -> int:
        """Floats of scratch ``compose`` uses for ``n_frames`` times."""
        return (16 * len(self.composed_joints()) + 15 * len(self.joints())) * n_frames

    def compose(self, t: np.ndarray, scratch: np.ndarray | None = None) -> np.ndarray:
        """Local matrices at times ``t`` (shape (m,)), joint-major: shape
        (len(composed_joints()), m, 4, 4), each joint's frames contiguous.

        ``scratch`` (``scratch_size(m)`` floats) holds the result and the
        temporaries; the result is a view of it, valid until it is reused.
        A track may animate one joint (``joint`` an int, values per key of
        shape (n,)) or several at once (``joint`` an index array, values per
        key (J, n)); all animated joints are composed in one vectorised call.
        """
        n = len(t)
        joints = self.joints()
        composed = self.composed_joints()
        if scratch is None:
            scratch = np.empty(self.scratch_size(n))
        out = scratch[:16 * len(composed) * n].reshape(len(composed), n, 4, 4)
        column = {j: c for c, j in enumerate(joints)}
        idx = np.array(joints, dtype=np.int64)
        parts: dict[str, np.ndarray] = {}
        for track in self.tracks:
            cols = [column[j] for j in np.atleast_1d(track.joint).tolist()]
            values = track.sample(t).reshape(n, len(cols), -1)
            if track.path not in parts and cols == list(range(len(joints))):
                parts[track.path] = values          # one track covers every joint: no rest fill needed
                continue
            if track.path not in parts:
                if len(set(cols)) == len(joints):       # every joint, in another order: no rest to fill in
                    parts[track.path] = np.empty((n, len(joints), values.shape[-1]))
                else:
                    parts[track.path] = np.repeat(self._rest(track.path)[idx][None], n, axis=0)
            parts[track.path][:, cols] = values
        for path in _COMPONENTS:
            if path not in parts:
                rest = self._rest(path)
                parts[path] = np.broadcast_to(rest[idx][None], (n, len(joints), rest.shape[1]))
        # Sampled values are frame-major (m, Ja, n); the matrices come out
        # joint-major because fkcore.kinematics multiplies one joint's frames
        # at a time.
        by_joint = {path: v.transpose(1, 0, 2) for path, v in parts.items()}
        transforms.compose_trs(by_joint["translation"], by_joint["rotation"], by_joint["scale"],
                               normalize=self.normalize, out=out[:len(joints)], work=scratch[out.size:])
        if self.roots_to_world is not None:
            to_world = self.roots_to_world(t)
            for c, j in enumerate(composed):
                if j in self.roots:
                    local = out[c] if c < len(joints) else self.rest_local[j]
                    out[c] = local @ to_world
        return out

    def _rest(self, path: str) -> np.ndarray:
        """Every joint's rest value of one component (``rest_trs``'s entry)."""
        return self.rest_trs[_COMPONENTS.index(path)]


_COMPONENTS = ("translation", "rotation", "scale")        # rest_trs's order


class LocalMatrices(Mapping):
    """An animation's local matrices at many times: {joint: (F, 4, 4)}.

    Indexing composes every frame once (kept). ``chunks()`` instead composes
    a run of frames at a time into one reused scratch buffer, so that
    fkcore.kinematics can sample, compose and pose a long animation chunk by
    chunk in bounded memory; matrices are joint-major, so each joint's
    frames are contiguous for its batched matmul.
    """

    def __init__(self, animation: Animation, times):
        self.animation = animation
        self.times = np.asarray(times, dtype=np.float64).reshape(-1)
        self.joints = animation.composed_joints()
        self.column = {j: c for c, j in enumerate(self.joints)}
        self._all: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return len(self.times)

    def chunks(self):
        """(start, stop, matrices (len(joints), stop - start, 4, 4)) over all
        frames; each chunk's matrices are valid until the next is made."""
        n = self.n_frames
        if self._all is not None:
            yield 0, n, self._all
            return
        step = self.chunk_frames()
        scratch = np.empty(self.animation.scratch_size(min(step, n)))
        for start in range(0, n, step):
            stop = min(n, start + step)
            yield start, stop, self.animation.compose(self.times[start:stop], scratch)

    def chunk_frames(self) -> int:
        return max(1, CHUNK_MATRICES // max(1, len(self.joints)))

    def joint_major(self) -> np.ndarray:
        """(len(joints), F, 4, 4): every frame's matrices, composed once (kept)."""
        return self._composed()

    def _composed(self) -> np.ndarray:
        if self._all is None:
            full = np.empty((len(self.joints), self.n_frames, 4, 4))
            for start, stop, mats in self.chunks():
                full[:, start:stop] = mats
            self._all = full
        return self._all

    def __getitem__(self, joint: int) -> np.ndarray:
        return self._composed()[self.column[joint]]

    def __iter__(self):
        return iter(self.joints)

    def __len__(self) -> int:
        return len(self.joints)


def slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical interpolation of unit quaternions (..., 4) on the shortest path."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)
    dot = np.abs(dot)
    close = dot > 1.0 - 1e-12
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.where(close, 1.0, np.sin(theta))
    w0 = np.where(close, 1.0 - s, np.sin((1.0 - s) * theta) / sin_theta)
    w1 = np.where(close, s, np.sin(s * theta) / sin_theta)
    return w0[..., None] * q0 + w1[..., None] * q1


def _refuse_zero_rotations(q: np.ndarray, t: np.ndarray, label: str) -> None:
    """A cubic spline between unit keys may pass through the zero
    quaternion (keys q and -q, zero tangents), which no rotation normalises
    to: refused naming the time, not left to fail as an internal error."""
    zero = ~np.all(np.any(q != 0, axis=-1).reshape(len(t), -1), axis=1)
    if np.any(zero):
        raise InputError(f"{label} passes through zero length at time {float(t[np.argmax(zero)]):g}, "
                         "which no rotation normalises to")


def _unit(q: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    return q / np.where(norm > 0, norm, 1.0)
