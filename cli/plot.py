"""Plot skeletons to PNG (or an animated GIF): orthographic views of the posed joints.

Bones are anti-aliased lines coloured by chain (left limbs orange, right
limbs blue, the trunk grey: the colour-blind safe Okabe-Ito palette), joints
dots, roots large rings, end effectors rings; each panel has its view name,
the frame, an axis gizmo and a scale bar in the file's length unit. Several
views sit side by side at one scale (--view front,side,top); a few frames are drawn as
an onion skin (earlier frames fainter), many as a contact sheet with --grid
(one panel per frame at one scale, one gizmo and scale bar for the sheet);
--trace draws joints' paths over all frames. With no --view, the view is
the one in which the joints spread most (captioned "(auto)"). Bones join
joints only: nodes that merely place a skinned skeleton (a glTF scene root,
armature or mesh node outside the skin's joints) are not drawn at all.

examples:
  fk plot samples/humanoid/humanoid.json -a samples/humanoid/humanoid.angles.json --view front,side,top -o h.png
  fk plot samples/arm4/arm4.json -a samples/arm4/arm4.angles.csv --view side --trace tip2,tip3 -o arm.png
  fk plot CesiumMan.glb --fps 4 --grid -o walk.png
"""

from __future__ import annotations

from pathlib import Path

from . import common
from .text import count


def add_arguments(parser) -> None:
    common.add_hierarchy(parser)
    common.add_angles(parser)
    common.add_times(parser)
    out = parser.add_argument_group("plot")
    out.add_argument("-o", "--output", metavar="OUT.png", required=True,
                     help="the PNG to write, or OUT.gif: an animated GIF, one frame per pose (--gif-fps)")
    out.add_argument("--to", choices=("png", "gif"), help="the format to write (needed with -o -, stdout)")
    out.add_argument("--mesh", action="store_true",
                     help="draw the posed mesh (as fk mesh would write it) as a flat-shaded silhouette behind")
    out.add_argument("--gif-fps", type=float, metavar="N",
                     help="GIF frames per second (default: the sampling rate of an animation's frames, so it plays "
                          "in real time, up to 100; else 10)")
    out.add_argument("--view", default="auto", metavar="LIST",
                     help="views side by side: front, side, top, iso, x, y, z, or AZIMUTH,ELEVATION (degrees); "
                          "default auto: the one view in which the joints of all frames spread most (front for a "
                          "figure; for a planar motion, the view face on to its plane), captioned '(auto)'")
    out.add_argument("--up", choices=("x", "y", "z"), help="the up axis (default: the file's: glTF y, USD upAxis, "
                                                           "JSON \"up\" or y)")
    out.add_argument("--size", default="1024x768", metavar="WxH", help="image size in pixels (default 1024x768)")
    out.add_argument("--background", default="1,1,1", metavar="R,G,B", help="background colour, 0..1 (default white)")
    out.add_argument("--transparent", action="store_true", help="a transparent background (RGBA PNG)")
    out.add_argument("--labels", action="store_true", help="write each joint's name beside it")
    out.add_argument("--grid", action="store_true", help="one panel per frame (a contact sheet), first view only")
    out.add_argument("--trace", metavar="JOINT[,JOINT...]", help="draw these joints' paths over all frames")
    out.add_argument("--onion", type=int, default=8, metavar="N",
                     help="frames drawn as an onion skin, earlier ones fainter (default 8; more frames are sampled)")
    out.add_argument("-q", "--quiet", action="store_true", help="no note on stderr after writing")


def run(args) -> int:
    import sys

    import numpy as np

    import fkcore
    from fkcore import plot
    from fkcore.errors import InputError

    from .output import inputs_of, output_path, output_suffix, plan, refuse_binary_terminal

    suffix = output_suffix(args.output, args.to, (".png", ".gif"), "fk plot")
    if args.output == "-":
        refuse_binary_terminal(args.output, suffix.lstrip("."))
    plan([args.output], inputs_of(args))
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise InputError(f"expected WIDTHxHEIGHT, got {args.size!r}", "--size") from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise InputError("width and height must be between 16 and 8192 pixels", "--size")
    try:
        background = tuple(float(v) for v in args.background.split(","))
        assert len(background) == 3 and all(0 <= v <= 1 for v in background)
    except (ValueError, AssertionError):
        raise InputError(f"expected R,G,B between 0 and 1, got {args.background!r}", "--background") from None
    # GIF keeps each frame's delay in hundredths of a second
    if args.onion < 1:
        raise InputError(f"must be 1 or more, got {args.onion}", "--onion")
    if args.gif_fps is not None:
        common.check_number(args.gif_fps, "--gif-fps", above=0.0, maximum=100.0)
    scene = common.load_scene(args)
    skeleton = scene.skeleton
    up = args.up or (scene.up_axis if scene.up_axis in ("x", "y", "z") else "y")
    trace = skeleton.resolve_list(args.trace, "--trace") if args.trace else []
    poses = common.load_poses(args, scene)
    from fkcore import limits

    images = poses.n_frames if suffix == ".gif" else 1
    limits.check("pixels", width * height * images, f"pixels in {images} image(s) of {width}x{height}", "--size")
    world = fkcore.forward(skeleton, poses)
    positions = np.ascontiguousarray(world[..., 3, :3])
    if poses.times is not None:
        # (a USD stage's times are time codes: seconds only at one code a second)
        in_seconds = scene.times_per_second == 1.0
        labels = _time_labels(poses.times, args.grid or suffix == ".gif", "t = " if in_seconds else "code ")
    else:
        labels = [f"frame {f}" for f in range(poses.n_frames)]
    from fkcore.formats import of

    bones = of(scene).bone_joints(scene)
    figure = plot.Figure(skeleton, None if bones is None else bones | set(trace))
    positions = figure.positions(positions)
    trace = figure.index(trace)
    if args.view.strip().lower() == "auto":
        views = [plot.auto_view(positions, up)]
    else:
        views = plot.parse_views(args.view, up)
    spec = plot.PlotSpec(width, height, views, up, background, args.transparent,
                         args.labels, args.grid, trace, args.onion, Path(scene.source).name, scene.length_unit)
    meshes = _posed_meshes(args, scene, world, poses) if args.mesh else None
    work = limits.PlotWork(scene.source)           # one for all of a GIF's frames
    if suffix == ".gif":
        frames = [plot.render(figure, positions, spec, labels, only_frame=f, meshes=meshes, work=work)
                  for f in range(poses.n_frames)]
        with output_path(args.output, suffix) as tmp:
            plot.write_frames(tmp, frames, fps=args.gif_fps or _playback_fps(poses.times, scene.times_per_second))
    else:
        image = plot.render(figure, positions, spec, labels, meshes=meshes, work=work)
        with output_path(args.output, suffix) as tmp_png:
            plot.write_png(tmp_png, image)
    if not args.quiet and args.output != "-":
        sys.stderr.write(f"fk: wrote {args.output} ({width}x{height}, {count(poses.n_frames, 'frame')})\n")
    return 0


def _playback_fps(times, times_per_second: float) -> float:
    """Frames per second that play sampled times in real time: evenly spaced
    times at their own rate in seconds (USD's time codes are
    ``times_per_second`` a second; GIF's limit is 100); frames of an angle
    set, or uneven times, at 10."""
    step = common.even_step(times)
    return 10.0 if step is None else min(100.0, times_per_second / step)


def _time_labels(times, compact: bool, lead: str = "t = ") -> list[str]:
    """"t = 0.0416667" per frame (``lead``: "code " for time codes), every
    time to six significant digits, all with as many decimals as the one
    that needs most, so that an onion skin's legend reads as one column
    ("t = 0.0000", "t = 0.1333", "t = 0.3000"); on a contact sheet, with
    the fewest decimals that keep every time within a tenth of a step
    ("t = 0.04", "t = 0.06", ...)."""
    import numpy as np

    from fkcore.arrays import sorted_unique

    if not compact:
        return [f"{lead}{t}" for t in _same_decimals(times)]
    times = np.asarray(times, dtype=np.float64)
    steps = np.diff(sorted_unique(times))
    step = float(steps.min()) if len(steps) else 1.0
    decimals = next((d for d in range(7) if np.abs(np.round(times, d) - times).max() <= step / 10 + 1e-12), 6)
    return [f"{lead}{t:.{decimals}f}" for t in times]


def _same_decimals(times) -> list[str]:
    """Each time to six significant digits (``:g``), all written with the
    largest number of decimals among them; ``:g`` itself where one needs an
    exponent (1e-07, 2.5e+08: no column of decimals suits those)."""
    shortest = [f"{t:g}" for t in times]
    if any("e" in text or "n" in text for text in shortest):      # exponents, inf, nan
        return shortest
    decimals = max((len(text.partition(".")[2]) for text in shortest), default=0)
    return [f"{t:.{decimals}f}" for t in times]


def _posed_meshes(args, scene, world, poses):
    """Per frame: [(vertices, triangles)] of the posed mesh parts."""
    from fkcore import posing

    parts, _ = posing.mesh_parts(scene, getattr(args, "allow_external_assets", False))
    posed = [positions for positions, _ in posing.pose_meshes(scene, parts, poses, world,
                                                              getattr(args, "animation", None))]
    return [[(posed[k][f], part.faces) for k, part in enumerate(parts)] for f in range(poses.n_frames)]
