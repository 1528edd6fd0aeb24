"""An anti-aliased rasteriser in numpy for ``fk plot``: capsules (thick
segments and discs), flat triangles and text on an 8-bit RGB(A) canvas.

Coverage is analytic, computed at the output resolution: a pixel's coverage
by a capsule of radius r is ``clip(r + 0.5 - d, 0, 1)``, d the distance from
the pixel's centre to the capsule's axis (the area of the pixel that a
straight edge covers, close to it near the round ends; discs smaller than
about 1.5 pixels in radius come out a little too large). Capsules are walked
along their major axis a pixel column at a time over a fixed number of rows,
so all capsules of a draw call are one vectorised array operation, whatever
their lengths; discs use coverage stamps precomputed for quarter-pixel
centre positions. The pixels of one call merge into one
coverage mask (their union, by maximum) that is blended once, so overlapping
pieces of a stroke do not darken each other.

The canvas is the output image itself, 8 bits a channel, premultiplied by
alpha, each blend rounded to the nearest level, as the 2D libraries of the
field (cairo, Skia, AGG) keep their image surfaces: a quarter of the memory
of float pixels to set up and move, and no conversion pass at the end for
an opaque plot. Rounding once per layer moves a pixel by at most half a
level a layer; plots stack a handful of layers.

Triangles (mesh silhouettes) are filled at 3x over their bounding box and
box-filtered down. Text uses OpenImageIO's font rendering one glyph at a
time, cached, and is placed and blended here: ``render_text`` costs tens of
microseconds a call, which a contact sheet of a hundred labels would pay
hundreds of times.
"""

from __future__ import annotations

import functools
import math

import numpy as np

TRIANGLE_SUPERSAMPLE = 3
TRIANGLE_BLOCK_SAMPLES = 1 << 18   # triangle samples tested at once
DISC_SUBPIXELS = 4          # disc centres snap to quarter pixels (stamps per position)
# Pixel columns of capsules evaluated at once: up to about 250 kB per
# temporary, in cache, and few enough blocks that numpy's cost per call stays small.
BLOCK_COLUMNS = 8192
FONT = "DroidSans"
BACKGROUND = None           # a colour that paints the background back (transparent: erases)


class Canvas:
    """An 8-bit RGB image being drawn (RGBA, premultiplied by alpha, when
    transparent), stored as (H * W, channels) pixels."""

    def __init__(self, width: int, height: int, background, transparent: bool):
        self.w, self.h = int(width), int(height)
        self.transparent = transparent
        self.channels = 4 if transparent else 3
        base = (0.0, 0.0, 0.0, 0.0) if transparent else background
        self._background = _levels(base)
        if (self._background == self._background[0]).all():          # grey, white, black, transparent
            self.pixels = np.full((self.h * self.w, self.channels), self._background[0], dtype=np.uint8)
        else:
            self.pixels = np.empty((self.h * self.w, self.channels), dtype=np.uint8)
            # one row pixel by pixel, then whole rows: numpy's loops over 3 or 4
            # channels at a time are slow (an 8x slower fill, measured)
            rows = self.pixels.reshape(self.h, self.w * self.channels)
            rows[0] = np.tile(self._background.astype(np.uint8), self.w)
            rows[1:] = rows[0]
        # Coverage of the draw call in progress; all zero between calls.
        self._cover = _zeroed_scratch(self.h * self.w)

    # -- drawing ---------------------------------------------------------------
    def capsules(self, a, b, radius: float, color, opacity: float = 1.0) -> None:
        """Capsules of ``radius`` around the segments a (N, 2) -> b (N, 2), in
        pixels (x right, y down, pixel (i, j) covering [i, i+1) x [j, j+1))."""
        self.strokes([("capsules", a, b, radius, color, opacity)])

    def strokes(self, calls) -> None:
        """Draw calls in order, each ``("capsules", a, b, radius, color,
        opacity)`` or ``("discs", centres, radius, color, opacity)``. The
        capsules of all calls are walked together (a contact sheet's
        thousands of short bones make a few large blocks, not a small one
        per colour), then blended call by call."""
        capsules = [c for c in calls if c[0] == "capsules"]
        pixels = []
        if capsules:
            a = [np.asarray(c[1], dtype=np.float64).reshape(-1, 2) for c in capsules]
            b = [np.asarray(c[2], dtype=np.float64).reshape(-1, 2) for c in capsules]
            counts = [len(x) if c[3] > 0 else 0 for x, c in zip(a, capsules)]
            a = np.concatenate([x[:n] for x, n in zip(a, counts)])
            b = np.concatenate([x[:n] for x, n in zip(b, counts)])
            radii = np.repeat([float(c[3]) for c in capsules], counts)
            pixels = self._capsule_pixels(a, b, radii, np.cumsum(counts))
        k = 0
        for call in calls:
            if call[0] == "discs":
                self.discs(*call[1:])
                continue
            self._blend(*pixels[k], call[4], call[5])
            k += 1

    def discs(self, centres, radius: float, color, opacity: float = 1.0) -> None:
        """Discs of ``radius`` pixels, from coverage stamps precomputed for
        centres on a quarter-pixel grid (a disc moves by at most 1/8 pixel)."""
        centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
        if not len(centres) or radius <= 0:
            return
        offsets, stamps = _disc_stamps(float(radius))
        q = DISC_SUBPIXELS
        cell = np.floor(centres * q).astype(np.int64)
        base, frac = cell // q, cell % q
        klass = frac[:, 1] * q + frac[:, 0]
        cover = stamps[klass]                                          # (N, K)
        pixel = np.add.outer(base[:, 1] * self.w + base[:, 0], offsets[:, 1] * self.w + offsets[:, 0])
        inside = cover > 0
        reach = int(np.abs(offsets).max())
        if not ((base >= reach).all() and (base[:, 0] < self.w - reach).all() and (base[:, 1] < self.h - reach).all()):
            xs = base[:, 0, None] + offsets[None, :, 0]                # some stamps reach off the canvas
            ys = base[:, 1, None] + offsets[None, :, 1]
            inside &= (xs >= 0) & (xs < self.w) & (ys >= 0) & (ys < self.h)
        found = np.flatnonzero(inside)                # (a 2-D boolean index is several times slower)
        self._blend(pixel.ravel()[found], cover.ravel()[found], color, opacity)

    def triangles(self, points, shades) -> None:
        """Opaque flat triangles, each over the ones before it (a painter's
        order): points (T, 3, 2) in pixels, shades (T, 3) RGB.

        Samples at TRIANGLE_SUPERSAMPLE per pixel side are tested against
        every triangle whose bounding box holds them, all at once (in blocks
        of triangles); each sample keeps the last triangle that covers it,
        and the samples are box-filtered into coverage and colour.
        """
        points = np.asarray(points, dtype=np.float64)
        shades = np.asarray(shades, dtype=np.float32).reshape(-1, 3)
        if not len(points):
            return
        s = TRIANGLE_SUPERSAMPLE
        x0, y0 = (max(0, int(math.floor(v))) for v in points.reshape(-1, 2).min(axis=0))
        x1 = min(self.w, int(math.ceil(points[..., 0].max())) + 1)
        y1 = min(self.h, int(math.ceil(points[..., 1].max())) + 1)
        if x0 >= x1 or y0 >= y1:
            return
        w, h = x1 - x0, y1 - y0
        pts = (points - [x0, y0]) * s                                        # sample units
        p0, p1, p2 = pts[:, 0], pts[:, 1], pts[:, 2]
        d = (p1[:, 1] - p2[:, 1]) * (p0[:, 0] - p2[:, 0]) + (p2[:, 0] - p1[:, 0]) * (p0[:, 1] - p2[:, 1])
        lo = np.clip(np.floor(pts.min(axis=1)).astype(np.int64), 0, [w * s - 1, h * s - 1])
        hi = np.clip(np.ceil(pts.max(axis=1)).astype(np.int64), 0, [w * s - 1, h * s - 1])
        keep = np.flatnonzero((np.abs(d) > 1e-12) & (hi[:, 0] >= lo[:, 0]) & (hi[:, 1] >= lo[:, 1]))
        # barycentric weights of p0 and p1 as linear functions of a sample's offset from p2
        safe = np.where(np.abs(d) > 1e-12, d, 1.0)
        a0, b0 = (p1[:, 1] - p2[:, 1]) / safe, (p2[:, 0] - p1[:, 0]) / safe
        a1, b1 = (p2[:, 1] - p0[:, 1]) / safe, (p0[:, 0] - p2[:, 0]) / safe
        # ... evaluated at each triangle's first sample (the centre of lo)
        fx, fy = lo[:, 0] + 0.5 - p2[:, 0], lo[:, 1] + 0.5 - p2[:, 1]
        w0_first, w1_first = a0 * fx + b0 * fy, a1 * fx + b1 * fy
        winner = np.zeros(h * s * w * s, dtype=np.int64)                     # 1 + last covering triangle
        box_w, box_h = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
        ends = np.cumsum((box_w * box_h)[keep])
        start = 0
        while start < len(keep):
            stop = max(start + 1, int(np.searchsorted(ends, ends[start] - (box_w * box_h)[keep[start]]
                                                      + TRIANGLE_BLOCK_SAMPLES, "right")))
            tri = keep[start:stop]
            count = box_w[tri] * box_h[tri]
            t = np.repeat(tri, count)
            k = np.arange(len(t)) - np.repeat(np.cumsum(count) - count, count)
            dy, dx = np.divmod(k, box_w[t])                  # the sample's place in its box
            w0 = w0_first[t] + a0[t] * dx + b0[t] * dy
            w1 = w1_first[t] + a1[t] * dx + b1[t] * dy
            inside = (w0 >= 0) & (w1 >= 0) & (w0 + w1 <= 1)
            flat = (lo[:, 1] * (w * s) + lo[:, 0])[t] + dy * (w * s) + dx
            np.maximum.at(winner, flat[inside], t[inside] + 1)
            start = stop
        covered = (winner > 0).reshape(h * s, w * s)
        rgb = np.where(covered[..., None], shades[np.maximum(winner, 1) - 1].reshape(h * s, w * s, 3), 0)
        # box filter to the canvas: premultiplied colour and coverage
        rgb = rgb.reshape(h, s, w, s, 3).mean(axis=(1, 3), dtype=np.float32)
        cover = covered.reshape(h, s, w, s).mean(axis=(1, 3), dtype=np.float32)
        keep = 1.0 - cover
        region = self.pixels.reshape(self.h, self.w, self.channels)[y0:y1, x0:x1]
        for ch, paint in enumerate([rgb[..., 0], rgb[..., 1], rgb[..., 2], cover][:self.channels]):
            level = region[..., ch].astype(np.float32) * keep + paint * np.float32(255.0) + np.float32(0.5)
            region[..., ch] = level.astype(np.uint8)

    def texts(self, items) -> None:
        """Text items (x, y, string, size, rgb): (x, y) is the start of the
        baseline, as for OpenImageIO's render_text. Items of one colour and
        size are laid out and blended together, vectorised over characters."""
        groups: dict[tuple, list] = {}
        for item in items:
            color = item[4]
            key = (color if type(color) is tuple else tuple(float(c) for c in color), int(item[3]))
            groups.setdefault(key, []).append(item)
        for (color, size), group in groups.items():
            font = _font(size)
            strings = [item[2] for item in group]
            glyph = font.numbers("".join(strings))
            lengths = np.fromiter(map(len, strings), dtype=np.int64, count=len(strings))
            if not len(glyph):
                continue
            advance, first, count, gx, gy, gv = font.tables()
            item = np.repeat(np.arange(len(group)), lengths)
            x0 = np.round(np.fromiter((g[0] for g in group), dtype=np.float64, count=len(group))).astype(np.int64)
            y0 = np.round(np.fromiter((g[1] for g in group), dtype=np.float64, count=len(group))).astype(np.int64)
            # pen position of every character: its string's start plus the
            # advances of the characters before it in that string
            before = np.cumsum(advance[glyph]) - advance[glyph]
            pen = x0[item] + before - before[np.cumsum(lengths) - lengths][item]
            n = count[glyph]
            pixel = np.repeat(first[glyph] - np.cumsum(n) + n, n) + np.arange(int(n.sum()))
            xs = gx[pixel] + np.repeat(pen, n)
            ys = gy[pixel] + np.repeat(y0[item], n)
            ok = (xs >= 0) & (xs < self.w) & (ys >= 0) & (ys < self.h)
            self._blend((ys * self.w + xs)[ok], gv[pixel][ok], color, 1.0)

    # -- result ------------------------------------------------------------------
    def image8(self) -> np.ndarray:
        """(H, W, channels) uint8 with straight alpha, as PNG stores it (the
        canvas itself when opaque: do not draw on after)."""
        out = self.pixels.reshape(self.h, self.w, self.channels)
        if not self.transparent:
            return out
        out = out.copy()
        flat = out.reshape(-1, 4)
        part = np.flatnonzero((flat[:, 3] > 0) & (flat[:, 3] < 255))     # 0 and 255 need no division
        alpha = flat[part, 3].astype(np.float32)
        for ch in range(3):
            straight = flat[part, ch] * (np.float32(255.0) / alpha) + np.float32(0.5)
            flat[part, ch] = np.minimum(straight, np.float32(255.0))
        return out

    def image(self) -> np.ndarray:
        """(H, W, 4) float RGBA in [0, 1], straight alpha."""
        out = np.ones((self.h, self.w, 4), dtype=np.float32)
        out[..., :self.channels] = self.image8() / np.float32(255.0)
        return out

    # -- internals ---------------------------------------------------------------
    def _capsule_pixels(self, a: np.ndarray, b: np.ndarray, r: np.ndarray, groups=None):
        """Flat pixel indices and coverages (with repeats) of the capsules
        a (N, 2) -> b (N, 2) of radii r (N,), one (indices, coverages) per
        group of capsules (``groups``: where each group ends; default one).

        Each capsule is walked along its major axis, one pixel column (or
        row) at a time, over the pixels within reach of its axis there.
        Capsules go in blocks of about BLOCK_COLUMNS columns, so that the
        temporaries stay small and in cache however much is drawn; a block
        holds capsules of one group only.
        """
        groups = [len(a)] if groups is None else [int(g) for g in groups]
        d = b - a
        x_major = np.abs(d[:, 0]) >= np.abs(d[:, 1])
        # (u, v): (major, minor) coordinates, u increasing from a to b
        au, av = np.where(x_major, a[:, 0], a[:, 1]), np.where(x_major, a[:, 1], a[:, 0])
        bu, bv = np.where(x_major, b[:, 0], b[:, 1]), np.where(x_major, b[:, 1], b[:, 0])
        flip = au > bu
        au, bu = np.where(flip, bu, au), np.where(flip, au, bu)
        av, bv = np.where(flip, bv, av), np.where(flip, av, bv)
        du, dv = bu - au, bv - av
        # the columns whose centres lie within R = r + 0.5 of [au, bu]: no
        # pixel centre further than that along u is within R of the segment
        u0 = np.ceil(au - (r + 1.0)).astype(np.int64)
        columns = np.floor(bu + r).astype(np.int64) - u0 + 1
        segment = (au, av, bu, du, dv, u0, columns, x_major, r)
        ends = np.cumsum(columns)
        out, start = [], 0
        for group_end in groups:
            idx, cover = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.float32)]
            while start < group_end:
                stop = int(np.searchsorted(ends, ends[start] - columns[start] + BLOCK_COLUMNS, "right"))
                stop = min(max(start + 1, stop), group_end)
                i, c = self._capsule_block([x[start:stop] for x in segment])
                idx.append(i)
                cover.append(c)
                start = stop
            out.append((np.concatenate(idx), np.concatenate(cover)))
        return out

    def _capsule_block(self, segment):
        """``_capsule_pixels`` for one block of capsules (arrays per capsule).

        Arrays are (K, C): a row of the window for every column. numpy's
        loops run along the last axis, and K is a handful of rows: (C, K)
        arrays ran several times slower, most of all to find the covered
        samples (measured)."""
        au, av, bu, du, dv, u0, columns, x_major, r = segment
        f32 = np.float32
        seg = np.repeat(np.arange(len(au)), columns)
        u = np.arange(len(seg)) + np.repeat(u0 - (np.cumsum(columns) - columns), columns)
        # per column (1-D): where the axis is
        uc = u + 0.5
        au_c, av_c = au[seg], av[seg]
        slope = np.divide(dv, du, out=np.zeros_like(du), where=du > 0)[seg]
        v_axis = np.floor(av_c + slope * (np.clip(uc, au_c, bu[seg]) - au_c))
        # A covered pixel centre p is within R = r + 0.5 of its closest axis
        # point q, and the axis point in p's column is at most |slope| |pu - qu|
        # from q vertically, so |pv - v_axis| < |dv| + |slope| |du| <= sqrt(2) R
        # (Cauchy-Schwarz, |slope| <= 1): rows within that of floor(v_axis).
        half = int(math.ceil(0.5 + math.sqrt(2.0) * (float(r.max()) + 0.5))) - 1
        width = 2 * half + 1
        # Distance to the segment, row k of a column's window: along the
        # column both the offset across the axis (s) and the distance along
        # it (l) are linear in k, and d^2 = s^2 + (l - clip(l, 0, length))^2.
        length = np.hypot(du, dv)
        safe = np.where(length > 0, length, 1.0)
        nu, nv = np.where(length > 0, du / safe, 1.0)[seg], (dv / safe)[seg]   # unit direction (a point: any)
        pu = uc - au_c
        pv = v_axis + (0.5 - half) - av_c                                   # row 0's centre
        rows = np.arange(width, dtype=f32)[:, None]
        across = rows * nu.astype(f32)                                       # (K, C)
        across += (pv * nu - pu * nv).astype(f32)
        along = rows * nv.astype(f32)
        along += (pu * nu + pv * nv).astype(f32)
        beyond = np.maximum(along, f32(0))
        np.minimum(beyond, length[seg].astype(f32), out=beyond)          # clip: np.clip is slower with an array bound
        np.subtract(along, beyond, out=beyond)
        np.multiply(across, across, out=across)
        np.multiply(beyond, beyond, out=beyond)
        distance2 = np.add(across, beyond, out=across)
        # covered: closer than R to the axis, and on the canvas (each column
        # keeps the rows [lo, hi) of its window that are)
        reach = (r + 0.5).astype(f32)[seg]
        inside = distance2 < reach * reach
        xm = x_major[seg]
        v_first = v_axis.astype(np.int64) - half
        v_limit = np.where(xm, self.h, self.w)
        on = (u >= 0) & (u < np.where(xm, self.w, self.h))
        if not (on.all() and v_first.min() >= 0 and (v_first + width <= v_limit).all()):
            lo = np.where(on, np.clip(-v_first, 0, width), width)
            hi = np.clip(v_limit - v_first, 0, width)
            inside &= (rows >= lo) & (rows < hi)
        # Pixel numbers and coverages of the whole window, then the covered
        # ones picked out: cheaper than working out each one's column and row.
        found = np.flatnonzero(inside)
        v_step = np.where(xm, self.w, 1)
        pixel = np.arange(width)[:, None] * v_step
        pixel += np.where(xm, u, u * self.w) + v_first * v_step
        cover = np.sqrt(distance2, out=distance2)
        np.subtract(reach, cover, out=cover)
        np.minimum(cover, f32(1), out=cover)
        return pixel.ravel()[found], cover.ravel()[found]

    def _blend(self, idx: np.ndarray, values: np.ndarray, color, opacity: float) -> None:
        """``over`` of ``color`` (BACKGROUND: the background's) with the union
        (maximum) of the coverages, rounded to 8 bits.

        ``idx`` may repeat a pixel: every copy gathers the same merged
        coverage and the same old colour, so every copy writes the same
        result, and no de-duplication pass is needed.
        """
        if not len(idx):
            return
        try:
            np.maximum.at(self._cover, idx, values)
            c = self._cover[idx]
        finally:
            self._cover[idx] = 0.0          # the scratch is shared: leave it all zero, whatever happens
        if opacity != 1.0:
            c *= np.float32(opacity)
        keep = np.subtract(np.float32(1.0), c)
        paint = self._background if color is BACKGROUND else _paint(color, self.channels)
        # Planar (channels, n) levels: numpy's loops over 3 or 4 interleaved
        # channels are several times slower than over long rows, and one
        # call for all channels costs less than one per channel. Types are
        # converted by assignment and astype: a cast inside fancy indexing
        # or mixed-type arithmetic is slower than both together (measured).
        columns = [self.pixels[:, ch] for ch in range(self.channels)]
        level = np.empty((self.channels, len(idx)), dtype=np.float32)
        for ch, column in enumerate(columns):
            level[ch] = column[idx]
        level *= keep
        level += np.multiply.outer(paint, c)
        level += np.float32(0.5)                        # the cast truncates, so this rounds
        level = level.astype(np.uint8)
        for ch, column in enumerate(columns):
            column[idx] = level[ch]


_PAINTS: dict[tuple, np.ndarray] = {}


def _paint(color, channels: int) -> np.ndarray:
    """``_levels`` of an opaque colour, cached (a plot uses a dozen)."""
    key = (tuple(color), channels)
    found = _PAINTS.get(key)
    if found is None:
        found = _PAINTS[key] = _levels((*color, 1.0)[:channels])
    return found


def _levels(color) -> np.ndarray:
    """8-bit levels (premultiplied: the alpha multiplies the colour) as float32."""
    color = np.asarray(color, dtype=np.float64)
    if len(color) == 4:
        color = np.append(color[:3] * color[3], color[3])
    return np.round(np.clip(color, 0.0, 1.0) * 255.0).astype(np.float32)


_SCRATCH: dict[int, np.ndarray] = {}


def _zeroed_scratch(n: int) -> np.ndarray:
    """A float32 buffer of n zeros, shared by the canvases of one size (every
    blend leaves it all zero). Fresh zeros cost a page fault where each page
    is first touched, scattered through the first blends of every canvas: a
    GIF's frames, or a process plotting many files, would pay them per image.
    (Canvases of one size are not drawn on by two threads at once in fk.)"""
    buffer = _SCRATCH.get(n)
    if buffer is None:
        buffer = _SCRATCH[n] = np.zeros(n, dtype=np.float32)
    return buffer


_DISC_STAMPS: dict[float, tuple[np.ndarray, np.ndarray]] = {}


def _disc_stamps(r: float):
    """Pixel offsets (K, 2) around a disc's cell and the coverage (Q*Q, K)
    for each of the Q x Q sub-pixel positions of its centre in that cell."""
    found = _DISC_STAMPS.get(r)
    if found is None:
        q, k = DISC_SUBPIXELS, int(math.ceil(r + 1.0))
        oy, ox = np.mgrid[-k:k + 1, -k:k + 1]
        offsets = np.stack([ox.ravel(), oy.ravel()], axis=1)
        centre = (np.arange(q) + 0.5) / q                                 # within the cell
        cy, cx = np.meshgrid(centre, centre, indexing="ij")
        dx = offsets[None, :, 0] + 0.5 - cx.reshape(-1, 1)
        dy = offsets[None, :, 1] + 0.5 - cy.reshape(-1, 1)
        stamps = np.clip(r + 0.5 - np.hypot(dx, dy), 0.0, 1.0).astype(np.float32)
        used = np.any(stamps > 0, axis=0)             # drop the square's empty corners
        found = _DISC_STAMPS[r] = (offsets[used], stamps[:, used])
    return found


def text_width(string: str, size: int) -> int:
    """Pixels the pen advances over ``string`` (as ``Canvas.texts`` lays it out)."""
    font = _font(int(size))
    numbers = font.numbers(string)
    return int(font.tables()[0][numbers].sum()) if len(numbers) else 0


class _Font:
    """The glyphs of one size met so far, as flat tables: glyph g's coverage
    pixels are entries first[g] .. first[g] + count[g] of (xs, ys, values),
    relative to the pen on the baseline; advance[g] moves the pen."""

    def __init__(self, size: int):
        self.size = size
        self._lookup = np.full(128, -1, dtype=np.int64)
        self.glyphs: list[tuple] = []
        self._tables = None

    def numbers(self, text: str) -> np.ndarray:
        """The glyph number of every character of ``text``, rendering the new ones."""
        codes = np.frombuffer(text.encode("utf-32-le", "surrogatepass"), dtype=np.uint32).astype(np.int64)
        if not len(codes):
            return codes
        if codes.max() >= len(self._lookup):            # a code point -> glyph table, grown as met
            grown = np.full(int(codes.max()) + 1, -1, dtype=np.int64)
            grown[:len(self._lookup)] = self._lookup
            self._lookup = grown
        glyph = self._lookup[codes]
        if (glyph < 0).any():
            for code in np.unique(codes[glyph < 0]).tolist():
                self._lookup[code] = len(self.glyphs)
                self.glyphs.append(_render_glyph(chr(code), self.size))
            self._tables = None
            glyph = self._lookup[codes]
        return glyph

    def tables(self):
        if self._tables is None:
            count = np.array([len(xs) for xs, _, _, _ in self.glyphs], dtype=np.int64)
            self._tables = (np.array([adv for _, _, _, adv in self.glyphs], dtype=np.int64),
                            np.cumsum(count) - count, count,
                            np.concatenate([xs for xs, _, _, _ in self.glyphs]),
                            np.concatenate([ys for _, ys, _, _ in self.glyphs]),
                            np.concatenate([v for _, _, v, _ in self.glyphs]))
        return self._tables


_FONTS: dict[int, _Font] = {}


def _font(size: int) -> _Font:
    font = _FONTS.get(size)
    if font is None:
        font = _FONTS[size] = _Font(size)
    return font


@functools.lru_cache(maxsize=None)
def _l_end(size: int) -> int:
    import OpenImageIO as oiio

    return oiio.ImageBufAlgo.text_size("l", size, FONT).xend


def _render_glyph(char: str, size: int):
    """(xs, ys, coverage, advance) of one character, from OpenImageIO."""
    import OpenImageIO as oiio

    algo = oiio.ImageBufAlgo
    if 0xD800 <= ord(char) < 0xE000:        # a lone surrogate (an undecodable file name's byte) has no glyph
        char = "?"
    pad = 2 * size
    buf = oiio.ImageBuf(oiio.ImageSpec(2 * pad, 2 * pad, 1, oiio.FLOAT))
    if not char.isspace():
        algo.render_text(buf, pad, pad, char, size, FONT, [1.0])
    cover = buf.get_pixels(oiio.FLOAT)[..., 0]
    ys, xs = np.nonzero(cover)
    # render_text moves the pen by each glyph's advance: the ink of "l" ends
    # that much further right after this character than on its own
    advance = algo.text_size(char + "l", size, FONT).xend - _l_end(size)
    return xs.astype(np.int64) - pad, ys.astype(np.int64) - pad, cover[ys, xs].astype(np.float32), int(advance)
