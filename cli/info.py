"""Describe a hierarchy: the joint tree (as the tutorial's Fig.8 draws it),
the joint count, every joint's channels and values, roots and end effectors.

It prints to stdout (fk info writes no files). A batch (several files,
--from-list, --glob) prints the trees one after another, a blank line apart;
with --format json one JSON array of the documents, each with "file" first;
with --format jsonl one compact line per file.

examples:
  fk info samples/humanoid/humanoid.json
  fk info samples/arm4/arm4.json --json | jq '.end_effectors'
  fk info samples/gltf/*/glTF-Embedded/*.gltf --format jsonl | jq -c '[.file, .n_joints]'
"""

from __future__ import annotations

import argparse

from . import common

FORMATS = ("text", "json", "jsonl")


def count(n: int, noun: str, plural: str | None = None) -> str:
    """'1 joint', '19 joints': the numbers plain (no thousands separators),
    as fk info has always printed them for scripts that read the text."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"

# Levels of the tree drawn with their own indentation; deeper joints are
# drawn at this indentation with their level number.
MAX_DRAWN_DEPTH = 32


def add_arguments(parser) -> None:
    common.add_hierarchy(parser)
    for action in parser._actions:
        if action.dest == "hierarchy" and action.help:
            # fk info prints to stdout only: it has no -o to put {stem} in
            action.help = action.help.replace(", with {stem} in -o", ", printed one after another")
    parser.add_argument("--format", choices=FORMATS, action=_Format, default=None,
                        help="text: the joint tree (default); json: one indented JSON document (one array of them "
                             "for a batch, each with \"file\"); jsonl: the same document on one compact line "
                             "(one line per file for a batch)")
    parser.add_argument("--json", action=_Json, help="the same as --format json")


class _Format(argparse.Action):
    """--format; it must agree with --json when both are given."""

    def __call__(self, parser, namespace, value, option_string=None):
        if getattr(namespace, "json", False) and value != "json":
            raise argparse.ArgumentError(self, f"'{value}' contradicts --json (which is --format json)")
        namespace.format = value
        namespace.json = value == "json"


class _Json(argparse.Action):
    """--json: --format json (``args.json`` and ``args.format`` both say so)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=False, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if getattr(namespace, "format", None) not in (None, "json"):
            raise argparse.ArgumentError(self, f"contradicts --format {namespace.format} (--json is --format json)")
        namespace.format = "json"
        namespace.json = True


def run(args) -> int:
    import sys

    from fkcore.formats import describe as format_sections

    fmt = args.format or ("json" if args.json else "text")
    scene = common.load_scene(args)
    sections = format_sections(scene)
    if fmt == "text":
        sys.stdout.write(render_tree(scene) + render_sections(sections))
        return 0
    import orjson

    doc = {**describe(scene), **sections}
    option = orjson.OPT_INDENT_2 if fmt == "json" else 0
    sys.stdout.buffer.write(orjson.dumps(doc, option=option) + b"\n")
    return 0


def describe(scene) -> dict:
    """The hierarchy as a JSON-ready dict (the shape ``--format json`` prints)."""
    sk = scene.skeleton
    labels = sk.value_labels()
    joints = []
    for j, name in enumerate(sk.names):
        ch = sk.channels[j]
        start = int(sk.value_start[j])
        rot = ch.rotate if not isinstance(ch.rotate, tuple) else list(ch.rotate)
        move = ch.translate if not isinstance(ch.translate, tuple) else list(ch.translate)
        joints.append({
            "name": name,
            "parent": sk.names[sk.parents[j]] if sk.parents[j] >= 0 else None,
            "children": [sk.names[k] for k in sk.children[j]],
            "offset": [float(v) + 0.0 for v in sk.rest_local[j, 3, :3]],
            "rotate": rot,
            "translate": move,
            "values": list(labels[start:start + ch.count]),
            "value_names": list(ch.value_names()),
        })
    return {
        "source": scene.source,
        "format": scene.format,
        "name": scene.name,
        "length_unit": scene.length_unit,
        "up": scene.up_axis,
        "n_joints": sk.n_joints,
        "n_values": sk.n_values,
        "roots": [sk.names[j] for j in sk.roots],
        "end_effectors": [sk.names[j] for j in sk.end_effectors()],
        "joints": joints,
    }


def render_tree(scene) -> str:
    sk = scene.skeleton
    ends = set(sk.end_effectors())
    unit = scene.length_unit or "unit not stated"
    lines = [
        f"{scene.source}: {scene.name + ', ' if scene.name else ''}{count(sk.n_joints, 'joint')}, "
        f"{count(sk.n_values, 'value')}, {count(len(sk.roots), 'root')}, "
        f"{count(len(ends), 'end effector')} (lengths: {unit}; up: {scene.up_axis})",
    ]

    def label(j: int) -> str:
        ch = sk.channels[j]
        offset = ", ".join(f"{float(v) + 0.0:g}" for v in sk.rest_local[j, 3, :3])
        parts = [sk.names[j], f"[{ch.describe()}]", f"offset ({offset})"]
        if not sk.rest_is_translation[j]:
            parts.append("rest-rotated")
        if sk.parents[j] < 0:
            parts.append("(root)")
        if j in ends:
            parts.append("(end effector)")
        return "  ".join(parts)

    # Iterative walk: deep chains must not hit Python's recursion limit.
    # Indentation grows only to MAX_DRAWN_DEPTH levels (a 20,000-joint chain
    # drawn in full would print gigabytes); deeper lines say their level.
    pending = [(r, "", "", 0) for r in reversed(sk.roots)]
    while pending:
        j, lead, branch, depth = pending.pop()
        level = f"[level {depth}] " if depth > MAX_DRAWN_DEPTH else ""
        lines.append(f"{lead}{branch}{level}{label(j)}")
        kids = sk.children[j]
        if sk.parents[j] < 0:
            child_lead = ""
        elif depth >= MAX_DRAWN_DEPTH:
            child_lead = lead
        else:
            child_lead = lead + ("    " if branch == "└── " else "│   ")
        for i, k in reversed(list(enumerate(kids))):
            last = i == len(kids) - 1
            pending.append((k, child_lead, "└── " if last else "├── ", depth + 1))
    return "\n".join(lines) + "\n"


def render_sections(sections: dict) -> str:
    """The format's own sections (glTF: scenes, skins, meshes, animations) as text."""
    lines = []
    if sections.get("scenes"):
        lines.append("scenes:")
        for s in sections["scenes"]:
            mark = "  (chosen)" if s["chosen"] else ""
            lines.append(f"  {s['index']}: {s['name'] or '(unnamed)'}, root nodes {s['root_nodes']}{mark}")
    if "skins" in sections:
        lines.append(f"skins: {len(sections['skins'])}")
        for s in sections["skins"]:
            ibm = "" if s["inverse_bind_matrices"] else ", no inverseBindMatrices (identity)"
            lines.append(f"  {s['index']}: {s['name'] or '(unnamed)'}, {count(s['joints'], 'joint')}, root {s['root']}{ibm}")
    if "meshes" in sections:
        lines.append(f"meshes: {len(sections['meshes'])}")
        for m in sections["meshes"]:
            verts = sum(p["vertices"] for p in m["primitives"])
            kind = "skinned" if m["skinned"] else "rigid"
            morph = sum(p["morph_targets"] for p in m["primitives"])
            extra = f", {count(morph, 'morph target')}" if morph else ""
            lines.append(f"  {m['index']}: {m['name'] or '(unnamed)'}, {kind}, {count(len(m['primitives']), 'primitive')}, "
                         f"{count(verts, 'vertex', 'vertices')}{extra}, on {', '.join(m['nodes']) or 'no node of this scene'}")
    if "animations" in sections:
        lines.append(f"animations: {len(sections['animations'])}")
        for a in sections["animations"]:
            lines.append(f"  {a['index']}: {a['name']}, {count(a['channels'], 'channel')} on {count(a['joints'], 'joint')}, "
                         f"{a['start']:g} to {a['end']:g} s ({a['duration']:g} s)")
    if "skeletons" in sections:
        lines.append(f"skeletons: {len(sections['skeletons'])}")
        for s in sections["skeletons"]:
            lines.append(f"  {s['path']}, {count(s['joints'], 'joint')}{'  (chosen)' if s['chosen'] else ''}")
    if "skel_animations" in sections:
        lines.append(f"animations: {len(sections['skel_animations'])} "
                     f"({sections['time_codes_per_second']:g} time codes per second)")
        for a in sections["skel_animations"]:
            lines.append(f"  {a['path']}, {count(a['joints'], 'joint')}, {', '.join(a['channels']) or 'no channels'}, "
                         f"time codes {a['start']:g} to {a['end']:g}")
    if "skinned_meshes" in sections:
        lines.append(f"skinned meshes: {len(sections['skinned_meshes'])}")
        for m in sections["skinned_meshes"]:
            shapes = f", {count(m['blend_shapes'], 'blend shape')}" if m["blend_shapes"] else ""
            lines.append(f"  {m['path']}: {count(m['points'], 'point')}, "
                         f"{count(m['influences_per_point'], 'influence')} per point "
                         f"({m['interpolation']}), {m['skinning_method']}{shapes}, skeleton {m['skeleton']}")
    for note in sections.get("ignored", []):
        lines.append(f"note: ignored {note}")
    return "".join(line + "\n" for line in lines)
