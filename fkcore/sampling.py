"""Choosing an animation and the times to sample it at."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .poses import Poses
from .skeleton import did_you_mean

DEFAULT_FPS = 30.0
# A guard against absurd requests (--fps 1e9 on a long animation).
MAX_FRAMES = 10_000_000


def pick_animation(scene, wanted):
    """The animation named (or numbered) ``wanted``; the first when None."""
    animations = scene.animations
    if not animations:
        raise InputError("has no animation to sample (drop --animation, --time and --fps)", scene.source)
    if wanted is None:
        return animations[0]
    names = [a.name for a in animations]
    if wanted in names:
        return animations[names.index(wanted)]
    if str(wanted).isdigit() and int(wanted) < len(animations):
        return animations[int(wanted)]
    raise InputError(f"no animation {wanted!r}{did_you_mean(wanted, names)} "
                     f"(it has: {', '.join(names)})", scene.source)


def sample_times(animation, times, fps) -> np.ndarray:
    if times:
        t = np.array(times, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise InputError("times must be finite", "--time")
        return t
    fps = DEFAULT_FPS if fps is None else fps
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"must be a positive number, got {fps:g}", "--fps")
    count = int(math.floor(animation.duration * fps + 1e-9)) + 1
    if count > MAX_FRAMES:
        raise InputError(f"{count} frames is more than fk samples at once ({MAX_FRAMES})", "--fps")
    t = animation.start + np.arange(count) / fps
    if t[-1] < animation.end - 1e-9:
        t = np.append(t, animation.end)      # the end is always included
    return t


def animation_poses(scene, wanted, times, fps) -> Poses | None:
    """Poses of the animation at the requested times; None when none is asked for."""
    if wanted is None and not times and fps is None:
        if scene.default_times is None or not scene.animations:
            return None
        times = list(scene.default_times)
    animation = pick_animation(scene, wanted)
    t = sample_times(animation, times, fps)
    base = animation.local_matrices(t)
    return Poses(np.zeros((len(t), scene.skeleton.n_values)), t, base)
