"""Convert hierarchies between formats, with their animation: JSON, glTF, USD.

The target format comes from OUT's extension (.json, .gltf, .glb, .usda,
.usdc, .usdz), or from --to when converting several files into a folder:
  fk convert a.gltf b.gltf --to usda -o outdir/

What survives: joint names (glTF node names; the last element of USD joint
paths, made path-safe), parents, rest transforms, channel types where the
target holds them (JSON keeps them; glTF and USD hold full rotations), and
the animation. The frames are the angle set given with -a (on top of the
source's animation when --time/--frames/--fps pick one), else the source's
own animation: glTF sampled at --fps, USD at each of its time codes. Frame
k is written at k/fps seconds in glTF (one animation, LINEAR keys) and at
time code k in USD (a SkelAnimation, timeCodesPerSecond = fps). JSON output
keeps the angle set beside it, as OUT with .angles.json; JSON cannot hold a
glTF or USD animation (it has no translation or scale keys per joint).
A JSON hierarchy's link geometry goes into glTF and USD as rigid meshes.

A batch (several inputs, --glob, --from-list, --jobs) converts every good
file, reports each bad one, and exits 2 if any failed.
"""

from __future__ import annotations

from pathlib import Path

from . import common

TARGETS = {".json": "json", ".gltf": "gltf", ".glb": "glb", ".usda": "usd", ".usdc": "usd", ".usdz": "usd"}


def add_arguments(parser) -> None:
    common.add_hierarchy(parser)
    parser.add_argument("-o", "--output", metavar="OUT", required=True,
                        help="output file; a folder (or OUT/ ending in a slash, made if missing) with --to; "
                             "'-' with --to: stdout; several inputs: a folder or a {stem} pattern")
    parser.add_argument("--to", metavar="EXT", help="target format: json, gltf, glb, usda, usdc, usdz "
                                                    "(needed for a folder or stdout; else from OUT's extension)")
    common.add_angles(parser)
    common.add_times(parser)
    parser.add_argument("-q", "--quiet", action="store_true", help="no note on stderr per file written")


def run(args) -> int:
    import sys

    from .output import inputs_of, plan

    target = target_of(args, args.hierarchy)
    if target == "-" and target_extension(args) == ".json" and (args.angles is not None or args.set):
        from fkcore.errors import InputError

        raise InputError("a JSON hierarchy's angle set is written beside it as NAME.angles.json: give -o FILE "
                         "(or write the animation to stdout as --to glb or usda)", "-o")
    if target == "-" and target_extension(args) not in (".json", ".gltf", ".usda"):
        from .output import refuse_binary_terminal

        refuse_binary_terminal(target, target_extension(args).lstrip("."))
    written = [target] + ([_angles_path(target)] if _writes_angles(args, target) else [])
    plan(written, inputs_of(args))
    convert_one(args, args.hierarchy, target)
    if not args.quiet and target != "-":
        sys.stderr.write(f"fk: wrote {' and '.join(written)}\n")
    return 0


def target_extension(args) -> str | None:
    """The extension --to names ('.usdc'), or None without --to."""
    from fkcore.errors import InputError

    if args.to is None:
        return None
    ext = "." + args.to.lstrip(".").lower()
    if ext not in TARGETS:
        raise InputError(f"cannot write {args.to!r} (choose from {', '.join(t.lstrip('.') for t in TARGETS)})",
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
                             f"({', '.join(t.lstrip('.') for t in TARGETS)})", out)
        return out if out == "-" else str(Path(out) / (Path(source).stem + ext))
    suffix = Path(out).suffix.lower()
    if suffix not in TARGETS:
        raise InputError(f"cannot write {suffix or 'a file without extension'!r} "
                         f"(fk convert writes: {', '.join(TARGETS)})", out)
    if ext is not None and ext != suffix:
        raise InputError(f"--to {args.to} does not match the extension {suffix}", out)
    return out


def convert_one(args, source: str, target: str) -> None:
    import sys

    import numpy as np

    import fkcore
    from fkcore.errors import InputError
    from fkcore.formats import gltf_writer, json_writer

    from .output import all_or_nothing, open_output

    kind = TARGETS[target_extension(args) if target == "-" else Path(target).suffix.lower()]
    scene = common.load_scene(args)
    fps = common.check_number(30.0 if args.fps is None else args.fps, "--fps", above=0.0)
    sampled_args = args
    if scene.animations and scene.format == "gltf" and not (args.time or args.frames or args.fps or args.animation):
        sampled_args = _with(args, fps=fps)      # the whole glTF animation, at --fps
    elif not scene.animations:
        sampled_args = _with(args, fps=None)     # nothing to sample: --fps only times the frames written
    poses = common.load_poses(sampled_args, scene)
    frames = fkcore.local_transforms(scene.skeleton, poses) if poses.n_frames > 1 else None
    skeleton = scene.skeleton
    parts = _source_parts(scene, args)
    if kind == "json":
        if parts and scene.format != "json":
            sys.stderr.write(f"fk: note: {source}: JSON holds no skinned meshes; they are left out\n")
            parts = []
        if frames is not None and (scene.format != "json" or poses.base_local):
            raise InputError("JSON cannot hold this animation (no translation or scale keys per joint); "
                             "convert to glTF or USD instead", source)
        doc = json_writer.hierarchy_doc(scene)
        from fkcore.formats.json_hierarchy import parse

        parse(doc, target)             # what we write must read back: schema and joint checks
        with all_or_nothing():        # the hierarchy and its angle set, or neither
            with open_output(target) as out:
                out.write(json_writer.encode(doc))
            if _writes_angles(args, target):
                with open_output(_angles_path(target)) as out:
                    out.write(json_writer.encode(json_writer.angles_doc(skeleton, poses.values)))
        return
    times = np.arange(poses.n_frames) / fps
    if kind in ("gltf", "glb"):
        data = gltf_writer.encode(skeleton, local_frames=frames, times=times, parts=parts,
                                  binary=kind == "glb", source=source)
        with open_output(target) as out:
            out.write(data)
        return
    from fkcore.formats import usd_skel_writer

    world_rest = fkcore.forward(skeleton)[0]
    usd_skel_writer.write(target, skeleton, world_rest=world_rest, local_frames=frames, fps=fps,
                          up_axis=scene.up_axis, meters_per_unit=_meters_per_unit(scene), parts=parts,
                          root_name=Path(source).stem, source=source, suffix=target_extension(args))


def _writes_angles(args, target: str) -> bool:
    return target != "-" and TARGETS[Path(target).suffix.lower()] == "json" and (args.angles is not None or bool(args.set))


def _angles_path(target: str) -> str:
    """Where a JSON hierarchy's angle set goes: beside it, as NAME.angles.json."""
    return str(Path(target).with_suffix("")) + ".angles.json"


def _source_parts(scene, args):
    """The meshes that travel with the skeleton: JSON link geometry (when the
    file has some), glTF and USD meshes with their skins."""
    import sys

    if scene.format == "json":
        if not scene.metadata.get("geometry"):
            return []
        from fkcore.geometry import parts_for

        return parts_for(scene, allow_external_assets=getattr(args, "allow_external_assets", False))
    if scene.format == "gltf":
        from fkcore.formats.gltf_meshes import mesh_parts
    else:
        from fkcore.formats.usd_meshes import mesh_parts
    parts, notes = mesh_parts(scene)
    for note in notes:
        sys.stderr.write(f"fk: note: {scene.source}: {note}\n")
    if any(p.morph_positions is not None for p in parts):
        sys.stderr.write(f"fk: note: {scene.source}: morph targets and blend shapes are not carried over\n")
    return parts


def _with(args, **changes):
    import argparse

    copy = argparse.Namespace(**vars(args))
    for key, value in changes.items():
        setattr(copy, key, value)
    return copy


def _meters_per_unit(scene) -> float:
    if "meters_per_unit" in scene.metadata:
        return float(scene.metadata["meters_per_unit"])
    return {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}.get(scene.length_unit or "m", 1.0)
