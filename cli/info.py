"""Describe a hierarchy: the joint tree (as the tutorial's Fig.8 draws it),
the joint count, every joint's channels and values, roots and end effectors.

examples:
  fk info samples/humanoid/humanoid.json
  fk info samples/arm4/arm4.json --json | jq '.end_effectors'
"""

from __future__ import annotations

from . import common

# Levels of the tree drawn with their own indentation; deeper joints are
# drawn at this indentation with their level number.
MAX_DRAWN_DEPTH = 32


def add_arguments(parser) -> None:
    common.add_hierarchy(parser)
    parser.add_argument("--json", action="store_true", help="machine-readable JSON instead of the tree")


def run(args) -> int:
    import sys

    from fkcore.formats import describe as format_sections

    scene = common.load_scene(args)
    sections = format_sections(scene)
    if args.json:
        import orjson

        doc = {**describe(scene), **sections}
        sys.stdout.buffer.write(orjson.dumps(doc, option=orjson.OPT_INDENT_2) + b"\n")
    else:
        sys.stdout.write(render_tree(scene) + render_sections(sections))
    return 0


def describe(scene) -> dict:
    """The hierarchy as a JSON-ready dict (the shape ``--json`` prints)."""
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
        f"{scene.source}: {scene.name + ', ' if scene.name else ''}{sk.n_joints} joints, "
        f"{sk.n_values} values, {len(sk.roots)} root{'s' if len(sk.roots) != 1 else ''}, "
        f"{len(ends)} end effector{'s' if len(ends) != 1 else ''} (lengths: {unit}; up: {scene.up_axis})",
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
            lines.append(f"  {s['index']}: {s['name'] or '(unnamed)'}, {s['joints']} joints, root {s['root']}{ibm}")
    if "meshes" in sections:
        lines.append(f"meshes: {len(sections['meshes'])}")
        for m in sections["meshes"]:
            verts = sum(p["vertices"] for p in m["primitives"])
            kind = "skinned" if m["skinned"] else "rigid"
            morph = sum(p["morph_targets"] for p in m["primitives"])
            extra = f", {morph} morph targets" if morph else ""
            lines.append(f"  {m['index']}: {m['name'] or '(unnamed)'}, {kind}, {len(m['primitives'])} "
                         f"primitive(s), {verts} vertices{extra}, on {', '.join(m['nodes']) or 'no node of this scene'}")
    if "animations" in sections:
        lines.append(f"animations: {len(sections['animations'])}")
        for a in sections["animations"]:
            lines.append(f"  {a['index']}: {a['name']}, {a['channels']} channels on {a['joints']} joints, "
                         f"{a['start']:g} to {a['end']:g} s ({a['duration']:g} s)")
    if "skeletons" in sections:
        lines.append(f"skeletons: {len(sections['skeletons'])}")
        for s in sections["skeletons"]:
            lines.append(f"  {s['path']}, {s['joints']} joints{'  (chosen)' if s['chosen'] else ''}")
    if "skel_animations" in sections:
        lines.append(f"animations: {len(sections['skel_animations'])} "
                     f"({sections['time_codes_per_second']:g} time codes per second)")
        for a in sections["skel_animations"]:
            lines.append(f"  {a['path']}, {a['joints']} joints, {', '.join(a['channels']) or 'no channels'}, "
                         f"time codes {a['start']:g} to {a['end']:g}")
    if "skinned_meshes" in sections:
        lines.append(f"skinned meshes: {len(sections['skinned_meshes'])}")
        for m in sections["skinned_meshes"]:
            shapes = f", {m['blend_shapes']} blend shapes" if m["blend_shapes"] else ""
            lines.append(f"  {m['path']}: {m['points']} points, {m['influences_per_point']} influences per point "
                         f"({m['interpolation']}), {m['skinning_method']}{shapes}, skeleton {m['skeleton']}")
    for note in sections.get("ignored", []):
        lines.append(f"note: ignored {note}")
    return "".join(line + "\n" for line in lines)
