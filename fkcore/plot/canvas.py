"""Frames to pixels: ``render`` lays out the panels (``layout``), draws the
marks (``marks``) into strokes gathered by style, and rasterises strokes and
texts once (``fkcore.raster``) into the 8-bit image a PNG stores."""

from __future__ import annotations

import numpy as np

from ..raster import BACKGROUND, MAX_TEXT_CHARS, Canvas, prefix_widths, text_width
from . import marks
from .labels import LABEL_SIZE
from .layout import PANEL_CAPTION, Sheet, View, camera, fit, onion_frames, stroke_width
from .spec import PlotSpec


def render(skeleton, positions: np.ndarray, spec: PlotSpec, frame_labels=None, only_frame=None,
           meshes=None, work=None) -> np.ndarray:
    """The plot as (H, W, 3) 8-bit RGB pixels ((H, W, 4) RGBA, straight
    alpha, when ``spec.transparent``), texts drawn on.

    positions : (F, J, 3) joint world positions. ``only_frame`` draws that
    frame alone, fitted to all frames (an animation's frame: the camera holds
    still). ``meshes`` : per frame, a list of (vertices (V, 3), triangles)
    drawn as flat-shaded silhouettes behind the skeleton. What the meshes
    fill and the strokes test is spent from ``work`` (``limits.PlotWork``;
    one for the whole of several renders, as a GIF's frames; default: this
    one's own): InputError before drawing what would go past it.
    """
    image = Canvas(spec.width, spec.height, spec.background, spec.transparent, work)
    canvas = _Batch(image)           # panels do not overlap: their strokes are drawn together
    texts: list = []
    colors = marks.bones_by_color(skeleton)
    n_frames = positions.shape[0]
    frame_labels = frame_labels or [f"frame {f}" for f in range(n_frames)]
    title = spec.title
    styles = marks.trace_styles(skeleton, spec.trace)
    if spec.grid and n_frames > 1:
        label = _contact_sheet(canvas, texts, skeleton, positions, colors, spec, frame_labels, meshes, styles,
                               only_frame)
        title = f"{title}   {label}" if title else label
    else:
        shown = [only_frame] if only_frame is not None else onion_frames(n_frames, spec.onion)
        pw = spec.width / len(spec.views)
        entries = _legend_entries(skeleton, spec, shown, frame_labels, styles, pw, spec.height)
        lw = marks.legend_width(entries) + 12 if entries else 0.0
        # (an animation's frame, or meshes: fitted to all frames, so the camera holds still)
        fitted = range(n_frames) if only_frame is not None or meshes else shown
        fits = [fit(positions, fitted, spec, az, el, pw - lw, spec.height, meshes) for _, az, el in spec.views]
        # Views side by side share one scale (and scale bar), as a drawing's
        # views do: lengths compare across them. Each keeps its own centre.
        scale, span = min(f[0] for f in fits), max(f[3] for f in fits)
        for v, ((label, az, el), (_, cx, cy, _)) in enumerate(zip(spec.views, fits)):
            text = frame_labels[shown[-1]] if len(shown) == 1 else f"{frame_labels[shown[0]]} .. {frame_labels[shown[-1]]}"
            _panel(canvas, texts, skeleton, positions, colors, spec, shown, (v * pw, 0.0, pw, float(spec.height)),
                   az, el, f"{label}   {text}", (scale, cx, cy, span), meshes, styles, entries, lw)
    if title:
        texts.append((8, 20, title, 15, spec.ink))
    if only_frame is not None and n_frames > 1:     # an animation's frame: which one, at the top right
        room = spec.width - 16 - (text_width(title, 15) + 16 if title else 0)
        for counter in (f"{frame_labels[only_frame]}  ({only_frame + 1} of {n_frames})", frame_labels[only_frame]):
            if text_width(counter, 13) <= room:      # beside the title, never over it
                texts.append((spec.width - 8 - text_width(counter, 13), 20, counter, 13, spec.ink))
                break
    canvas.flush()
    image.texts([inside(item, spec.width, spec.height) for item in texts])
    return image.image8()


def shortened(text: str, size: int, room: float) -> str:
    """``text``, cut to end in "..." if it would be wider than ``room`` pixels
    (or is longer than texts are drawn)."""
    widths = prefix_widths(text, size)
    if widths[-1] <= room and len(text) <= MAX_TEXT_CHARS:
        return text
    # the longest prefix that fits with "...", from the widths of all prefixes at once
    # (cut a character at a time, a 100 kB joint name took 18 s to label)
    fits = np.flatnonzero(widths + text_width("...", size) <= room)
    return text[:int(fits[-1]) if len(fits) else 0].rstrip(", ") + "..."


def inside(item, width: int, height: int):
    """A text item (x, y, string, size, rgb) moved (and, wider than the image,
    shortened) to lie 2 pixels inside its edges: no text is cut off there."""
    x, y, string, size, color = item
    if 2 <= x and x + len(string) * size <= width - 2 and 2 + size * 0.75 <= y <= height - 2 - size * 0.25:
        return item                 # inside for sure: no glyph is wider than its size
    w = text_width(string, size)
    if w > width - 4:
        string = shortened(string, size, width - 4)
        w = text_width(string, size)
    if 2 <= x <= width - 2 - w and 2 + size * 0.75 <= y <= height - 2 - size * 0.25:
        return item
    return min(max(x, 2.0), width - 2 - w), min(max(y, 2 + size * 0.75), height - 2 - size * 0.25), string, size, color


def onion_fade(k: int, n: int) -> float:
    """The opacity of the k-th of n onion-skin frames: the last solid, earlier ones fainter."""
    return 1.0 if k == n - 1 else 0.15 + 0.35 * (k + 1) / n


def _legend_entries(skeleton, spec, shown, frame_labels, styles, pw, ph) -> list:
    """A panel's legend [(label, colour, opacity, marker)]: the onion skin's
    frames (faintest first), then each trace's joint; the onion's middle
    frames are left out when the column would not fit beside the figure, and
    the legend altogether when even that would not."""
    traces = [(skeleton.names[j].rsplit("/", 1)[-1], color, 1.0, marker)
              for j, (color, marker) in zip(spec.trace, styles)]
    onion = [(frame_labels[f], marks.GREY, onion_fade(k, len(shown)), None) for k, f in enumerate(shown)] \
        if len(shown) > 1 else []
    rows = int((ph - PANEL_CAPTION - 60) // marks.LEGEND_ROW)
    for entries in (onion + traces, onion[:1] + onion[-1:] + traces):
        if entries and len(entries) <= rows and marks.legend_width(entries) + 12 <= 0.4 * pw:
            return entries
    return []


def _contact_sheet(canvas, texts, skeleton, positions, colors, spec, frame_labels, meshes, styles,
                   current=None) -> str:
    """One panel per frame at one scale, in the first view; the sheet's one
    gizmo and scale bar in a strip below; a box around panel ``current``
    (an animation's frame). Returns the view's label."""
    n_frames = positions.shape[0]
    label, az, el = spec.views[0]
    sheet = Sheet(n_frames, spec.width, spec.height)
    pw, ph, x0, y0 = sheet.pw, sheet.ph, sheet.x0, sheet.y0
    sheet_fit = fit(positions, range(n_frames), spec, az, el, pw, ph, meshes, top=sheet.caption_band)
    basis = camera(az, el, spec.up)
    view = View(basis, sheet_fit, x0 + pw / 2, y0 + sheet.caption_band / 2 + ph / 2)
    for f in range(n_frames if meshes else 0):    # each panel's mesh behind its skeleton
        panel = View(basis, sheet_fit, view.ox[f], view.oy[f])
        for vertices, triangles in meshes[f]:
            marks.silhouette(canvas, vertices, triangles, panel)
    width = stroke_width(pw, ph)
    px = view.pixels(positions)
    for joint, style in zip(spec.trace, styles):       # every panel shows the whole path
        path = view.pixels(np.broadcast_to(positions[:, joint], (n_frames,) + positions[:, joint].shape))
        marks.trace(canvas, path, width, style)
    marks.skeletons(canvas, texts, skeleton, colors, spec, px, width, 1.0,
                    joint_dots=not marks.crowded(skeleton, px, width))
    for f in range(n_frames):
        texts.append((x0[f] + 4, y0[f] + sheet.caption_size + 2, frame_labels[f], sheet.caption_size, spec.ink))
    if current is not None:
        left, top = x0[current] + 1, y0[current] + 1
        corners = np.array([[left, top], [left + pw - 2, top], [left + pw - 2, top + ph - 2], [left, top + ph - 2]])
        canvas.segments(corners, np.roll(corners, -1, axis=0), 2.0, spec.ink)
    marks.gizmo(canvas, texts, spec, az, el, (34, spec.height - 18))
    # a bar about half a figure long: a fifth would be a few pixels here
    marks.scale_bar(canvas, texts, spec, sheet_fit[0], sheet_fit[3] * 2.5, (spec.width - 20, spec.height - 18))
    return label


def _panel(canvas, texts, skeleton, positions, colors, spec, frames, box, az, el, caption, panel_fit, meshes=None,
           styles=(), entries=(), lw=0.0):
    """One view of ``frames`` (onion skins: earlier ones fainter) in ``box``
    (x, y, width, height), with its gizmo, scale bar, caption and legend
    (``entries``, in a column ``lw`` pixels wide at the right, beside the
    figure), placed by ``panel_fit`` (``layout.fit``'s scale, centre and span)."""
    x0, y0, pw, ph = box
    scale, cx, cy, span = panel_fit
    view = View(camera(az, el, spec.up), (scale, cx, cy), x0 + (pw - lw) / 2, y0 + 17 + ph / 2)
    width = stroke_width(pw, ph)
    if meshes:
        for vertices, triangles in meshes[frames[-1]]:
            marks.silhouette(canvas, vertices, triangles, view)
    notes: list = []            # footnotes of labels shared by many joints
    # paths under the figures: a path's markers leave the joints' rings open
    paths = [view.pixels(positions[:, joint]) for joint in spec.trace]
    for path, style in zip(paths, styles):
        marks.trace(canvas, path, width, style)
    # the labels keep off the paths as off the bones
    avoid = (np.concatenate([p[:-1] for p in paths]), np.concatenate([p[1:] for p in paths])) if paths else None
    for k, f in enumerate(frames):
        last = k == len(frames) - 1
        fade = onion_fade(k, len(frames))
        marks.skeletons(canvas, texts, skeleton, colors, spec, view.pixels(positions[f])[None], width, fade,
                        marks=last, notes=notes, avoid=avoid if last else None)
    if entries:
        marks.legend(canvas, texts, entries, (x0 + pw - lw + 4, y0 + PANEL_CAPTION + 12), width, spec.ink)
    marks.gizmo(canvas, texts, spec, az, el, (x0 + 34, y0 + ph - 34))
    marks.scale_bar(canvas, texts, spec, scale, span, (x0 + pw - 20, y0 + ph - 22))
    texts.append((x0 + 8, y0 + 38, shortened(caption, 13, pw - 16), 13, spec.ink))
    for i, note in enumerate(reversed(notes)):           # bottom up, right of the gizmo
        texts.append((x0 + 72, y0 + ph - 6 - i * 13, shortened(note, LABEL_SIZE, pw - 80), LABEL_SIZE, spec.ink))


class _Batch:
    """Strokes gathered by style (kind, size, colour, opacity) and drawn once
    per style, in the order styles first appear. Only for panels that do not
    overlap: a contact sheet of a hundred panels is then a handful of
    vectorised draw calls instead of a thousand."""

    def __init__(self, canvas: Canvas):
        self.canvas = canvas
        self.work = canvas.work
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
