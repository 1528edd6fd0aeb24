"""Convert hierarchies between formats, with their animation: JSON, glTF, USD,
BVH (and from URDF).

The target format comes from OUT's extension (.json, .gltf, .glb, .usda,
.usdc, .usdz, .bvh), or from --to when converting several files into a folder:
  fk convert a.gltf b.gltf --to usda -o outdir/

What survives: joint names (glTF node names; the last element of USD joint
paths, made path-safe), parents, rest transforms, channel types where the
target holds them (JSON keeps them; glTF and USD hold full rotations), and
the animation. The frames are the angle set given with -a (on top of the
source's animation when --time/--frames/--fps pick one), else the source's
own animation: glTF sampled at --fps, USD at each of its time codes. Frame
k is written at k/rate seconds in glTF (one animation, LINEAR keys) and at
time code k in USD (a SkelAnimation, timeCodesPerSecond = rate): --fps, else
the frames' own rate (a BVH's, a USD stage's timeCodesPerSecond), else 30;
a USD source written to USD keeps its time codes. JSON output
keeps the angle set beside it, as OUT with .angles.json; JSON cannot hold a
glTF or USD animation (it has no translation or scale keys per joint).
A JSON hierarchy's link geometry goes into glTF and USD as rigid meshes.

A batch (several inputs, --glob, --from-list, --jobs) converts every good
file, reports each bad one, and exits 2 if any failed.
"""

from __future__ import annotations

from pathlib import Path

from . import common, exitcodes


def targets() -> tuple[str, ...]:
    """The suffixes fk convert writes."""
    from fkcore.formats import suffixes

    return suffixes("hierarchies")


def add_arguments(parser) -> None:
    from fkcore.formats import names

    common.add_hierarchy(parser)
    parser.add_argument("-o", "--output", metavar="OUT", required=True,
                        help="output file; a folder (or OUT/ ending in a slash, made if missing) with --to; "
                             "'-' with --to: stdout; several inputs: a folder or a {stem} pattern")
    parser.add_argument("--to", metavar="EXT", help=f"target format: {names('hierarchies')} "
                                                    "(needed for a folder or stdout; else from OUT's extension)")
    common.add_angles(parser)
    common.add_times(parser)
    parser.add_argument("--bvh-order", metavar="ORDER", type=str.upper, choices=("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"),
                        help="BVH output: the rotation channels' order of every joint (default: a BVH or JSON "
                             "joint's own order; full rotations ZXY, or another order near gimbal lock)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no note on stderr per file written")


def run(args) -> int:
    import sys

    from fkcore import formats

    from .output import inputs_of, plan, refuse_binary_terminal

    target = target_of(args, args.hierarchy)
    suffix = _suffix_of(args, target)
    written = formats.writer_for(suffix, "hierarchies").files_written(target, _planned(args, suffix))
    if target == "-" and suffix not in formats.suffixes("text"):
        refuse_binary_terminal(target, suffix.lstrip("."))
    plan(written, inputs_of(args))
    convert_one(args, args.hierarchy, target)
    if not args.quiet and target != "-":
        sys.stderr.write(f"fk: wrote {' and '.join(written)}\n")
    return exitcodes.OK


def _planned(args, suffix):
    """What is known of the export before reading: whether an angle set goes too."""
    from fkcore.formats.base import SceneExport

    from fkcore import formats
    from fkcore.errors import InputError

    try:
        held = args.hierarchy != "-" and holds_poses(formats.reader_for(args.hierarchy))
    except InputError:
        held = False                              # reading it says what is wrong
    return SceneExport(scene=None, suffix=suffix, angle_set=args.angles is not None or bool(args.set) or held)


def holds_poses(fmt) -> bool:
    """Whether a format's files hold poses of their own as channel values
    (``Format.default_poses``: a BVH's MOTION), written as an angle set."""
    from fkcore.formats.base import FormatBase

    return type(fmt).default_poses is not FormatBase.default_poses


def _suffix_of(args, target: str) -> str:
    return target_extension(args) if target == "-" else Path(target).suffix.lower()


def target_extension(args) -> str | None:
    """The extension --to names ('.usdc'), or None without --to."""
    from fkcore.errors import InputError

    if args.to is None:
        return None
    ext = "." + args.to.lstrip(".").lower()
    if ext not in targets():
        raise InputError(f"cannot write {args.to!r} (choose from {', '.join(t.lstrip('.') for t in targets())})",
                         "--to")
    return ext


def target_of(args, source: str) -> str:
    """The file one conversion writes: OUT, or OUT/<stem><ext> for a folder."""
    from fkcore.errors import InputError

    ext = target_extension(args)
    out = args.output
    if out == "-" or out.endswith("/") or Path(out).is_dir():
        if ext is None:
            what = "stdout" if out == "-" else "a folder"
            raise InputError(f"give the target format with --to to write to {what} "
                             f"({', '.join(t.lstrip('.') for t in targets())})", out)
        return out if out == "-" else str(Path(out) / (Path(source).stem + ext))
    from .output import output_suffix

    output_suffix(out, args.to, targets(), "fk convert")      # OUT's extension, as every command checks it
    return out


def convert_one(args, source: str, target: str) -> None:
    import sys

    import numpy as np

    import fkcore
    from fkcore import formats, posing
    from fkcore.formats.base import SceneExport
    from fkcore.sampling import DEFAULT_FPS

    suffix = _suffix_of(args, target)
    scene = common.load_scene(args)
    sampled_args = args
    if scene.animations and formats.of(scene).samples_in_seconds and not (args.time or args.frames or args.fps
                                                                          or args.animation):
        sampled_args = _with(args, fps=DEFAULT_FPS)      # the whole animation, 30 frames a second
    elif not scene.animations and scene.default_times is None:
        sampled_args = _with(args, fps=None)     # nothing to sample: --fps only times the frames written
    poses = common.load_poses(sampled_args, scene, writes_animation=True)
    fps = common.written_rate(args, scene, poses)

    noted = []             # said once the file is written: a refusal is one line, no notes before it

    def note(text):
        noted.append(f"fk: note: {source}: {text}\n")

    # the meshes that travel with the skeleton: link geometry, meshes with their skins
    meshes, notes = posing.scene_meshes(scene, getattr(args, "allow_external_assets", False), stand_ins=False)
    for text in notes:
        note(text)
    if any(m.morph_positions is not None for m in meshes):
        note("morph targets and blend shapes are not carried over")
    local = fkcore.local_transforms(scene.skeleton, poses)
    export = SceneExport(scene=scene, suffix=suffix, fps=fps, meshes=meshes, poses=poses,
                         local_frames=local if poses.n_frames > 1 else None,
                         pose=local[0] if poses.n_frames == 1 and not np.array_equal(local[0], scene.skeleton.rest_local)
                         else None,
                         times=np.arange(poses.n_frames) / fps, name=Path(source).stem,
                         angle_set=args.angles is not None or bool(args.set) or holds_poses(formats.of(scene)),
                         note=note,
                         rotation_order=getattr(args, "bvh_order", None))
    formats.writer_for(suffix, "hierarchies").write(target, export)
    sys.stderr.write("".join(noted))


def _with(args, **changes):
    import argparse

    copy = argparse.Namespace(**vars(args))
    for key, value in changes.items():
        setattr(copy, key, value)
    return copy
