"""Write the posed mesh: every mesh of the hierarchy, moved by its joints.

Skinned glTF primitives are deformed by linear blend skinning as the glTF
specification defines it (joint matrices from skin.joints world matrices
times inverseBindMatrices; every JOINTS_n/WEIGHTS_n set; the skinned node's
own transform ignored); morph targets are applied first, with the node's
default weights or the animation's; normals follow the inverse transpose.
Meshes without a skin follow their node. JSON hierarchies draw their link
geometry (or, with none, every bone as the tutorial's tapered cylinder),
each link rigidly attached to its joint. Each primitive keeps its vertex
count and order; parts are written as one mesh per frame (--merge, the
default for JSON) or one node each (--split, the default for glTF and USD).
The format comes from OUT's extension (see -o). Several frames
(--time T1,T2, --fps) need a pattern in OUT with {frame} (Python format
syntax), such as out_{frame:04d}.glb.

examples:
  fk mesh samples/gltf/CesiumMan/glTF-Binary/CesiumMan.glb --time 1.0 -o man.glb
  fk mesh CesiumMan.glb --fps 10 -o frames/man_{frame:03d}.ply
  fk mesh CesiumMan.glb --set Skeleton_neck_joint_1=0,30,0 -o nod.obj
"""

from __future__ import annotations

from pathlib import Path

from . import common
from .text import count


def add_arguments(parser) -> None:
    from fkcore.formats import names, suffixes

    common.add_hierarchy(parser)
    common.add_angles(parser)
    common.add_times(parser)
    parser.add_argument("-o", "--output", metavar="OUT", required=True,
                        help=f"output file ({', '.join(suffixes('meshes'))}); with several "
                             "frames a pattern such as out_{frame:04d}.glb")
    parser.add_argument("--to", metavar="EXT", help="the format to write (needed with -o -, stdout): "
                                                    + names("meshes"))
    parser.add_argument("--animate", action="store_true",
                        help=f"{names('animations')}: one file holding every frame as an animation of the joints the "
                             "(rigid) parts hang on, frame k at k/rate seconds (glTF) or time code k (USD), the rate --fps, "
                             "else the frames' own (a BVH's, a stage's timeCodesPerSecond), else 30; skinned or "
                             "static meshes go to USD only, baked: their points sampled at each frame's time code "
                             "(a USD input's own codes)")
    layout = parser.add_mutually_exclusive_group()
    layout.add_argument("--split", action="store_true",
                        help="one node (mesh) per link or primitive (the default for glTF and USD input)")
    layout.add_argument("--merge", action="store_true",
                        help="all parts in one mesh per frame (the default for JSON hierarchies)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no note on stderr after writing")


def run(args) -> int:
    import sys

    import fkcore
    from fkcore import formats, posing
    from fkcore.formats.base import MeshExport
    from fkcore.meshes import merge

    from .output import all_or_nothing, inputs_of, output_suffix, plan, refuse_binary_terminal

    suffix = output_suffix(args.output, args.to, formats.suffixes("meshes"), "fk mesh")
    if args.output == "-" and suffix not in formats.suffixes("text"):
        refuse_binary_terminal(args.output, suffix.lstrip("."))
    plan(_output_names(args.output, 1), inputs_of(args))      # frame 0's name stands for the pattern
    scene = common.load_scene(args)
    parts, notes = posing.mesh_parts(scene, getattr(args, "allow_external_assets", False))
    if args.animate:
        return _animate(args, scene, parts, notes, suffix)
    poses = common.load_poses(args, scene)
    world = fkcore.forward(scene.skeleton, poses)
    n_frames = poses.n_frames
    targets = _output_names(args.output, n_frames)
    plan(targets, inputs_of(args))
    for note in notes:
        sys.stderr.write(f"fk: note: {scene.source}: {note}\n")
    # Skinning runs over all frames at once; only encoding is per file.
    posed = posing.pose_meshes(scene, parts, poses, world, getattr(args, "animation", None))
    export = MeshExport(suffix=suffix, up_axis=scene.up_axis, meters_per_unit=scene.meters_per_unit,
                        source=scene.source)
    one_mesh = args.merge or (formats.of(scene).merges_meshes and not args.split)
    with all_or_nothing():          # every frame's file, or none
        for f, target in enumerate(targets):
            meshes = posing.frame_meshes(parts, posed, f)
            if one_mesh and len(meshes) > 1:
                meshes = [merge(meshes, Path(scene.source).stem)]
            formats.write_meshes(target, meshes, export)
    if not args.quiet and args.output != "-":
        what = targets[0] if n_frames == 1 else f"{n_frames} files ({targets[0]} ... {targets[-1]})"
        vertices = count(sum(len(p.positions) for p in parts), "vertex", "vertices")
        sys.stderr.write(f"fk: wrote {what}: {count(len(parts), 'part')}, {vertices}, {suffix.lstrip('.')}\n")
    return 0


def _output_names(pattern: str, n_frames: int) -> list[str]:
    from fkcore.errors import InputError

    if "{" not in pattern:
        if n_frames > 1:
            example = "out_{frame:04d}.glb" if pattern == "-" else \
                f"{Path(pattern).stem}_{{frame:04d}}{Path(pattern).suffix}"
            raise InputError(f"{n_frames} frames need a pattern with {{frame}}, such as {example}", pattern)
        return [pattern]
    _check_frame_pattern(pattern)
    try:
        names = [pattern.format(frame=f) for f in range(n_frames)]
    except (KeyError, IndexError, ValueError) as err:
        raise InputError(f"bad output pattern ({err}); use {{frame}}, e.g. out_{{frame:04d}}.glb", pattern) from None
    if len(set(names)) != len(names):
        raise InputError("the output pattern gives several frames the same name", pattern)
    return names


# how {frame} may be written: a whole number, at most this wide
FRAME_TYPES = ("", "d", "n", "x", "X", "o", "b")
MAX_FRAME_WIDTH = 32


def _check_frame_pattern(pattern: str) -> None:
    """Only {frame} fields, formatted as whole numbers of a sane width (a
    width of 99999999999 allocated 100 GB; {frame:c} made path characters)."""
    import re
    import string

    from fkcore.errors import InputError

    try:
        fields = [(name, spec, conversion) for _, name, spec, conversion in string.Formatter().parse(pattern)
                  if name is not None]
    except ValueError as err:
        raise InputError(f"bad output pattern ({err}); use {{frame}}, e.g. out_{{frame:04d}}.glb", pattern) from None
    for name, spec, conversion in fields:
        shape = re.fullmatch(r"(?:.?[<>=^])?[+\- ]?#?0?(\d*)[,_]?([a-zA-Z]?)", spec or "")
        if name != "frame" or conversion or shape is None or shape.group(2) not in FRAME_TYPES:
            raise InputError(f"bad output pattern field {{{name}{'!' + conversion if conversion else ''}"
                             f"{':' + spec if spec else ''}}}: use {{frame}} with a number format, "
                             "e.g. out_{frame:04d}.glb", pattern)
        if shape.group(1) and int(shape.group(1)) > MAX_FRAME_WIDTH:
            raise InputError(f"the {{frame}} width {shape.group(1)} is over {MAX_FRAME_WIDTH}", pattern)


def _animate(args, scene, parts, notes, suffix) -> int:
    """One file: the skeleton animated, rigid parts on their joints."""
    import sys

    import numpy as np

    import fkcore
    from fkcore import formats
    from fkcore.errors import InputError
    from fkcore.formats.base import SceneExport

    if suffix not in formats.suffixes("animations"):
        kinds = " or ".join(e.label for e in formats.REGISTRY if e.animations)
        raise InputError(f"--animate writes {kinds} ({', '.join(formats.suffixes('animations'))})", args.output)
    writer = formats.writer_for(suffix, "animations")
    if any(p.skinned or p.joint is None for p in parts):
        if writer.bakes_meshes:
            return _bake(args, scene, parts, notes, suffix)
        bakers = ", ".join(s for e in formats.REGISTRY if formats.get(e.name).bakes_meshes for s in e.animations)
        raise InputError("--animate carries rigid link geometry only into this format; this file has skinned "
                         f"or static meshes (write {bakers} for a baked file, or one file per frame)", scene.source)
    poses = common.load_poses(args, scene, writes_animation=True)
    fps = common.written_rate(args, scene, poses)
    export = SceneExport(scene=scene, suffix=suffix, local_frames=fkcore.local_transforms(scene.skeleton, poses),
                         times=np.arange(poses.n_frames) / fps, fps=fps, meshes=parts, poses=poses)
    writer.write(args.output, export)
    if not args.quiet and args.output != "-":
        sys.stderr.write(f"fk: wrote {args.output}: {count(poses.n_frames, 'frame')} animated, {count(len(parts), 'part')}\n")
    return 0


def _bake(args, scene, parts, notes, suffix) -> int:
    """One file holding every frame's posed meshes (a baked stage): the
    meshes as ``fk mesh`` poses them, sampled at each frame's time."""
    import sys

    import fkcore
    from fkcore import formats, posing
    from fkcore.formats.base import MeshExport, require_float32

    poses = common.load_poses(args, scene, writes_animation=True)
    for note in notes:
        sys.stderr.write(f"fk: note: {scene.source}: {note}\n")
    posed = posing.pose_meshes(scene, parts, poses, fkcore.forward(scene.skeleton, poses),
                               getattr(args, "animation", None))
    for part, (positions, _) in zip(parts, posed):
        require_float32(positions, f"mesh {part.name!r}: its posed vertices")
    if (args.merge or (formats.of(scene).merges_meshes and not args.split)) and len(parts) > 1:
        parts, posed = _merged(parts, posed, Path(scene.source).stem)
    export = MeshExport(suffix=suffix, up_axis=scene.up_axis, meters_per_unit=scene.meters_per_unit,
                        source=scene.source, scene=scene, times=poses.times,
                        fps=common.written_rate(args, scene, poses))
    formats.writer_for(suffix, "animations").write_baked(args.output, parts, posed, export)
    if not args.quiet and args.output != "-":
        vertices = count(sum(len(p.positions) for p in parts), "vertex", "vertices")
        sys.stderr.write(f"fk: wrote {args.output}: {count(poses.n_frames, 'frame')} baked, "
                         f"{count(len(parts), 'part')}, {vertices}\n")
    return 0


def _merged(parts, posed, name):
    """One part and its posed frames from several (``fkcore.meshes.merge``:
    normals kept when every part has them, of one kind)."""
    import numpy as np

    from fkcore.meshes import merge

    whole = merge(parts, name)
    positions = np.concatenate([p for p, _ in posed], axis=1)
    keeps_normals = whole.normals is not None or whole.corner_normals is not None
    normals = np.concatenate([n for _, n in posed], axis=1) if keeps_normals else None
    return [whole], [(positions, normals)]
