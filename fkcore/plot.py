"""Skeleton plots drawn with ``fkcore.raster``, written with ``fkcore.images``.

Orthographic views of joint world positions: bones as anti-aliased lines,
joints as dots, roots as larger dots with a ring, end effectors as rings;
chains coloured with the colour-blind safe Okabe-Ito palette (left limbs
orange, right limbs blue, others from the rest of the palette, the trunk in
grey). Each panel has a title, an axis gizmo and a scale bar in the
hierarchy's length unit (a contact sheet shares one of each, as its panels
share one scale). Nothing depends on a display or a GPU, and the same input
gives the same bytes.

Views are (azimuth, elevation) in degrees about the scene's up axis, from
the front: front (0, 0), side (90, 0), top (0, 90), iso (45, 30); x, y, z are
the views along those axes.
"""

from __future__ import annotations

import math

import numpy as np

from .images import write_frames, write_png  # noqa: F401 (a plot's writers)
from .raster import BACKGROUND, Canvas, text_width

# Okabe-Ito: orange, sky blue, bluish green, yellow, blue, vermillion, purple; grey
ORANGE, SKY, GREEN, YELLOW, BLUE, VERMILLION, PURPLE = (
    (0.902, 0.624, 0.0), (0.337, 0.706, 0.914), (0.0, 0.620, 0.451), (0.941, 0.894, 0.259),
    (0.0, 0.447, 0.698), (0.835, 0.369, 0.0), (0.800, 0.475, 0.655))
GREY, DARK = (0.45, 0.45, 0.45), (0.15, 0.15, 0.15)
OTHER_CHAINS = (GREEN, VERMILLION, PURPLE, SKY, YELLOW)
SHEET_TITLE = 26                # pixels above a contact sheet's panels, for the title
SHEET_STRIP = 48                # pixels below a contact sheet's panels
SMALL_PANEL = 160               # pixels: contact-sheet panels below this are "small"
LABEL_SIZE = 11                 # pixels: joint labels (--labels)
NAMED_VIEWS = {"front": (0.0, 0.0), "side": (90.0, 0.0), "top": (0.0, 90.0), "iso": (45.0, 30.0)}


def parse_views(text: str, up: str) -> list[tuple[str, float, float]]:
    """[(label, azimuth, elevation)] from "front,side,top" or "30,15" items."""
    from .errors import InputError

    views, items = [], [t.strip() for t in text.split(",") if t.strip()]
    i = 0
    while i < len(items):
        item = items[i].lower()
        if item in NAMED_VIEWS:
            views.append((item, *NAMED_VIEWS[item]))
        elif item in ("x", "y", "z"):
            views.append((f"along {item}",) + _axis_view(item, up))
        else:
            try:
                az, el = float(items[i]), float(items[i + 1])
            except (ValueError, IndexError):
                raise InputError(f"unknown view {items[i]!r} (front, side, top, iso, x, y, z, or AZIMUTH,ELEVATION)",
                                 "--view") from None
            if not (math.isfinite(az) and math.isfinite(el)):
                raise InputError(f"azimuth and elevation must be finite degrees, got {items[i]},{items[i + 1]}",
                                 "--view")
            views.append((f"az {az:g} el {el:g}", az, el))
            i += 1
        i += 1
    if not views:
        raise InputError("no view given", "--view")
    return views


def _axis_view(axis: str, up: str):
    """(azimuth, elevation) that looks along a world axis toward the origin."""
    if axis == up:
        return 0.0, 90.0
    canon = _canonical_from_world(up)
    d = canon @ np.eye(3)["xyz".index(axis)]
    return math.degrees(math.atan2(d[0], d[2])), math.degrees(math.asin(max(-1.0, min(1.0, d[1]))))


def _canonical_from_world(up: str) -> np.ndarray:
    """3x3 taking world coordinates to a Y-up frame whose front camera sits on +Z."""
    if up == "z":      # Z up, the front camera on -Y (as in most Z-up tools)
        return np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float).T
    if up == "x":
        return np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], dtype=float).T
    return np.eye(3)


def camera(azimuth: float, elevation: float, up: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-space (right, image up, toward camera) unit vectors of a view."""
    az, el = math.radians(azimuth), math.radians(elevation)
    d = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    right = np.array([math.cos(az), 0.0, -math.sin(az)])
    # d x right, written out: np.cross takes tens of microseconds for one pair
    img_up = np.array([d[1] * right[2] - d[2] * right[1], d[2] * right[0] - d[0] * right[2],
                       d[0] * right[1] - d[1] * right[0]])
    to_world = _canonical_from_world(up).T
    return right @ to_world.T, img_up @ to_world.T, d @ to_world.T


def chain_colors(skeleton) -> list[tuple]:
    """A colour per joint: left limbs orange, right limbs blue, the trunk grey,
    other branches from the rest of the palette."""
    colors: list = [None] * skeleton.n_joints
    import itertools

    next_other = itertools.cycle(OTHER_CHAINS)      # any number of branches: the palette repeats

    def side(name: str):
        n = name.rsplit("/", 1)[-1].lower()
        if n.startswith(("l_", "left", "l.")) or n.endswith(("_l", ".l", "left")) or "_l_" in n:
            return ORANGE
        if n.startswith(("r_", "right", "r.")) or n.endswith(("_r", ".r", "right")) or "_r_" in n:
            return BLUE
        return None

    for j in range(skeleton.n_joints):
        named = side(skeleton.names[j])
        p = int(skeleton.parents[j])
        if named is not None:
            colors[j] = named
        elif p < 0:
            colors[j] = GREY
        elif len(skeleton.children[p]) > 1 and colors[p] == GREY and not _is_trunk(skeleton, j, side):
            colors[j] = next(next_other)
        else:
            colors[j] = colors[p]
    return colors


def _is_trunk(skeleton, j: int, side) -> bool:
    """The child that continues the parent's chain: of the children not named
    left or right, the one with the largest subtree (the first, on a tie)."""
    p = int(skeleton.parents[j])
    candidates = [k for k in skeleton.children[p] if side(skeleton.names[k]) is None]
    sizes = {k: _subtree_size(skeleton, k) for k in candidates}
    return bool(sizes) and max(sizes, key=lambda k: (sizes[k], -k)) == j


def _subtree_size(skeleton, j: int) -> int:
    count, pending = 0, [j]
    while pending:
        k = pending.pop()
        count += 1
        pending.extend(skeleton.children[k])
    return count


def nice_length(span: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) near a fifth of ``span``."""
    if span <= 0:
        return 1.0
    raw = span / 5
    power = 10 ** math.floor(math.log10(raw))
    return min((m * power for m in (1, 2, 5, 10)), key=lambda v: abs(v - raw))


class PlotSpec:
    def __init__(self, width=1024, height=768, views=(("front", 0.0, 0.0),), up="y", background=(1.0, 1.0, 1.0),
                 transparent=False, labels=False, grid=False, trace=(), onion=8, title="", unit=None):
        self.width, self.height = width, height
        self.views, self.up = list(views), up
        self.background, self.transparent = background, transparent
        self.labels, self.grid, self.trace, self.onion = labels, grid, list(trace), onion
        self.title, self.unit = title, unit


def render(skeleton, positions: np.ndarray, spec: PlotSpec, frame_labels=None, only_frame=None,
           meshes=None) -> np.ndarray:
    """The plot as (H, W, 3) 8-bit RGB pixels ((H, W, 4) RGBA, straight
    alpha, when ``spec.transparent``), texts drawn on.

    positions : (F, J, 3) joint world positions. ``only_frame`` draws that
    frame alone, fitted to all frames (an animation's frame: the camera holds
    still). ``meshes`` : per frame, a list of (vertices (V, 3), triangles)
    drawn as flat-shaded silhouettes behind the skeleton.
    """
    image = Canvas(spec.width, spec.height, spec.background, spec.transparent)
    canvas = _Batch(image)           # panels do not overlap: their strokes are drawn together
    texts: list = []
    colors = _bones_by_color(skeleton)
    n_frames = positions.shape[0]
    frame_labels = frame_labels or [f"frame {f}" for f in range(n_frames)]
    title = spec.title
    if spec.grid and n_frames > 1:
        cols = int(math.ceil(math.sqrt(n_frames * spec.width / spec.height)))
        rows = int(math.ceil(n_frames / cols))
        label, az, el = spec.views[0]
        # the title above the panels, the sheet's one gizmo and scale bar in a strip below
        pw, ph = spec.width / cols, (spec.height - SHEET_TITLE - SHEET_STRIP) / rows
        # Small panels get a small caption.
        small = min(pw, ph) < SMALL_PANEL
        caption_size, caption_band = (11, 16.0) if small else (13, 34.0)
        fit = _fit(positions, range(n_frames), spec, az, el, pw, ph, meshes, top=caption_band)   # one scale for all
        r, c = np.divmod(np.arange(n_frames), cols)
        x0, y0 = c * pw, SHEET_TITLE + r * ph
        basis = camera(az, el, spec.up)
        view = _View(basis, fit, x0 + pw / 2, y0 + caption_band / 2 + ph / 2)
        for f in range(n_frames if meshes else 0):    # each panel's mesh behind its skeleton
            panel = _View(basis, fit, view.ox[f], view.oy[f])
            for vertices, triangles in meshes[f]:
                _silhouette(canvas, vertices, triangles, panel)
        width = _stroke_width(pw, ph)
        px = view.pixels(positions)
        _skeletons(canvas, texts, skeleton, colors, spec, px, width, 1.0, joint_dots=not _crowded(skeleton, px, width))
        for i, joint in enumerate(spec.trace):       # every panel shows the whole path
            path = view.pixels(np.broadcast_to(positions[:, joint], (n_frames,) + positions[:, joint].shape))
            _trace(canvas, path, width, i)
        for f in range(n_frames):
            texts.append((x0[f] + 4, y0[f] + caption_size + 2, frame_labels[f], caption_size, DARK))
        _gizmo(canvas, texts, spec, az, el, (34, spec.height - 18))
        # a bar about half a figure long: a fifth would be a few pixels here
        _scale_bar(canvas, texts, spec, fit[0], fit[3] * 2.5, (spec.width - 20, spec.height - 18))
        title = f"{title}   {label}" if title else label
    else:
        shown = [only_frame] if only_frame is not None else _onion_frames(n_frames, spec.onion)
        pw = spec.width / len(spec.views)
        for v, (label, az, el) in enumerate(spec.views):
            fit = _fit(positions, range(n_frames), spec, az, el, pw, spec.height, meshes) \
                if only_frame is not None or meshes else None
            text = frame_labels[shown[-1]] if len(shown) == 1 else f"{frame_labels[shown[0]]} .. {frame_labels[shown[-1]]}"
            _panel(canvas, texts, skeleton, positions, colors, spec, shown, (v * pw, 0.0, pw, float(spec.height)),
                   az, el, f"{label}   {text}", fit, meshes)
    if title:
        texts.append((8, 20, title, 15, DARK))
    canvas.flush()
    image.texts(texts)
    return image.image8()


def _bones_by_color(skeleton) -> list[tuple[tuple, np.ndarray]]:
    """[(colour, the joints whose bone to the parent has it)]."""
    colors = chain_colors(skeleton)
    groups: dict[tuple, list[int]] = {}
    for j in np.flatnonzero(skeleton.parents >= 0).tolist():
        groups.setdefault(tuple(colors[j]), []).append(j)
    return [(color, np.array(joints)) for color, joints in groups.items()]


class _Batch:
    """Strokes gathered by style (kind, size, colour, opacity) and drawn once
    per style, in the order styles first appear. Only for panels that do not
    overlap: a contact sheet of a hundred panels is then a handful of
    vectorised draw calls instead of a thousand."""

    def __init__(self, canvas: Canvas):
        self.canvas = canvas
        self.calls: dict[tuple, list] = {}

    def segments(self, a, b, width: float, color, opacity: float = 1.0) -> None:
        """Thick segments a (N, 2) -> b (N, 2) of one colour."""
        key = ("capsules", width / 2, tuple(float(c) for c in color), opacity)
        self.calls.setdefault(key, []).append((np.asarray(a, dtype=np.float64).reshape(-1, 2),
                                               np.asarray(b, dtype=np.float64).reshape(-1, 2)))

    def discs(self, centres, radius: float, color, opacity: float = 1.0) -> None:
        key = ("discs", radius, color if color is BACKGROUND else tuple(float(c) for c in color), opacity)
        self.calls.setdefault(key, []).append(np.asarray(centres, dtype=np.float64).reshape(-1, 2))

    def triangles(self, points, shades) -> None:
        self.canvas.triangles(points, shades)      # a silhouette goes behind its panel's strokes

    def flush(self) -> None:
        calls = []
        for (kind, size, color, opacity), parts in self.calls.items():
            if kind == "capsules":
                calls.append((kind, np.concatenate([a for a, _ in parts]), np.concatenate([b for _, b in parts]),
                              size, color, opacity))
            else:
                calls.append((kind, np.concatenate(parts), size, color, opacity))
        self.canvas.strokes(calls)
        self.calls.clear()


def _onion_frames(n_frames: int, onion: int) -> list[int]:
    if n_frames <= max(1, onion):
        return list(range(n_frames))
    return sorted({int(round(v)) for v in np.linspace(0, n_frames - 1, onion)})


class _View:
    """Projection of world points to pixels: a camera basis, a fit (scale
    and centre) and the pixel each panel's centre is at (scalars, or one per
    leading index of the points)."""

    def __init__(self, basis, fit, ox, oy):
        self.right, self.up, self.toward = basis
        self.scale, self.cx, self.cy = fit[:3]
        self.ox, self.oy = np.asarray(ox, dtype=np.float64), np.asarray(oy, dtype=np.float64)

    def pixels(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world points to (..., 2) pixels; for per-panel centres,
        points are (panels, n, 3)."""
        x, y = points @ self.right, points @ self.up
        ox = self.ox.reshape(self.ox.shape + (1,) * (x.ndim - self.ox.ndim))
        oy = self.oy.reshape(self.oy.shape + (1,) * (y.ndim - self.oy.ndim))
        return np.stack([ox + (x - self.cx) * self.scale, oy - (y - self.cy) * self.scale], axis=-1)

    def depth(self, points: np.ndarray) -> np.ndarray:
        return points @ self.toward


def _stroke_width(pw: float, ph: float) -> float:
    return max(2.0, min(pw, ph) / 160)


def _skeletons(canvas, texts, skeleton, colors, spec, px: np.ndarray, width: float, fade: float,
               marks: bool = True, joint_dots: bool = True) -> None:
    """Skeletons at pixels px (N, J, 2): bones by chain colour (a chain is one
    stroke: its bones merge), then, with ``marks``, joint dots (unless
    ``joint_dots`` is False), root and end effector rings and labels."""
    parents = skeleton.parents
    for color, joints in colors:
        canvas.segments(px[:, parents[joints]].reshape(-1, 2), px[:, joints].reshape(-1, 2), width, color, fade)
    if not marks:
        return
    ends = sorted(skeleton.end_effectors())
    roots = [j for j in range(skeleton.n_joints) if parents[j] < 0]
    ring = 1.0 if joint_dots else 0.8           # smaller rings on crowded figures
    if joint_dots:
        canvas.discs(px.reshape(-1, 2), width * 1.1, DARK)
    canvas.discs(px[:, roots].reshape(-1, 2), width * 2.0 * ring, DARK)
    canvas.discs(px[:, roots].reshape(-1, 2), width * 1.0 * ring, BACKGROUND)    # a hole when transparent
    canvas.discs(px[:, ends].reshape(-1, 2), width * 1.7 * ring, DARK)
    canvas.discs(px[:, ends].reshape(-1, 2), width * 0.8 * ring, BACKGROUND)
    if spec.labels:
        names = [n.rsplit("/", 1)[-1] for n in skeleton.names]       # USD paths: the joint's own name
        for frame in px:
            bones = frame[parents[parents >= 0]], frame[parents >= 0]
            firsts, captions = _coincident(frame, names, width)
            for (x, y), caption in zip(_label_spots(frame[firsts], captions, width, (spec.width, spec.height), bones),
                                       captions):
                texts.append((x, y, caption, LABEL_SIZE, DARK))


def _coincident(points: np.ndarray, names: list[str], width: float):
    """Joints that fall on one spot in this view (a side view puts left and
    right limbs on each other) share one label: [first joint of each group],
    ["l_hip, r_hip", "l_shoulder, r_shoulder +3", ...]."""
    firsts, groups = [], []
    for j, point in enumerate(points):
        for g, k in enumerate(firsts):
            if np.hypot(*(point - points[k])) < width * 1.5:
                groups[g].append(names[j])
                break
        else:
            firsts.append(j)
            groups.append([names[j]])
    captions = [", ".join(g) if len(g) <= 2 else f"{g[0]}, {g[1]} +{len(g) - 2}" for g in groups]
    return firsts, captions


def _label_spots(points: np.ndarray, names: list[str], width: float, size, bones) -> list[tuple[float, float]]:
    """Where each joint's label starts (its baseline's left end): at the first
    of eight spots around the joint (right, left, the diagonals, above, below) that
    overlaps no label placed before it, no joint, no bone (bones (a, b),
    sampled) and the image's edge, else at the spot that overlaps them
    least. Mirrored limbs in a front view put their joints side by side;
    labels at a fixed offset would run together."""
    ascent, descent = LABEL_SIZE * 0.75, LABEL_SIZE * 0.25
    gap = width * 1.6 + 2
    r = width * 1.2
    joints = np.column_stack([points - r, points + r])                     # (J, 4) boxes: x0, y0, x1, y1
    a, b = bones
    along = np.concatenate([a + (b - a) * t for t in (0.2, 0.4, 0.6, 0.8)])
    strokes = np.column_stack([along - width / 2, along + width / 2])
    frame = np.array([0.0, 0.0, float(size[0]), float(size[1])])
    placed: list[np.ndarray] = []
    spots = []
    for j, ((x, y), name) in enumerate(zip(points, names)):
        w = text_width(name, LABEL_SIZE)
        mid = y + (ascent - descent) / 2                    # a baseline that centres the text on the joint
        diag = gap * 0.75
        candidates = [(x + gap, mid), (x - gap - w, mid), (x + diag, y - diag), (x + diag, y + diag + ascent),
                      (x - diag - w, y - diag), (x - diag - w, y + diag + ascent),
                      (x - w / 2, y - gap), (x - w / 2, y + gap + ascent)]
        boxes = np.array([[bx, by - ascent, bx + w, by + descent] for bx, by in candidates])
        marks = np.concatenate([np.delete(joints, j, axis=0), strokes])
        # text over a bone still reads; text over text does not
        cost = _overlap(boxes, marks).sum(axis=1)
        if placed:
            cost += 8 * _overlap(boxes, np.array(placed)).sum(axis=1)
        inside = np.clip(np.minimum(boxes[:, 2:], frame[2:]) - np.maximum(boxes[:, :2], frame[:2]), 0, None).prod(axis=1)
        cost += (w * (ascent + descent) - inside) * 16                  # what falls off the image counts most
        best = int(np.argmin(cost))                                    # the first of the cheapest
        placed.append(boxes[best])
        spots.append(candidates[best])
    return spots


def _overlap(boxes: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Areas (len(boxes), len(others)) shared by boxes (x0, y0, x1, y1)."""
    if not len(others):
        return np.zeros((len(boxes), 0))
    w = np.minimum(boxes[:, None, 2], others[None, :, 2]) - np.maximum(boxes[:, None, 0], others[None, :, 0])
    h = np.minimum(boxes[:, None, 3], others[None, :, 3]) - np.maximum(boxes[:, None, 1], others[None, :, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)


def _crowded(skeleton, px: np.ndarray, width: float) -> bool:
    """Whether bones on screen (px (N, J, 2)) are so short that a dot on every
    joint would merge the figure into a blob and hide the pose its bones show."""
    bones = np.flatnonzero(skeleton.parents >= 0)
    if not len(bones):
        return False
    lengths = np.linalg.norm(px[:, bones] - px[:, skeleton.parents[bones]], axis=-1)
    return float(np.median(lengths)) < 6 * width


def _trace(canvas, path: np.ndarray, width: float, i: int) -> None:
    """Joint paths (..., F, 2) as polylines, the i-th traced joint's colour."""
    if path.shape[-2] > 1:
        canvas.segments(path[..., :-1, :].reshape(-1, 2), path[..., 1:, :].reshape(-1, 2), max(1.5, width * 0.6),
                        OTHER_CHAINS[(i + 1) % len(OTHER_CHAINS)])


def _fit(positions, frames, spec, az, el, pw, ph, meshes=None, top: float = 34.0):
    """(scale, centre x, centre y, span) fitting the frames (and meshes and
    traces) into a panel pw x ph with margins, ``top`` pixels kept for its caption."""
    pts = positions[list(frames)].reshape(-1, 3)
    if meshes:
        pts = np.concatenate([pts] + [v for f in frames for v, _ in meshes[f]])
    if spec.trace:       # traces span every frame: fit them too
        pts = np.concatenate([pts, positions[:, spec.trace].reshape(-1, 3)])
    right, img_up, _ = camera(az, el, spec.up)
    with np.errstate(over="ignore", invalid="ignore"):
        x, y = pts @ right, pts @ img_up
        lo_x, hi_x, lo_y, hi_y = x.min(), x.max(), y.min(), y.max()
        span = max(hi_x - lo_x, hi_y - lo_y, 1e-9)
        margin = 0.08
        scale = min((pw * (1 - 2 * margin)) / max(hi_x - lo_x, span * 0.05),
                    (ph * (1 - 2 * margin) - top) / max(hi_y - lo_y, span * 0.05))
        centre = ((lo_x + hi_x) / 2, (lo_y + hi_y) / 2)
        half_extent = max(abs(lo_x - centre[0]), abs(hi_x - centre[0]), abs(lo_y - centre[1]), abs(hi_y - centre[1]))
    if not (np.isfinite([span, scale, *centre, half_extent]).all() and scale > 0):
        from .errors import InputError

        raise InputError("the joints lie too far apart to fit in a plot (their extent overflows a float)")
    return scale, *centre, span


def _panel(canvas, texts, skeleton, positions, colors, spec, frames, box, az, el, caption, fit, meshes=None):
    """One view of ``frames`` (onion skins: earlier ones fainter) in ``box``
    (x, y, width, height), with its gizmo, scale bar and caption."""
    x0, y0, pw, ph = box
    scale, cx, cy, span = fit or _fit(positions, frames, spec, az, el, pw, ph)
    view = _View(camera(az, el, spec.up), (scale, cx, cy), x0 + pw / 2, y0 + 17 + ph / 2)
    width = _stroke_width(pw, ph)
    if meshes:
        for vertices, triangles in meshes[frames[-1]]:
            _silhouette(canvas, vertices, triangles, view)
    for k, f in enumerate(frames):
        last = k == len(frames) - 1
        fade = 1.0 if last else 0.15 + 0.35 * (k + 1) / len(frames)
        _skeletons(canvas, texts, skeleton, colors, spec, view.pixels(positions[f])[None], width, fade, marks=last)
    for i, joint in enumerate(spec.trace):
        _trace(canvas, view.pixels(positions[:, joint]), width, i)
    _gizmo(canvas, texts, spec, az, el, (x0 + 34, y0 + ph - 34))
    _scale_bar(canvas, texts, spec, scale, span, (x0 + pw - 20, y0 + ph - 22))
    texts.append((x0 + 8, y0 + 38, caption, 13, DARK))


MESH_LIGHT, MESH_DARK = np.array((0.80, 0.84, 0.90)), np.array((0.45, 0.52, 0.62))


def _silhouette(canvas, vertices, triangles, view: _View):
    """Flat-shaded triangles, far ones first (a painter's order), shaded by
    how squarely they face the camera."""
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


def _gizmo(canvas, texts, spec, az, el, origin):
    """The world axes as seen in this view, each labelled at its tip; the
    origin moves in from the image's edges as far as the labels need."""
    right, img_up, _ = camera(az, el, spec.up)
    arrows = [(np.array([right[axis], -img_up[axis]]) * 24, color, name)
              for axis, color, name in ((0, VERMILLION, "x"), (1, GREEN, "y"), (2, BLUE, "z"))]
    # label baselines (x, y), relative to the origin: at the tip, or beside it if seen end-on
    spots = [(-4.0, 4.0) if np.linalg.norm(v) < 2 else (v[0] * 1.25 - 3, v[1] * 1.25 + 4) for v, _, _ in arrows]
    xs, ys = [x for x, _ in spots], [y for _, y in spots]
    o = np.array(origin, dtype=float)
    o[0] = min(max(o[0], 4 - min(xs)), spec.width - 10 - max(xs))           # a label is about 6 pixels wide
    o[1] = min(max(o[1], 12 - min(ys)), spec.height - 4 - max(ys))          # ... and 9 tall above its baseline
    for (v, color, name), (x, y) in zip(arrows, spots):
        if np.linalg.norm(v) >= 2:
            canvas.segments(o[None], (o + v)[None], 2.0, color)
        texts.append((o[0] + x, o[1] + y, name, 11, color))


def _scale_bar(canvas, texts, spec, scale, span, end):
    length = nice_length(span)
    pixels = length * scale
    e = np.array(end, dtype=float)
    s = e - [pixels, 0]
    canvas.segments(s[None], e[None], 2.0, DARK)
    for p in (s, e):
        canvas.segments((p - [0, 5])[None], (p + [0, 5])[None], 2.0, DARK)
    unit = f" {spec.unit}" if spec.unit else ""
    text = f"{length:g}{unit}"
    # left-aligned on the bar, unless that would run off the image
    x = min(s[0], spec.width - 4 - text_width(text, 11))
    texts.append((x, s[1] - 9, text, 11, DARK))
