"""What a plot draws: bones coloured by chain, joint dots, root and end
effector rings, joint labels, traces, mesh silhouettes, the axis gizmo and
the scale bar, as strokes (``segments``, ``discs``, ``triangles``) on a
stroke sink and text items (x, y, string, size, rgb) in a list.

Chains are coloured with the colour-blind safe Okabe-Ito palette: left limbs
orange, right limbs blue, other branches from the rest of the palette, the
trunk in grey.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from ..arrays import median
from ..raster import BACKGROUND, text_width
from .labels import LABEL_SIZE, coincident_groups, label_spots, labelling_work
from .layout import View, camera

# Okabe-Ito: orange, sky blue, bluish green, yellow, blue, vermillion, purple; grey
ORANGE, SKY, GREEN, YELLOW, BLUE, VERMILLION, PURPLE = (
    (0.902, 0.624, 0.0), (0.337, 0.706, 0.914), (0.0, 0.620, 0.451), (0.941, 0.894, 0.259),
    (0.0, 0.447, 0.698), (0.835, 0.369, 0.0), (0.800, 0.475, 0.655))
GREY, DARK = (0.45, 0.45, 0.45), (0.15, 0.15, 0.15)
LIGHT_INK = (0.90, 0.90, 0.90)          # DARK's place on a dark background
OTHER_CHAINS = (GREEN, VERMILLION, PURPLE, SKY, YELLOW)
MESH_LIGHT, MESH_DARK = np.array((0.80, 0.84, 0.90)), np.array((0.45, 0.52, 0.62))


def chain_colors(skeleton) -> list[tuple]:
    """A colour per joint: left limbs orange, right limbs blue, the trunk grey,
    other branches from the rest of the palette."""
    colors: list = [None] * skeleton.n_joints
    next_other = itertools.cycle(OTHER_CHAINS)      # any number of branches: the palette repeats

    def side(name: str):
        n = name.rsplit("/", 1)[-1].lower()
        if n.startswith(("l_", "left", "l.")) or n.endswith(("_l", ".l", "left")) or "_l_" in n:
            return ORANGE
        if n.startswith(("r_", "right", "r.")) or n.endswith(("_r", ".r", "right")) or "_r_" in n:
            return BLUE
        return None

    named = [side(name) for name in skeleton.names]
    trunks = _trunks(skeleton, named)
    for j in range(skeleton.n_joints):
        p = int(skeleton.parents[j])
        if named[j] is not None:
            colors[j] = named[j]
        elif p < 0:
            colors[j] = GREY
        elif len(skeleton.children[p]) > 1 and colors[p] == GREY and trunks[p] != j:
            colors[j] = next(next_other)
        else:
            colors[j] = colors[p]
    return colors


def _trunks(skeleton, named) -> list:
    """Per joint, the child that continues its chain: of the children not
    named left or right (``named``: each joint's side colour or None), the
    one with the largest subtree (the first, on a tie); None for none. All
    subtree sizes in one pass, leaves up: asked child by child, a joint with
    20,000 children (a 600 kB BVH) took five minutes to colour."""
    n = skeleton.n_joints
    order = [j for j in range(n) if skeleton.parents[j] < 0]
    for j in order:                     # parents before children (grows as it goes)
        order.extend(skeleton.children[j])
    sizes = [1] * n
    for j in reversed(order):
        p = int(skeleton.parents[j])
        if p >= 0:
            sizes[p] += sizes[j]
    trunks = [None] * n
    for p in range(n):
        candidates = [k for k in skeleton.children[p] if named[k] is None]
        if candidates:
            trunks[p] = max(candidates, key=lambda k: (sizes[k], -k))
    return trunks


def bones_by_color(skeleton) -> list[tuple[tuple, np.ndarray]]:
    """[(colour, the joints whose bone to the parent has it)]."""
    colors = chain_colors(skeleton)
    groups: dict[tuple, list[int]] = {}
    for j in np.flatnonzero(skeleton.parents >= 0).tolist():
        groups.setdefault(tuple(colors[j]), []).append(j)
    return [(color, np.array(joints)) for color, joints in groups.items()]


def skeletons(canvas, texts, skeleton, colors, spec, px: np.ndarray, width: float, fade: float,
              marks: bool = True, joint_dots: bool = True, notes: list | None = None, avoid=None) -> None:
    """Skeletons at pixels px (N, J, 2): bones by chain colour (``colors``
    from ``bones_by_color``; a chain is one stroke: its bones merge), then,
    with ``marks``, joint dots (unless ``joint_dots`` is False), root and end
    effector rings and, with ``spec.labels``, labels (``notes`` gathers the
    footnotes of labels shared by many joints: see ``coincident_groups``);
    labels keep off ``avoid`` too, segments (a (S, 2), b (S, 2)) drawn
    beside the bones (the paths of --trace)."""
    parents = skeleton.parents
    for color, joints in colors:
        canvas.segments(px[:, parents[joints]].reshape(-1, 2), px[:, joints].reshape(-1, 2), width, color, fade)
    if not marks:
        return
    ends = sorted(skeleton.end_effectors())
    roots = [j for j in range(skeleton.n_joints) if parents[j] < 0]
    ring = 1.0 if joint_dots else 0.8           # smaller rings on crowded figures
    if joint_dots:
        canvas.discs(px.reshape(-1, 2), width * 1.1, spec.ink)
    canvas.discs(px[:, roots].reshape(-1, 2), width * 2.0 * ring, spec.ink)
    canvas.discs(px[:, roots].reshape(-1, 2), width * 1.0 * ring, BACKGROUND)    # a hole when transparent
    canvas.discs(px[:, ends].reshape(-1, 2), width * 1.7 * ring, spec.ink)
    canvas.discs(px[:, ends].reshape(-1, 2), width * 0.8 * ring, BACKGROUND)
    if spec.labels:
        # (quadratic in the joints: a thousand-joint sheet is refused, not labelled for minutes)
        extra = (np.zeros((0, 2)), np.zeros((0, 2))) if avoid is None else avoid
        canvas.work.labels.spend(len(px) * labelling_work(skeleton.n_joints,
                                                          int((parents >= 0).sum()) + len(extra[0])))
        names = [n.rsplit("/", 1)[-1] for n in skeleton.names]       # USD paths: the joint's own name
        for frame in px:
            bones = (np.concatenate([frame[parents[parents >= 0]], extra[0]]),
                     np.concatenate([frame[parents >= 0], extra[1]]))
            firsts, captions = coincident_groups(frame, names, width, notes)
            for (x, y), caption in zip(label_spots(frame[firsts], captions, width, (spec.width, spec.height), bones),
                                       captions):
                texts.append((x, y, caption, LABEL_SIZE, spec.ink))


def crowded(skeleton, px: np.ndarray, width: float) -> bool:
    """Whether bones on screen (px (N, J, 2)) are so short that a dot on every
    joint would merge the figure into a blob and hide the pose its bones show."""
    bones = np.flatnonzero(skeleton.parents >= 0)
    if not len(bones):
        return False
    lengths = np.linalg.norm(px[:, bones] - px[:, skeleton.parents[bones]], axis=-1)
    return median(lengths) < 6 * width


TRACE_MARKERS = ("dot", "cross", "plus", "bar")    # tell apart traces of one chain (one colour)
LEGEND_SIZE = 11                # pixels: legend text
LEGEND_ROW = 14                 # pixels between legend rows
LEGEND_SWATCH = 22              # pixels: a legend entry's sample line


def trace_styles(figure, trace) -> list[tuple[tuple, str]]:
    """(colour, marker) of each traced joint: its chain's colour, and the
    n-th marker of ``TRACE_MARKERS`` for the n-th traced joint of that colour."""
    if not trace:
        return []
    colors = chain_colors(figure)
    seen: dict[tuple, int] = {}
    styles = []
    for joint in trace:
        color = tuple(colors[joint])
        n = seen.get(color, 0)
        seen[color] = n + 1
        styles.append((color, TRACE_MARKERS[n % len(TRACE_MARKERS)]))
    return styles


def trace(canvas, path: np.ndarray, width: float, style) -> None:
    """Joint paths (..., F, 2) as polylines in ``style`` (colour, marker):
    markers every few dozen pixels along the path (congruent paths, one per
    leading index, get theirs at the same places)."""
    color, marker = style
    if path.shape[-2] < 2:
        return
    line = max(1.5, width * 0.6)
    canvas.segments(path[..., :-1, :].reshape(-1, 2), path[..., 1:, :].reshape(-1, 2), line, color)
    paths = path.reshape(-1, path.shape[-2], 2)
    steps = np.linalg.norm(np.diff(paths[0], axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    if not np.isfinite(along[-1]) or along[-1] <= 0:
        return
    count = int(min(24, max(2, along[-1] // 48)))
    at = np.interp(np.linspace(0, along[-1], count), along, np.arange(len(along)))
    k = np.minimum(at.astype(np.int64), len(along) - 2)
    t = (at - k)[None, :, None]
    spots = (paths[:, k] + (paths[:, k + 1] - paths[:, k]) * t).reshape(-1, 2)
    draw_marker(canvas, spots, marker, line * 1.8, color)


def draw_marker(canvas, spots: np.ndarray, marker: str, r: float, color) -> None:
    """Markers of half-size ``r`` pixels at spots (N, 2)."""
    if marker == "dot":
        canvas.discs(spots, r, color)
        return
    arms = {"cross": [(1, 1), (1, -1)], "plus": [(1, 0), (0, 1)], "bar": [(0, 1)]}[marker]
    w = max(1.5, r * 0.55)
    for dx, dy in arms:
        d = np.array([dx, dy], dtype=float) * r * (0.8 if dx and dy else 1.1)
        canvas.segments(spots - d, spots + d, w, color)


def legend_width(entries) -> float:
    """Pixels a legend of ``entries`` [(label, colour, opacity, marker)] takes across."""
    if not entries:
        return 0.0
    return LEGEND_SWATCH + 6 + max(text_width(label, LEGEND_SIZE) for label, *_ in entries)


def legend(canvas, texts, entries, origin, width: float, ink=DARK) -> None:
    """A column of entries [(label, colour, opacity, marker or None)], each a
    short sample line (with its marker) and its label in ``ink``; ``origin``
    the first row's top left pixel."""
    x, y = origin
    line = max(1.5, width * 0.6)
    for i, (label, color, opacity, marker) in enumerate(entries):
        mid = y + i * LEGEND_ROW + LEGEND_ROW / 2
        a, b = np.array([[x + 2, mid]]), np.array([[x + LEGEND_SWATCH - 2, mid]])
        canvas.segments(a, b, width if marker is None else line, color, opacity)
        if marker is not None:
            draw_marker(canvas, (a + b) / 2, marker, line * 1.8, color)
        texts.append((x + LEGEND_SWATCH + 6, mid + LEGEND_SIZE * 0.35, label, LEGEND_SIZE, ink))


def silhouette(canvas, vertices, triangles, view: View):
    """Flat-shaded triangles, far ones first (a painter's order), shaded by
    how squarely they face the camera. vertices (V, 3), triangles (T, 3)."""
    toward = view.toward
    px, depth = view.pixels(vertices), view.depth(vertices)
    tri = np.asarray(triangles)
    if not len(tri):
        return
    a, b, c = vertices[tri[:, 0]], vertices[tri[:, 1]], vertices[tri[:, 2]]
    normal = np.cross(b - a, c - a)
    length = np.linalg.norm(normal, axis=1)
    facing = np.abs(normal @ toward) / np.where(length > 0, length, 1.0)
    order = np.argsort(depth[tri].mean(axis=1), kind="stable")
    shades = MESH_DARK + (MESH_LIGHT - MESH_DARK) * facing[:, None]
    canvas.triangles(px[tri][order], shades[order])


def gizmo(canvas, texts, spec, az, el, origin):
    """The world axes as seen in this view, each labelled at its tip; the
    origin moves in from the image's edges as far as the labels need."""
    right, img_up, _ = camera(az, el, spec.up)
    arrows = [(np.array([right[axis], -img_up[axis]]) * 24, color, name)
              for axis, color, name in ((0, VERMILLION, "x"), (1, GREEN, "y"), (2, BLUE, "z"))]
    # label baselines (x, y), relative to the origin: at the tip; an axis seen end-on, off the
    # origin on the side no other axis takes (the corner where they meet stays clear)
    seen = [v / np.linalg.norm(v) for v, _, _ in arrows if np.linalg.norm(v) >= 2]
    away = -np.sum(seen, axis=0) if seen else np.zeros(2)
    away = away / np.linalg.norm(away) if np.linalg.norm(away) > 1e-6 else np.array([-0.7071, 0.7071])
    end_on = (away[0] * 11 - 3, away[1] * 11 + 4)
    spots = [end_on if np.linalg.norm(v) < 2 else (v[0] * 1.25 - 3, v[1] * 1.25 + 4) for v, _, _ in arrows]
    xs, ys = [x for x, _ in spots], [y for _, y in spots]
    o = np.array(origin, dtype=float)
    o[0] = min(max(o[0], 4 - min(xs)), spec.width - 10 - max(xs))           # a label is about 6 pixels wide
    o[1] = min(max(o[1], 12 - min(ys)), spec.height - 4 - max(ys))          # ... and 9 tall above its baseline
    for (v, color, name), (x, y) in zip(arrows, spots):
        if np.linalg.norm(v) >= 2:
            canvas.segments(o[None], (o + v)[None], 2.0, color)
        texts.append((o[0] + x, o[1] + y, name, 11, color))


def scale_bar(canvas, texts, spec, scale, span, end):
    """A bar ``nice_length(span)`` long in world units (``scale`` pixels
    each), ending at pixel ``end``, labelled with its length and unit."""
    length = nice_length(span)
    pixels = length * scale
    e = np.array(end, dtype=float)
    s = e - [pixels, 0]
    canvas.segments(s[None], e[None], 2.0, spec.ink)
    for p in (s, e):
        canvas.segments((p - [0, 5])[None], (p + [0, 5])[None], 2.0, spec.ink)
    unit = f" {unit_name(spec.unit, length)}" if spec.unit else ""
    text = f"{length:g}{unit}"
    # left-aligned on the bar, unless that would run off the image
    x = min(s[0], spec.width - 4 - text_width(text, 11))
    texts.append((x, s[1] - 9, text, 11, spec.ink))


IRREGULAR_PLURALS = {"foot": "feet", "inch": "inches"}


def unit_name(unit: str, length: float) -> str:
    """The unit as written after ``length``: a word in the plural unless the
    length is 1 ("2 units", "0.5 units", "1 unit"); symbols as they are
    ("2 m", "5 cm")."""
    word = unit.lower()
    if length == 1 or len(unit) < 3 or not unit.isalpha() or not unit.islower() or word.endswith("s"):
        return unit
    return IRREGULAR_PLURALS.get(word, unit + "s")


def nice_length(span: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) near a fifth of ``span``."""
    if span <= 0:
        return 1.0
    raw = span / 5
    power = 10 ** math.floor(math.log10(raw))
    return min((m * power for m in (1, 2, 5, 10)), key=lambda v: abs(v - raw))
