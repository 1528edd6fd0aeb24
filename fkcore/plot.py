"""Skeleton plots rasterised in numpy, written with OpenImageIO.

Orthographic views of joint world positions: bones as anti-aliased lines
(drawn at 3x and box-filtered down), joints as dots, roots as larger dots
with a ring, end effectors as rings; chains coloured with the colour-blind
safe Okabe-Ito palette (left limbs orange, right limbs blue, others from the
rest of the palette, the trunk in grey). Each panel has a title, an axis
gizmo and a scale bar in the hierarchy's length unit. Nothing depends on a
display or a GPU, and the same input gives the same bytes.

Views are (azimuth, elevation) in degrees about the scene's up axis, from
the front: front (0, 0), side (90, 0), top (0, 90), iso (45, 30); x, y, z are
the views along those axes.
"""

from __future__ import annotations

import math

import numpy as np

SUPERSAMPLE = 3
# Okabe-Ito: orange, sky blue, bluish green, yellow, blue, vermillion, purple; grey
ORANGE, SKY, GREEN, YELLOW, BLUE, VERMILLION, PURPLE = (
    (0.902, 0.624, 0.0), (0.337, 0.706, 0.914), (0.0, 0.620, 0.451), (0.941, 0.894, 0.259),
    (0.0, 0.447, 0.698), (0.835, 0.369, 0.0), (0.800, 0.475, 0.655))
GREY, DARK = (0.45, 0.45, 0.45), (0.15, 0.15, 0.15)
OTHER_CHAINS = (GREEN, VERMILLION, PURPLE, SKY, YELLOW)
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
    img_up = np.cross(d, right)
    to_world = _canonical_from_world(up).T
    return right @ to_world.T, img_up @ to_world.T, d @ to_world.T


def chain_colors(skeleton) -> list[tuple]:
    """A colour per joint: left limbs orange, right limbs blue, the trunk grey,
    other branches from the rest of the palette."""
    colors: list = [None] * skeleton.n_joints
    next_other = iter(OTHER_CHAINS * 100)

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


class Canvas:
    """An RGBA float32 image drawn at SUPERSAMPLE times its size, colours
    kept premultiplied by alpha so that blending and box filtering are plain
    weighted sums."""

    def __init__(self, width: int, height: int, background, transparent: bool):
        self.w, self.h = width * SUPERSAMPLE, height * SUPERSAMPLE
        self.rgb = np.empty((self.h, self.w, 3), dtype=np.float32)     # premultiplied
        self.alpha = np.empty((self.h, self.w), dtype=np.float32)
        if transparent:
            self.rgb.fill(0.0)
            self.alpha.fill(0.0)
        else:
            self.rgb[:] = np.asarray(background, dtype=np.float32)
            self.alpha.fill(1.0)

    def stamp(self, points: np.ndarray, radius: float, color, opacity: float = 1.0) -> None:
        """Discs of ``radius`` (output pixels) at ``points`` (N, 2) in output
        pixel coordinates, vectorised over points and disc pixels. The discs
        form one coverage mask over their bounding box, blended once, so
        overlapping discs do not darken each other."""
        if not len(points):
            return
        r = radius * SUPERSAMPLE
        k = int(math.ceil(r))
        centre = np.round(np.asarray(points) * SUPERSAMPLE).astype(np.int64)
        x0, y0 = max(0, int(centre[:, 0].min()) - k), max(0, int(centre[:, 1].min()) - k)
        x1, y1 = min(self.w, int(centre[:, 0].max()) + k + 1), min(self.h, int(centre[:, 1].max()) + k + 1)
        if x0 >= x1 or y0 >= y1:
            return
        # a local canvas with a k-pixel border, so no disc needs clipping
        bw, bh = x1 - x0 + 2 * k, y1 - y0 + 2 * k
        oy, ox = np.mgrid[-k:k + 1, -k:k + 1]
        inside = ox * ox + oy * oy <= r * r
        offsets = (oy[inside] * bw + ox[inside]).astype(np.int64)
        cx, cy = centre[:, 0] - x0 + k, centre[:, 1] - y0 + k
        keep = (cx >= k) & (cx < bw - k) & (cy >= k) & (cy < bh - k)
        mask = np.zeros(bh * bw, dtype=bool)
        mask[((cy[keep] * bw + cx[keep])[:, None] + offsets[None]).ravel()] = True
        mask = mask.reshape(bh, bw)[k:k + (y1 - y0), k:k + (x1 - x0)]
        rgb, alpha = self.rgb[y0:y1, x0:x1], self.alpha[y0:y1, x0:x1]
        # "over" in premultiplied form
        rgb[mask] = rgb[mask] * (1 - opacity) + np.asarray(color, dtype=np.float32) * opacity
        alpha[mask] = alpha[mask] * (1 - opacity) + opacity

    def segments(self, a: np.ndarray, b: np.ndarray, width: float, colors, opacity: float = 1.0) -> None:
        """Thick segments from a (N, 2) to b (N, 2): discs every quarter width."""
        colors = np.broadcast_to(np.asarray(colors, dtype=float), (len(a), 3))
        length = np.linalg.norm(b - a, axis=1)
        steps = np.maximum(1, np.ceil(length * 4 / max(0.5, width))).astype(np.int64)
        for color in np.unique(colors, axis=0):
            sel = np.all(colors == color, axis=1)
            counts = steps[sel] + 1
            seg = np.repeat(np.arange(sel.sum()), counts)
            t = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)) / np.repeat(steps[sel], counts)
            pts = a[sel][seg] + (b[sel][seg] - a[sel][seg]) * t[:, None]
            self.stamp(pts, width / 2, color, opacity)

    def image(self) -> np.ndarray:
        """(H, W, 4) float RGBA (straight alpha), box-filtered down from the
        supersampled canvas."""
        s = SUPERSAMPLE
        h, w = self.h // s, self.w // s
        rgb = self.rgb.reshape(h, s, w, s, 3).sum(axis=(1, 3), dtype=np.float32) / (s * s)
        a = self.alpha.reshape(h, s, w, s).sum(axis=(1, 3), dtype=np.float32)[..., None] / (s * s)
        straight = np.divide(rgb, a, out=np.zeros_like(rgb), where=a > 0)
        return np.concatenate([np.minimum(straight, 1.0), a], axis=2)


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


def render(skeleton, positions: np.ndarray, spec: PlotSpec, frame_labels=None, only_frame=None, meshes=None):
    """The plot as (H, W, 4) float RGBA and the text to put on it.

    positions : (F, J, 3) joint world positions. ``only_frame`` draws that
    frame alone, fitted to all frames (an animation's frame: the camera holds
    still). ``meshes`` : per frame, a list of (vertices (V, 3), triangles)
    drawn as flat-shaded silhouettes behind the skeleton. Returns (image,
    texts) with texts [(x, y, string, size, rgb)] in output pixels.
    """
    canvas = Canvas(spec.width, spec.height, spec.background, spec.transparent)
    texts: list = []
    colors = chain_colors(skeleton)
    n_frames = positions.shape[0]
    frame_labels = frame_labels or [f"frame {f}" for f in range(n_frames)]
    if spec.grid and n_frames > 1:
        cols = int(math.ceil(math.sqrt(n_frames * spec.width / spec.height)))
        rows = int(math.ceil(n_frames / cols))
        label, az, el = spec.views[0]
        pw, ph = spec.width / cols, spec.height / rows
        fit = _fit(positions, range(n_frames), spec, az, el, pw, ph)   # one scale for every panel
        for f in range(n_frames):
            r, c = divmod(f, cols)
            _panel(canvas, texts, skeleton, positions, colors, spec, [f], (c * pw, r * ph, pw, ph), az, el, label,
                   frame_labels[f], fit)
    else:
        shown = [only_frame] if only_frame is not None else _onion_frames(n_frames, spec.onion)
        pw = spec.width / len(spec.views)
        for v, (label, az, el) in enumerate(spec.views):
            fit = _fit(positions, range(n_frames), spec, az, el, pw, spec.height, meshes) \
                if only_frame is not None or meshes else None
            text = frame_labels[shown[-1]] if len(shown) == 1 else f"{frame_labels[shown[0]]} .. {frame_labels[shown[-1]]}"
            _panel(canvas, texts, skeleton, positions, colors, spec, shown, (v * pw, 0.0, pw, float(spec.height)),
                   az, el, label, text, fit, meshes)
    if spec.title:
        texts.append((8, 20, spec.title, 15, DARK))
    return canvas.image(), texts


def _onion_frames(n_frames: int, onion: int) -> list[int]:
    if n_frames <= max(1, onion):
        return list(range(n_frames))
    return sorted({int(round(v)) for v in np.linspace(0, n_frames - 1, onion)})


def _project(points, az, el, up):
    right, img_up, toward = camera(az, el, up)
    return points @ right, points @ img_up, points @ toward


def _fit(positions, frames, spec, az, el, pw, ph, meshes=None):
    pts = positions[list(frames)].reshape(-1, 3)
    if meshes:
        pts = np.concatenate([pts] + [v for f in frames for v, _ in meshes[f]])
    if spec.trace:       # traces span every frame: fit them too
        pts = np.concatenate([pts, positions[:, spec.trace].reshape(-1, 3)])
    x, y, _ = _project(pts, az, el, spec.up)
    lo_x, hi_x, lo_y, hi_y = x.min(), x.max(), y.min(), y.max()
    span = max(hi_x - lo_x, hi_y - lo_y, 1e-9)
    margin, top = 0.08, 34.0
    scale = min((pw * (1 - 2 * margin)) / max(hi_x - lo_x, span * 0.05),
                (ph * (1 - 2 * margin) - top) / max(hi_y - lo_y, span * 0.05))
    return scale, (lo_x + hi_x) / 2, (lo_y + hi_y) / 2, span


def _panel(canvas, texts, skeleton, positions, colors, spec, frames, box, az, el, label, frame_text, fit,
           meshes=None):
    x0, y0, pw, ph = box
    scale, cx, cy, span = fit or _fit(positions, frames, spec, az, el, pw, ph)
    ox, oy = x0 + pw / 2, y0 + 17 + ph / 2

    def to_px(points):
        x, y, depth = _project(points, az, el, spec.up)
        return np.stack([ox + (x - cx) * scale, oy - (y - cy) * scale], axis=-1), depth

    width = max(2.0, min(pw, ph) / 160)
    if meshes:
        for vertices, triangles in meshes[frames[-1]]:
            _silhouette(canvas, vertices, triangles, az, el, spec.up, to_px)
    parents = skeleton.parents
    bones = np.flatnonzero(parents >= 0)
    ends = set(skeleton.end_effectors())
    for k, f in enumerate(frames):
        fade = 1.0 if k == len(frames) - 1 else 0.15 + 0.35 * (k + 1) / len(frames)
        px, depth = to_px(positions[f])
        order = bones[np.argsort(-(depth[bones] + depth[parents[bones]]) / 2, kind="stable")]
        if len(order):
            bone_colors = np.array([colors[j] for j in order])
            canvas.segments(px[parents[order]], px[order], width, bone_colors, fade)
        if k == len(frames) - 1:
            canvas.stamp(px, width * 1.1, DARK)
            roots = [j for j in range(skeleton.n_joints) if parents[j] < 0]
            canvas.stamp(px[roots], width * 2.0, DARK)
            canvas.stamp(px[roots], width * 1.0, spec.background)
            canvas.stamp(px[sorted(ends)], width * 1.7, DARK)
            canvas.stamp(px[sorted(ends)], width * 0.8, spec.background)
            if spec.labels:
                for j in range(skeleton.n_joints):
                    texts.append((px[j, 0] + width * 2, px[j, 1] - width * 2, skeleton.names[j], 11, DARK))
    for i, joint in enumerate(spec.trace):
        path, _ = to_px(positions[:, joint])
        if len(path) > 1:
            canvas.segments(path[:-1], path[1:], max(1.5, width * 0.6), OTHER_CHAINS[(i + 1) % len(OTHER_CHAINS)])
    _gizmo(canvas, texts, spec, az, el, (x0 + 34, y0 + ph - 34))
    _scale_bar(canvas, texts, spec, scale, span, (x0 + pw - 20, y0 + ph - 22))
    texts.append((x0 + 8, y0 + 38, f"{label}   {frame_text}", 13, DARK))


MESH_LIGHT, MESH_DARK = np.array((0.80, 0.84, 0.90)), np.array((0.45, 0.52, 0.62))


def _silhouette(canvas, vertices, triangles, az, el, up, to_px):
    """Flat-shaded triangles, far ones first (a painter's order), shaded by
    how squarely they face the camera."""
    _, _, toward = camera(az, el, up)
    px, depth = to_px(vertices)
    tri = np.asarray(triangles)
    if not len(tri):
        return
    a, b, c = vertices[tri[:, 0]], vertices[tri[:, 1]], vertices[tri[:, 2]]
    normal = np.cross(b - a, c - a)
    length = np.linalg.norm(normal, axis=1)
    facing = np.abs(normal @ toward) / np.where(length > 0, length, 1.0)
    order = np.argsort(depth[tri].mean(axis=1), kind="stable")
    s = SUPERSAMPLE
    pts = px[tri] * s                                                     # (T, 3, 2) in canvas pixels
    lo = np.clip(np.floor(pts.min(axis=1)).astype(np.int64), 0, [canvas.w - 1, canvas.h - 1])
    hi = np.clip(np.ceil(pts.max(axis=1)).astype(np.int64), 0, [canvas.w - 1, canvas.h - 1])
    for t in order:
        x0, y0 = lo[t]
        x1, y1 = hi[t]
        if x1 < x0 or y1 < y0:
            continue
        ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1]
        p0, p1, p2 = pts[t]
        d = (p1[1] - p2[1]) * (p0[0] - p2[0]) + (p2[0] - p1[0]) * (p0[1] - p2[1])
        if abs(d) < 1e-12:
            continue
        w0 = ((p1[1] - p2[1]) * (xs + 0.5 - p2[0]) + (p2[0] - p1[0]) * (ys + 0.5 - p2[1])) / d
        w1 = ((p2[1] - p0[1]) * (xs + 0.5 - p2[0]) + (p0[0] - p2[0]) * (ys + 0.5 - p2[1])) / d
        inside = (w0 >= 0) & (w1 >= 0) & (w0 + w1 <= 1)
        if inside.any():
            shade = MESH_DARK + (MESH_LIGHT - MESH_DARK) * facing[t]
            canvas.rgb[ys[inside], xs[inside]] = shade
            canvas.alpha[ys[inside], xs[inside]] = 1.0


def _gizmo(canvas, texts, spec, az, el, origin):
    right, img_up, _ = camera(az, el, spec.up)
    o = np.array(origin, dtype=float)
    for axis, color, name in ((0, VERMILLION, "x"), (1, GREEN, "y"), (2, BLUE, "z")):
        v = np.array([right[axis], -img_up[axis]]) * 24
        if np.linalg.norm(v) < 2:
            texts.append((o[0] - 4, o[1] + 4, name, 11, color))       # seen end-on
            continue
        canvas.segments(o[None], (o + v)[None], 2.0, color)
        texts.append((o[0] + v[0] * 1.25 - 3, o[1] + v[1] * 1.25 + 4, name, 11, color))


def _scale_bar(canvas, texts, spec, scale, span, end):
    length = nice_length(span)
    pixels = length * scale
    e = np.array(end, dtype=float)
    s = e - [pixels, 0]
    canvas.segments(s[None], e[None], 2.0, DARK)
    for p in (s, e):
        canvas.segments((p - [0, 5])[None], (p + [0, 5])[None], 2.0, DARK)
    unit = f" {spec.unit}" if spec.unit else ""
    texts.append((s[0], s[1] - 9, f"{length:g}{unit}", 11, DARK))


def _with_text(image: np.ndarray, texts, transparent: bool) -> np.ndarray:
    """8-bit pixels of the image with its texts rendered on (OpenImageIO)."""
    import OpenImageIO as oiio

    channels = 4 if transparent else 3
    buf = oiio.ImageBuf(np.ascontiguousarray(image[..., :channels], dtype=np.float32))
    for x, y, text, size, color in texts:
        rgba = list(color) + ([1.0] if transparent else [])
        oiio.ImageBufAlgo.render_text(buf, int(round(x)), int(round(y)), text, int(size), "DroidSans", rgba)
    return buf.get_pixels(oiio.UINT8)


def write_png(path: str, image: np.ndarray, texts, transparent: bool) -> None:
    """Put the texts on the image and write it (PNG, 8 bits, RGBA when transparent)."""
    write_frames(path, [(image, texts)], transparent)


def write_frames(path: str, frames, transparent: bool, fps: float | None = None) -> None:
    """Write one image, or several as the subimages of an animated GIF."""
    import OpenImageIO as oiio

    pixels = [_with_text(image, texts, transparent) for image, texts in frames]
    h, w, channels = pixels[0].shape
    spec = oiio.ImageSpec(w, h, channels, oiio.UINT8)
    if fps is not None:
        spec.attribute("FramesPerSecond", oiio.TypeRational, [int(round(fps * 1000)), 1000])
        spec.attribute("oiio:Movie", 1)
    out = oiio.ImageOutput.create(path)
    if out is None or not out.open(path, [spec] * len(pixels) if len(pixels) > 1 else spec):
        raise OSError(oiio.geterror() or f"cannot write {path}")
    for i, px in enumerate(pixels):
        if i:
            out.open(path, spec, "AppendSubimage")
        out.write_image(px)
    out.close()
