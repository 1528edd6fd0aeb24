"""Choosing an animation and the times to sample it at."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError
from .limits import LIMITS, OPTIONS
from .poses import Poses
from .skeleton import did_you_mean

DEFAULT_FPS = 30.0


def check_frame_count(count: float, request: str, source: str) -> int:
    """``count`` frames (it may be a float, even inf), or the InputError that
    names the request ("'0:1e7' asks for", "5e+06 fps over 2 s is"), fk's
    frame limit and the option that raises it; checked before anything is
    allocated."""
    if not math.isfinite(count) or count > LIMITS.frames:
        # (a count of 300 digits, 1e307 s at 1 fps, is shown as a power of ten)
        shown = ("unboundedly many" if not math.isfinite(count) else
                 f"{count:,.0f}" if count < 1e15 else f"{count:.3g}")
        raise InputError(f"{request} more than fk samples at once: {shown} frames, over fk's limit "
                         f"of {LIMITS.frames:,} ({OPTIONS['frames']} raises it)", source)
    return int(count)


def pick_animation(scene, wanted):
    """The animation named (or numbered) ``wanted``; the first when None."""
    animations = scene.animations
    if not animations:
        raise InputError("has no animation to sample (drop --animation, --time, --frames and --fps)", scene.source)
    if wanted is None:
        return animations[0]
    names = [a.name for a in animations]
    if wanted in names:
        return animations[names.index(wanted)]
    if str(wanted).isdecimal() and int(wanted) < len(animations):
        return animations[int(wanted)]
    raise InputError(f"no animation {wanted!r}{did_you_mean(wanted, names)} "
                     f"(it has: {', '.join(names)})", scene.source)


def sample_times(animation, times, fps, times_per_second: float = 1.0) -> np.ndarray:
    """The times to sample ``animation`` at, in its own unit (seconds, or
    USD's time codes, ``times_per_second`` of them a second): ``times`` as
    given, or ``fps`` frames a second from its start to its end (included)."""
    if times:
        check_frame_count(len(times), f"{len(times):,} times are", "--time")
        t = np.array(times, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise InputError("times must be finite", "--time")
        return t
    fps = DEFAULT_FPS if fps is None else fps
    if not (math.isfinite(fps) and fps > 0):
        raise InputError(f"must be a positive number, got {fps:g}", "--fps")
    seconds = animation.duration / times_per_second
    span = seconds * fps                              # inf for a huge fps: refused below
    wanted = math.floor(span + 1e-9) + 1 if math.isfinite(span) else math.inf
    count = check_frame_count(wanted, f"{fps:g} fps over {seconds:g} s is", "--fps")
    t = animation.start + np.arange(count) / (fps / times_per_second)     # (seconds: k / fps, to the bit)
    if t[-1] < animation.end - 1e-9 * times_per_second:
        t = np.append(t, animation.end)      # the end is always included
    return t


def animation_poses(scene, wanted, times, fps) -> Poses | None:
    """Poses of the animation at the requested times; None when none is asked for."""
    if wanted is None and not times and fps is None:
        if scene.default_times is None or not scene.animations:
            return None
        times = list(scene.default_times)
    animation = pick_animation(scene, wanted)
    t = sample_times(animation, times, fps, scene.times_per_second)
    from .limits import check_posing

    check_posing(len(t), scene.skeleton.n_joints, scene.source)
    base = animation.local_matrices(t)
    return Poses(np.zeros((len(t), scene.skeleton.n_values)), t, base)
