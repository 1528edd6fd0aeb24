"""Options and steps shared by subcommands: the hierarchy, the angle set."""

from __future__ import annotations

import argparse
import sys
import math


def add_hierarchy(parser: argparse.ArgumentParser, many: bool = True, split_frames: bool = False) -> None:
    from fkcore.formats import REGISTRY

    kinds = ", ".join(f"{'/'.join(e.reads)} ({e.label})" for e in REGISTRY if e.reads)
    parser.add_argument("hierarchy", metavar="HIERARCHY", nargs="*" if many else None,
                        help=f"joint hierarchy: {kinds}"
                             + ("; several files (or --from-list) run as a batch, with {stem} in -o" if many else ""))
    add_input_options(parser)
    if many:
        from . import batch

        batch.add_arguments(parser, split_frames)


def add_input_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("input")
    group.add_argument("--scene", metavar="INDEX|NAME",
                       help="glTF: the scene whose nodes form the skeleton (default: the file's scene)")
    group.add_argument("--allow-external-uris", action="store_true",
                       help="glTF: let buffer URIs point outside the input's folder")
    group.add_argument("--skeleton", metavar="PRIM_PATH",
                       help="USD: read only this Skeleton prim (default: every Skeleton of the stage)")
    group.add_argument("--usdskel-bindings", action="store_true",
                       help="USD: as UsdSkel, ignore skel:animationSource on prims without SkelBindingAPI "
                            "(default: pose that animation, with a warning)")
    from fkcore.formats import INPUT_FORMATS

    group.add_argument("--input-format", choices=tuple(INPUT_FORMATS),
                       help="the format of a hierarchy read from stdin ('-'), when its content does not tell")
    group.add_argument("--allow-external-assets", action="store_true",
                       help="USD: let sublayers, references and payloads, JSON: link mesh files, and URDF: mesh files lie "
                            "outside the input's folder (URDF: their package's)")
    group.add_argument("--package-path", metavar="NAME=DIR", action="append", default=[],
                       help="URDF: the folder of package NAME, for package://NAME/... mesh files (repeatable; "
                            "default: NAME/ or the URDF's own folder)")


def add_times(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("animation")
    group.add_argument("--animation", metavar="NAME|INDEX",
                       help="the file's animation to play (default: the first, when --time or --fps is given)")
    group.add_argument("--time", metavar="T[,T...]", action="append", default=[],
                       help="sample the animation at these times, in the file's own time: seconds (glTF, BVH) or time "
                            "codes (USD); repeatable; not frames of an angle set (a file without animation refuses it); "
                            "a list that starts with a negative time takes '=': --time=-1,100")
    group.add_argument("--frames", metavar="START:END[:STEP]",
                       help="sample the animation at START, START+STEP, ... up to END included (default STEP 1), "
                            "in the file's own time: seconds (glTF, BVH) or time codes (USD); not frames of an angle set")
    group.add_argument("--fps", type=float, metavar="N",
                       help="sample the file's animation at N frames per second of its time (a USD stage: "
                            "timeCodesPerSecond codes a second), end included (--animation alone samples at 30); "
                            "fk convert and fk mesh --animate: also the rate of the written animation (default: "
                            "the frames' own rate, else 30), so with an angle set on a file without animation it "
                            "only times its frames")


def add_angles(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("angle sets")
    group.add_argument("-a", "--angles", metavar="FILE",
                       help="angle set: JSON (one pose or {\"frames\": [...]}), JSON Lines, "
                            "wide CSV/TSV or Parquet; '-' reads stdin. Without it: the rest pose")
    group.add_argument("--set", metavar="JOINT=V[,V...]", action="append", default=[],
                       help="set a joint's values in every frame, over the angle set (repeatable)")
    group.add_argument("--angle-unit", choices=("deg", "rad"), default=None,
                       help="unit of angles in files that do not state one, and of --set (default: deg)")
    group.add_argument("--clamp", action="store_true",
                       help="clamp values to the joints' limits instead of failing")


def load_scene(args):
    import fkcore

    options = {}
    if getattr(args, "scene", None) is not None:
        options["scene"] = args.scene
    if getattr(args, "allow_external_uris", False):
        options["allow_external_uris"] = True
    if getattr(args, "skeleton", None) is not None:
        options["skeleton"] = args.skeleton
    if getattr(args, "allow_external_assets", False):
        options["allow_external_assets"] = True
    if getattr(args, "package_path", None):
        options["package_path"] = tuple(args.package_path)
    if getattr(args, "usdskel_bindings", False):
        options["usdskel_bindings"] = True
    if args.hierarchy == "-":
        from fkcore.errors import InputError

        if getattr(args, "angles", None) == "-":
            raise InputError("the hierarchy and the angle set cannot both come from stdin", "-a")
        if getattr(args, "input_format", None):
            options["input_format"] = args.input_format
    import warnings

    from fkcore.errors import InputWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        scene = fkcore.load(args.hierarchy, **options)
    for warning in caught:
        if issubclass(warning.category, InputWarning):
            sys.stderr.write(f"fk: warning: {warning.message}\n")
        else:                           # anything else goes on as Python would show it
            warnings.showwarning(warning.message, warning.category, warning.filename, warning.lineno)
    return scene


def load_poses(args, scene, writes_animation: bool = False):
    """The Poses the angle and animation options describe (else the rest pose).

    An angle set applies on top of an animated pose: ``Local_j =
    Motion_j(angles) @ Animated_j(t)``. Angle-set frames pair with animation
    times one to one; either side may have a single frame, which then holds
    for all. ``writes_animation``: the command writes an animation, whose
    rate --fps also sets (fk convert, fk mesh --animate).
    """
    from fkcore import poses
    from fkcore.limits import check_posing
    from fkcore.sampling import animation_poses

    skeleton = scene.skeleton
    if args.angles is not None:
        angles = poses.read_angles(args.angles, skeleton, angle_unit=args.angle_unit,
                                   sets=args.set, clamp=args.clamp)
        check_posing(angles.n_frames, skeleton.n_joints, args.angles if args.angles != "-" else "<stdin>")
    elif args.set:
        angles = poses.sets_only(skeleton, args.set, angle_unit=args.angle_unit, clamp=args.clamp)
    else:
        angles = None
    check_one_choice_of_times(args, writes_animation)
    times = parse_times(getattr(args, "time", [])) or parse_frames(getattr(args, "frames", None))
    held = _held_poses(args, scene, times, angles)
    if held is not None:
        return held
    animated = animation_poses(scene, getattr(args, "animation", None), times, getattr(args, "fps", None))
    if animated is None:
        return angles if angles is not None else poses.rest(skeleton)
    if angles is None:
        return animated
    return poses.combine(angles, animated, source=args.angles or "--set")


def check_one_choice_of_times(args, writes_animation: bool) -> None:
    """--time, --frames and --fps each choose the times sampled: two of them
    together would leave one unused without a word, so they are refused;
    --fps beside --time or --frames only where it also sets the rate of the
    animation written."""
    from fkcore.errors import InputError

    chosen = [option for option, given in (("--time", getattr(args, "time", None)),
                                           ("--frames", getattr(args, "frames", None))) if given]
    if len(chosen) > 1:
        raise InputError("give one of --time and --frames: both choose the times sampled", "--frames")
    if chosen and getattr(args, "fps", None) is not None and not writes_animation:
        raise InputError(f"samples at N frames a second, and {chosen[0]} already chose the times: give one "
                         "(fk convert and fk mesh --animate take both: --fps is then the rate written)", "--fps")


def written_rate(args, scene, poses) -> float:
    """Frames a second of the animation fk convert and fk mesh --animate
    write (frame k at k / rate seconds): --fps; else the rate of frames the
    file itself times, evenly spaced (a BVH's motion, a USD stage's time
    codes, timeCodesPerSecond of them a second: a 24 codes/s stage plays as
    long as it did); else the file's own frame rate; else 30."""
    from fkcore import formats
    from fkcore.sampling import DEFAULT_FPS

    if args.fps is not None:
        return check_number(args.fps, "--fps", above=0.0)
    picked = bool(getattr(args, "time", None) or getattr(args, "frames", None))
    in_seconds = formats.of(scene).samples_in_seconds
    if in_seconds and not picked:                   # (glTF: sampled at 30 a second)
        return DEFAULT_FPS
    own_frames = args.angles is None and poses.times is not None
    for times in ((poses.times,) if own_frames else ()) + (() if in_seconds else (scene.default_times,)):
        step = even_step(times)
        if step is not None:
            return scene.times_per_second / step
    return DEFAULT_FPS


def even_step(times) -> float | None:
    """The step between ``times`` when they are evenly spaced and rising
    (the last step may be shorter: --fps includes the animation's end), else None."""
    import numpy as np

    if times is None or len(times) < 2:
        return None
    steps = np.diff(np.asarray(times, dtype=np.float64))
    step = float(steps[0])
    tolerance = 1e-6 * max(1.0, step)
    if not step > 0 or np.abs(steps[:-1] - step).max(initial=0.0) > tolerance or not 0 < steps[-1] <= step + tolerance:
        return None
    return step


def _held_poses(args, scene, times, angles):
    """The file's own poses (``Format.default_poses``: a BVH's MOTION) with
    --set over them, or the angle set that replaces them; None for a file
    holding none, or when --animation asks for an animation."""
    from fkcore import formats, poses
    from fkcore.errors import InputError

    if getattr(args, "animation", None) is not None:
        return None
    fps = getattr(args, "fps", None)
    if args.angles is not None:
        held = formats.of(scene).default_poses(scene, None, None)
        if held is not None and times:
            raise InputError("selects frames of the file's own motion, which the angle set (-a) replaces",
                             "--time" if getattr(args, "time", None) else "--frames")
        return angles if held is not None else None
    held = formats.of(scene).default_poses(scene, times, fps)
    if held is None or not args.set:
        return held
    held = poses.apply_sets(held, scene.skeleton, args.set, angle_unit=args.angle_unit)
    return poses.check_limits(held, scene.skeleton, clamp=args.clamp, source="--set")


def parse_frames(text: str | None) -> list[float] | None:
    from fkcore.errors import InputError

    if text is None:
        return None
    parts = text.split(":")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        numbers = []
    if len(numbers) not in (2, 3) or (len(numbers) == 3 and numbers[2] <= 0) or numbers[1] < numbers[0]:
        raise InputError(f"expected START:END[:STEP] with END >= START and STEP > 0, got {text!r}", "--frames")
    start, end = numbers[0], numbers[1]
    step = numbers[2] if len(numbers) == 3 else 1.0
    from fkcore.sampling import check_frame_count

    if not all(map(math.isfinite, numbers)):
        raise InputError(f"expected finite numbers START:END[:STEP], got {text!r}", "--frames")
    span = (end - start) / step      # may overflow to inf (-1e308:1e308)
    count = check_frame_count(math.floor(span + 1e-9) + 1 if math.isfinite(span) else span, f"{text!r} asks for", "--frames")
    return [start + k * step for k in range(count)]


def parse_times(items: list[str]) -> list[float] | None:
    from fkcore.errors import InputError

    from fkcore.sampling import check_frame_count

    # Count before converting: each value becomes a frame.
    n_values = sum(item.count(",") + 1 for item in items)
    check_frame_count(n_values, f"{n_values:,} values are", "--time")
    times = []
    for item in items:
        for part in comma_list(item):
            try:
                times.append(float(part))
            except ValueError:
                raise InputError(f"not a number: {part!r}", "--time") from None
    return times or None


def comma_list(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def check_number(value: float, option: str, *, minimum: float | None = None, above: float | None = None,
                 maximum: float | None = None) -> float:
    """``value``, if it is a finite number in range; else InputError naming the option."""
    import math

    from fkcore.errors import InputError

    ok = (math.isfinite(value) and (minimum is None or value >= minimum) and (above is None or value > above)
          and (maximum is None or value <= maximum))
    if not ok:
        if above == 0 and maximum is None:
            wanted = "a positive number"
        elif maximum is not None:
            low = f"above {above:g}" if above is not None else f"from {minimum:g}"
            wanted = f"a number {low} to {maximum:g}"
        else:
            wanted = f"a number of at least {minimum:g}"
        raise InputError(f"must be {wanted}, got {value:g}", option)
    return value
