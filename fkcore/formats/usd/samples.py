"""A SkelAnimation attribute's time samples, read when they are sampled.

Opening a stage reads only the sample times (``GetTimeSamples``); values
are read the first time a track is sampled: every key at once (one Get per
sample, or all of one layer's in one call where that is what the stage
resolves; the Vt arrays converted to one numpy array in one call) when the
times asked need many of them, else only the keys around those times, so
``fk pose --time 5`` of a long animation reads two samples per attribute
and ``fk info`` reads none. Checks (a sample's length, finite numbers) are
made on what is read, with the same messages as when all was read at once.
"""

from __future__ import annotations

import math

import numpy as np

from ...animation import Track
from ...arrays import sorted_unique
from ...errors import InputError

# A Vt quaternion's (i, j, k, real) as fk's (w, x, y, z).
_WXYZ_FROM_VT = [3, 0, 1, 2]

# Attributes of up to this many numbers in all their samples are read when
# the stage is opened (well under a millisecond).
EAGER_VALUES = 65536


class SampleReader:
    """Reads keys of an array attribute, checked: (keys, n, width) float64.

    ``samples`` are the attribute's time samples ([] for a default value
    alone); a rotation's Vt (i, j, k, real) becomes (w, x, y, z).
    ``columns``: the joints (of the n) kept, once all n are checked; None: all."""

    def __init__(self, attr, samples: list, n: int, width: int, what: str, source: str, rotation: bool = False,
                 columns=None):
        from pxr import Usd

        self.attr = attr
        # An AttributeQuery resolves the attribute once, not at every Get.
        self.query = Usd.AttributeQuery(attr)
        self.samples = samples
        self.n, self.width, self.what, self.source = n, width, what, source
        self.rotation = rotation
        self.columns = None if columns is None else np.asarray(columns, dtype=np.int64)

    def __call__(self, keys=None) -> np.ndarray:
        from ... import diagnostics

        with diagnostics.library_output():        # USD's warnings stay off stderr, as when reading
            if not self.samples:
                times, values = [0.0], [self.attr.Get()]
            else:
                times = self.samples if keys is None else [self.samples[k] for k in keys]
                values = _authored_samples(self.attr, self.samples) if keys is None else None
                if values is None:
                    get = self.query.Get
                    values = [get(t) for t in times]
        data = _stacked(values, self.n, self.width)
        if data is None:                    # ragged, missing or not numbers: say which sample
            data = self._checked_one_by_one(times, values)
        if self.columns is not None:
            data = data[:, self.columns]
        # Checked in the stored type: fewer bytes, and float64 holds every
        # finite half or float.
        if not np.all(np.isfinite(data)):
            raise InputError(f"{self.what} hold non-finite numbers", self.source)
        return _component_planes(data, _WXYZ_FROM_VT if self.rotation else range(self.width))

    def _checked_one_by_one(self, times, values) -> np.ndarray:
        from .reader import numeric_array

        arrays = []
        for t, value in zip(times, values):
            arr = (np.zeros((0, self.width)) if value is None else
                   numeric_array(value, (self.width,), f"{self.what} at time {t:g}", self.source, dtype=None))
            if len(arr) != self.n:
                raise InputError(f"{self.what} at time {t:g} hold {len(arr)} values for {self.n} joints", self.source)
            arrays.append(arr)
        return np.stack(arrays) if arrays else np.zeros((0, self.n, self.width))


def _component_planes(data: np.ndarray, order) -> np.ndarray:
    """``data`` (K, n, width) as float64, components in ``order``, each
    component's (n, K) plane contiguous in memory. ``Animation.compose``
    turns a track's values into matrices joint-major, one plane per
    component (``matrix_from_quat_wxyz``'s layout): keys kept so need no
    rearranging at each sampling, and the transposition is made once, in
    the one conversion to float64."""
    keys, n, width = data.shape
    planes = np.empty((width, n, keys)).transpose(2, 1, 0)
    for plane, component in enumerate(order):
        np.copyto(planes[..., plane], data[..., component])
    return planes


def time_samples(attr) -> list:
    """``attr.GetTimeSamples()``: asked of the one layer that holds them as
    the stage has them, where there is one (a third of the time: the
    stage's call maps every time through the composition), else of the stage."""
    spec = _plain_samples_spec(attr)
    if spec is not None:
        samples = spec.layer.ListTimeSamplesForPath(spec.path)
        # (a second look: the stage's first and last samples are the layer's)
        if samples and _bracket(attr, -math.inf) == samples[0] and _bracket(attr, math.inf) == samples[-1]:
            return list(samples)
    return list(attr.GetTimeSamples())


def _bracket(attr, time: float) -> float | None:
    """The lower of the stage's time samples around ``time`` (the first
    for -inf, the last for inf); None without samples."""
    bracket = attr.GetBracketingTimeSamples(time)
    return bracket[0] if bracket else None


def _authored_samples(attr, samples: list) -> list | None:
    """Every time sample's value in one call (``SdfSpec.GetInfo``), where the
    stage's value is plainly the samples one layer holds
    (``_plain_samples_spec``). None otherwise (value clips, splines,
    offsets): then each sample is read with ``Get``, as USD resolves it."""
    spec = _plain_samples_spec(attr)
    if spec is None:
        return None
    by_time = spec.GetInfo("timeSamples")
    # (the dict comes from USD's ordered map, times ascending: its keys in
    # order are the stage's samples, or it is not that layer's)
    if list(by_time) != samples:
        return None
    return list(by_time.values())


def _plain_samples_spec(attr):
    """The spec whose time samples are the attribute's value on the stage as
    they are: resolved from time samples, the strongest spec with a value
    holding them, no time offset to the stage. None otherwise."""
    from pxr import Usd

    info = attr.GetResolveInfo()
    if info.GetSource() != Usd.ResolveInfoSourceTimeSamples or not info.GetNode().mapToRoot.timeOffset.IsIdentity():
        return None
    for spec, offset in attr.GetPropertyStackWithLayerOffsets():
        if spec.HasInfo("timeSamples"):
            return spec if offset.IsIdentity() else None
        if spec.HasInfo("default"):     # a stronger default would win: not what was resolved
            return None
    return None


def _stacked(values: list, n: int, width: int) -> np.ndarray | None:
    """The Vt arrays as one (K, n, width) numeric array, or None when they
    are not all n x width numbers."""
    joined = _joined(values, n, width)
    if joined is not None:
        return joined
    try:
        data = np.array(values)
    except (TypeError, ValueError):
        return None
    if data.dtype.kind not in "fiu" or data.shape != (len(values), n, width):
        return None
    return data


# Buffer formats of the Vt arrays of floats (half, float, double).
_FLOAT_FORMATS = {"e": np.float16, "f": np.float32, "d": np.float64}


def _joined(values: list, n: int, width: int) -> np.ndarray | None:
    """Vt arrays of one type, each n x width floats, as one (K, n, width)
    array from their buffers joined in one copy (np.array over a list of
    Vt arrays asks each for its buffer and shape again: 2-3x slower). None
    when they are not all that (np.array then decides)."""
    if not values or len(set(map(type, values))) != 1:
        return None
    try:
        view = memoryview(values[0])
    except TypeError:
        return None
    if view.format not in _FLOAT_FORMATS or view.shape != (n, width) or not view.c_contiguous:
        return None
    # Same type, so the same format and width; the lengths must all be n.
    if set(map(len, values)) != {n}:
        return None
    data = b"".join(values)
    if len(data) != len(values) * n * width * view.itemsize:
        return None
    return np.frombuffer(data, dtype=_FLOAT_FORMATS[view.format]).reshape(len(values), n, width)


class UsdTrack(Track):
    """A ``Track`` whose keys are read by a ``SampleReader`` when sampled.

    ``sample`` of a few times reads just the keys around them (the values
    between two keys depend on those two only, so this is the same answer);
    once a sampling needs half the keys or more, all are read and kept.
    """

    def __init__(self, joint, path: str, times: np.ndarray, read: SampleReader, interpolation: str,
                 value_dtype=None):
        # Track.__init__ would take the values; they come from ``read``.
        self.joint = joint
        self.path = path
        self.times = np.asarray(times, dtype=np.float64)
        self.interpolation = interpolation
        self.normalize = False          # USD uses its quaternions as authored
        self.value_dtype = value_dtype
        self._read = read
        self._values = None

    @property
    def values(self) -> np.ndarray:
        if self._values is None:
            values = self._read()
            values.flags.writeable = False
            self._values = values
        return self._values

    def read_now_if_small(self) -> None:
        """Read (and check) every key now when they are few: as cheap as
        leaving them, and a broken small stage is refused when it is opened."""
        if len(self.times) * self._read.n * self._read.width <= EAGER_VALUES:
            self.values

    def sample(self, t: np.ndarray) -> np.ndarray:
        n_keys = len(self.times)
        # (a few times need at most two keys each: worth looking for them)
        if self._values is None and n_keys > 2 and 4 * len(t) < n_keys:
            k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, n_keys - 2)
            keys = sorted_unique(np.concatenate([k, k + 1]))
            if 2 * len(keys) < n_keys:
                few = Track(self.joint, self.path, self.times[keys], self._read(keys.tolist()), self.interpolation,
                            normalize=False, value_dtype=self.value_dtype)
                return few.sample(t)
        return super().sample(t)
