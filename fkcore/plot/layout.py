"""Where things go: views and cameras, the projection of world points to
pixels, fitting the figures into a panel, and a contact sheet's panels.

Views are (azimuth, elevation) in degrees about the scene's up axis, from
the front: front (0, 0), side (90, 0), top (0, 90), iso (45, 30); x, y, z are
the views along those axes. For Y up the front camera sits on +Z; for Z up,
on -Y (as in most Z-up tools).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

NAMED_VIEWS = {"front": (0.0, 0.0), "side": (90.0, 0.0), "top": (0.0, 90.0), "iso": (45.0, 30.0)}
SHEET_TITLE = 26                # pixels above a contact sheet's panels, for the title
SHEET_STRIP = 48                # pixels below a contact sheet's panels
SMALL_PANEL = 160               # pixels: contact-sheet panels below this are "small"
PANEL_CAPTION = 34.0            # pixels at the top of a panel kept for its caption
FIT_MARGIN = 0.08               # of a panel's width and height, on each side
MIN_ROOM = 8                    # pixels across and down the figure needs inside a panel's margins


def parse_views(text: str, up: str) -> list[tuple[str, float, float]]:
    """[(label, azimuth, elevation)] from "front,side,top" or "30,15" items."""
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
    # d x right, written out: np.cross is slow for a single pair
    img_up = np.array([d[1] * right[2] - d[2] * right[1], d[2] * right[0] - d[0] * right[2],
                       d[0] * right[1] - d[1] * right[0]])
    to_world = _canonical_from_world(up).T
    return right @ to_world.T, img_up @ to_world.T, d @ to_world.T


class View:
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


# Extents at most this fraction of the coordinates' size are none at all.
NO_EXTENT = 1e-9


def fit(positions, frames, spec, az, el, pw, ph, meshes=None, top: float = PANEL_CAPTION):
    """(scale, centre x, centre y, span) fitting the frames (and meshes and
    traces) into a panel pw x ph with margins, ``top`` pixels kept for its
    caption: world point p lands at the panel's centre plus
    ((p . right - centre x) * scale, -(p . up - centre y) * scale) pixels.

    positions : (F, J, 3) joint world positions; frames: the ones to fit;
    meshes: per frame, [(vertices (V, 3), triangles)]. The traces of
    ``spec.trace`` span every frame, so they are fitted whole."""
    room_x, room_y = pw * (1 - 2 * FIT_MARGIN), ph * (1 - 2 * FIT_MARGIN) - top
    if room_x < MIN_ROOM or room_y < MIN_ROOM:
        what = "a contact sheet's panels of {} pixels leave" if spec.grid else "a panel of {} pixels leaves"
        need = math.ceil((top + MIN_ROOM) / (1 - 2 * FIT_MARGIN))
        raise InputError(f"the image is too small: {what.format(f'{pw:.0f}x{ph:.0f}')} no room for the figure "
                         f"below its caption (a panel needs {math.ceil(MIN_ROOM / (1 - 2 * FIT_MARGIN))} pixels "
                         f"across and {need} down); give a larger --size" + (" or fewer frames" if spec.grid else ""),
                         "--size")
    pts = positions[list(frames)].reshape(-1, 3)
    if meshes:
        pts = np.concatenate([pts] + [v for f in frames for v, _ in meshes[f]])
    if spec.trace:
        pts = np.concatenate([pts, positions[:, spec.trace].reshape(-1, 3)])
    right, img_up, _ = camera(az, el, spec.up)
    with np.errstate(over="ignore", invalid="ignore"):
        x, y = pts @ right, pts @ img_up
        lo_x, hi_x, lo_y, hi_y = x.min(), x.max(), y.min(), y.max()
        if max(hi_x - lo_x, hi_y - lo_y) <= NO_EXTENT * max(1.0, float(np.abs(pts).max())):
            # One joint, or all at one spot: shown one length unit across,
            # not magnified until rounding noise fills the panel (and a
            # scale bar of 2e-10 m runs across it).
            (cx, cy) = ((lo_x + hi_x) / 2, (lo_y + hi_y) / 2)
            lo_x, hi_x, lo_y, hi_y = cx - 0.5, cx + 0.5, cy - 0.5, cy + 0.5
        span = max(hi_x - lo_x, hi_y - lo_y)
        margin = FIT_MARGIN
        scale = min((pw * (1 - 2 * margin)) / max(hi_x - lo_x, span * 0.05),
                    (ph * (1 - 2 * margin) - top) / max(hi_y - lo_y, span * 0.05))
        centre = ((lo_x + hi_x) / 2, (lo_y + hi_y) / 2)
        half_extent = max(abs(lo_x - centre[0]), abs(hi_x - centre[0]), abs(lo_y - centre[1]), abs(hi_y - centre[1]))
    if not (np.isfinite([span, scale, *centre, half_extent]).all() and scale > 0):
        raise InputError("the joints lie too far apart to fit in a plot (their extent overflows a float)")
    return scale, *centre, span


def stroke_width(pw: float, ph: float) -> float:
    """Bone width in pixels for a panel pw x ph."""
    return max(2.0, min(pw, ph) / 160)


def onion_frames(n_frames: int, onion: int) -> list[int]:
    """The frames an onion skin of at most ``onion`` frames draws: all of
    them, or that many spread evenly from the first to the last."""
    if n_frames <= max(1, onion):
        return list(range(n_frames))
    return sorted({int(round(v)) for v in np.linspace(0, n_frames - 1, onion)})


class Sheet:
    """A contact sheet's grid of panels in a width x height image: ``cols``
    x ``rows`` panels of pw x ph pixels, between the title above and the
    strip below (gizmo and scale bar); (x0, y0) (n_frames,) each panel's
    top left corner; captions of ``caption_size`` pixels in a band of
    ``caption_band`` pixels at each panel's top (smaller on small panels)."""

    def __init__(self, n_frames: int, width: int, height: int):
        self.cols = int(math.ceil(math.sqrt(n_frames * width / height)))
        self.rows = int(math.ceil(n_frames / self.cols))
        self.pw, self.ph = width / self.cols, (height - SHEET_TITLE - SHEET_STRIP) / self.rows
        small = min(self.pw, self.ph) < SMALL_PANEL
        self.caption_size, self.caption_band = (11, 16.0) if small else (13, 34.0)
        r, c = np.divmod(np.arange(n_frames), self.cols)
        self.x0, self.y0 = c * self.pw, SHEET_TITLE + r * self.ph


AUTO_NAMED = ("front", "side", "top", "iso")
FRONT_PREFERRED = 0.6           # front stays while it shows this share of the best view's spread
NAMED_CLOSE = 0.9               # a named view within this share of the best one is taken instead


def auto_view(positions: np.ndarray, up: str) -> tuple[str, float, float]:
    """(label, azimuth, elevation) of the view in which the joints of all
    frames spread most: front while it shows at least ``FRONT_PREFERRED`` of
    the best spread (a figure stays front on); else the named view (side,
    top, iso) or, failing one within ``NAMED_CLOSE`` of it, the view along the
    points' least principal axis (the normal of a planar motion), in whole
    degrees. A view's spread is s1 * s2 + s1 * s1 / 20 (s1 >= s2 the standard
    deviations of the projected points): the area they cover, and for points
    on a line its length, so a line is seen side on, never end on.

    positions : (F, J, 3) joint world positions. The label ends in "(auto)"."""
    pts = positions.reshape(-1, 3)
    with np.errstate(over="ignore", invalid="ignore"):
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts) < 2:
            return ("front (auto)",) + NAMED_VIEWS["front"]
        centred = pts - pts.mean(axis=0)
        cov = centred.T @ centred / len(pts)
    if not np.isfinite(cov).all():
        return ("front (auto)",) + NAMED_VIEWS["front"]
    candidates = [(name,) + NAMED_VIEWS[name] for name in AUTO_NAMED]
    normal = np.linalg.eigh(cov)[1][:, 0]                   # the least principal axis
    toward = normal @ _canonical_from_world(up).T            # ... in the Y-up frame cameras are built in
    if toward[1] < 0 or (abs(toward[1]) < 1e-9 and toward[2] < 0):
        toward = -toward                                     # seen from above, or from the front
    el = round(math.degrees(math.asin(min(1.0, abs(toward[1])))))
    az = round(math.degrees(math.atan2(toward[0], toward[2]))) if el < 90 else 0
    candidates.append((f"az {az:g} el {el:g}", float(az), float(el)))
    scores = []
    for _, a, e in candidates:
        right, img_up, _ = camera(a, e, up)
        basis = np.array([right, img_up])
        s2, s1 = np.sqrt(np.clip(np.linalg.eigvalsh(basis @ cov @ basis.T), 0, None))
        scores.append(s1 * s2 + s1 * s1 / 20)
    best = max(scores)
    if best <= 0 or scores[0] >= FRONT_PREFERRED * best:
        pick = 0
    else:
        pick = next(i for i, s in enumerate(scores) if s >= NAMED_CLOSE * best)
    label, a, e = candidates[pick]
    return f"{label} (auto)", a, e
