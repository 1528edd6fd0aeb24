"""Coverage and colour of flat triangles (mesh silhouettes), filled at
TRIANGLE_SUPERSAMPLE x TRIANGLE_SUPERSAMPLE samples a pixel and
box-filtered down.

A triangle is filled row by row of samples: each row's span between its
left and right edge, vectorised over all triangles' rows at once, so the
work is the samples a triangle covers, not every sample of its bounding
box. The samples kept are those of bands of pixel rows, each only as wide
as the triangles reaching it (``_Bands``): the dense passes of the box
filter see what the triangles reach, not the silhouette's bounding box
(mostly empty for a figure with its arms out). Samples follow the
top-left rule (the one Direct3D specifies): a sample centre exactly on an
edge belongs to the triangle right of the edge, or below it when it is
level, so two triangles that share an edge never both take a sample on it
and leave none out between them.
"""

from __future__ import annotations

import math

import numpy as np

TRIANGLE_SUPERSAMPLE = 3
TRIANGLE_BLOCK_ROWS = 1 << 14      # triangles' rows of samples found at once
TRIANGLE_BLOCK_SAMPLES = 1 << 18   # covered samples painted at once
TRIANGLE_BAND_ROWS = 64            # pixel rows of a band: each band is only as wide as the triangles that reach it
TRIANGLE_BAND_BOXES = 1 << 20      # (triangle, band) pairs beyond which every band is as wide as the region
TRIANGLE_FARTHEST = 2.0 ** 60      # samples from the origin: any farther has no meaningful edge on the canvas
TRIANGLE_KEPT_MEMORY = 16 << 20    # bytes of one block handed back to malloc once (see _keep_freed_memory)
# A call's own set-up (a silhouette's projection and sort, a hundred small array passes: some 0.4 ms,
# whatever it fills) weighs as many pixels of fill: a contact sheet's thousand panels of a thousand
# small parts each are a million calls, refused under the limit, not drawn for minutes
TRIANGLE_SETUP_WORK = 1 << 14
# and each triangle's own passes (a silhouette's projection, shading and sort, the fill's clipping and
# edges: some 2.8 us a triangle, whatever it covers) weigh as many pixels as half that time fills: a
# contact sheet of 1,000 frames of a mesh of 100,000 specks took minutes weighed as a few million pixels
TRIANGLE_WORK = 64


def triangle_cover(points, shades, size, spend=None):
    """Opaque flat triangles, each over the ones before it (a painter's
    order), on a canvas of ``size`` (width, height): points (T, 3, 2) in
    pixels, shades (T, 3) RGB. Returns (pixels (n,) as indices y * width +
    x, rgb (n, 3) premultiplied by coverage, coverage (n,)) of the pixels
    they reach, float32; None when they reach none.

    Each sample keeps the last triangle that covers it (``_winners``); the
    samples are box-filtered into coverage and colour (``_box_filter``).
    Shades are clipped to 0..1. Triangles with no area, a shade that is
    not finite, or a coordinate that is not finite or beyond
    TRIANGLE_FARTHEST, draw nothing; the rest are clipped to the canvas
    before any row is made, so far-off or huge ones cost only what they
    cover of it. ``spend(pixels)``, if given, is told the fill's work in
    pixels (``fill_work``, the pixels of the bands it keeps and
    TRIANGLE_SETUP_WORK and TRIANGLE_WORK a triangle; only the last two when
    it draws nothing) before any row is made, and may raise to refuse it.
    """
    spend = spend or (lambda pixels: None)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3, 2)
    shades = np.asarray(shades, dtype=np.float32).reshape(-1, 3)
    setup = TRIANGLE_SETUP_WORK + TRIANGLE_WORK * len(points)
    shaded = np.isfinite(shades).all(axis=1)
    shades = np.clip(shades, 0.0, 1.0)          # as strokes' colours: 8-bit levels must not wrap around
    s = TRIANGLE_SUPERSAMPLE
    with np.errstate(invalid="ignore", over="ignore"):         # what is not finite is dropped just below
        pts = points * s                                        # canvas sample units
        p0, p1, p2 = pts[:, 0], pts[:, 1], pts[:, 2]
        twice_area = (p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1])
        near = (np.abs(pts) <= TRIANGLE_FARTHEST).all(axis=(1, 2))          # and finite: NaN compares false
        keep = np.flatnonzero(near & shaded & (np.abs(twice_area) > 1e-12))
    if not len(keep):
        spend(setup)
        return None
    canvas_w, canvas_h = size
    tri = pts[keep]
    corners = tri.reshape(-1, 2)
    low = np.array([corners[:, 0].min(), corners[:, 1].min()]) / s
    high = np.array([corners[:, 0].max(), corners[:, 1].max()]) / s
    x0, y0 = (int(math.floor(min(max(v, 0.0), limit))) for v, limit in zip(low, size))
    x1 = min(canvas_w, int(math.ceil(min(max(high[0], 0.0), canvas_w))) + 1)
    y1 = min(canvas_h, int(math.ceil(min(max(high[1], 0.0), canvas_h))) + 1)
    if x0 >= x1 or y0 >= y1:
        spend(setup)
        return None
    work = setup + fill_work(tri, size, s)
    _keep_freed_memory()
    bands = _Bands(tri, (x0, y0, x1, y1), s)
    # and the bands' pixels: the box filter passes over every one of them, and a needle from
    # corner to corner (no area, a few hundred rows) makes every band as wide as the canvas
    spend(work + bands.samples // (s * s))
    winner = _winners(tri, keep, bands, (x0 * s, y0 * s, x1 * s, y1 * s))
    found = _box_filter(winner, bands, shades, s, (x0, y0, canvas_w))
    return found if len(found[0]) else None


def fill_work(tri, size, s) -> int:
    """The fill's work in pixels, about: each triangle's area on the canvas
    (its area, or its box clipped to the canvas where that is smaller) and
    its rows there, overlaps counted each time. Each of them is filled row
    by row, so 10,000 large triangles over each other cost 10,000 times
    one: this is what a limit on drawing weighs. ``tri`` (T, 3, 2) in
    samples (``s`` a pixel), on a canvas of ``size`` pixels."""
    width, height = size[0] * s, size[1] * s
    low, high = tri.min(axis=1), tri.max(axis=1)
    box_w = np.clip(high[:, 0], 0, width) - np.clip(low[:, 0], 0, width)
    box_h = np.clip(high[:, 1], 0, height) - np.clip(low[:, 1], 0, height)
    p0, p1, p2 = tri[:, 0], tri[:, 1], tri[:, 2]
    area = 0.5 * np.abs((p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1]))
    samples = np.minimum(area, box_w * box_h) + box_h
    return int(math.ceil(float(samples.sum()) / (s * s)))


_COUNTS: dict = {}


def _counting(n, dtype):
    """0, 1, ..., n - 1 as ``dtype``, read-only, from one array kept per
    dtype (grown as needed): a fill adds it to every chunk of samples, and
    a fresh one a chunk is as many bytes again to write."""
    counts = _COUNTS.get(dtype)
    if counts is None or len(counts) < n:
        counts = np.arange(max(n, TRIANGLE_BLOCK_SAMPLES), dtype=dtype)
        counts.flags.writeable = False
        _COUNTS[dtype] = counts
    return counts[:n]


_KEEPING = []


def _keep_freed_memory():
    """Once a process: a block of TRIANGLE_KEPT_MEMORY bytes allocated and
    freed untouched. glibc's malloc gives freed memory back to the system
    once more than twice the largest block ever freed lies unused at the
    top of its heap; a fill's work arrays come and go by the megabyte, so
    each fill after the first (a GIF's frames) would take every page of
    them again from the system, a page fault apiece (on CesiumMan's
    silhouette, a third of the fill's time). After one such block, freed
    memory up to twice its size is kept for reuse. Other allocators: one
    allocation, nothing else."""
    if not _KEEPING:
        _KEEPING.append(True)
        np.empty(TRIANGLE_KEPT_MEMORY, dtype=np.uint8)


class _Bands:
    """The region (x0, y0, x1, y1 in pixels) cut into bands of
    TRIANGLE_BAND_ROWS pixel rows, each only as wide as the boxes of the
    triangles ``tri`` (T, 3, 2, in samples) that reach it: the samples kept
    (a silhouette's bounding box is mostly empty) are those of the bands,
    one band after another, row by row of samples."""

    def __init__(self, tri, region, s):
        x0, y0, x1, y1 = region
        self.s, self.w, self.h = s, x1 - x0, y1 - y0
        height = TRIANGLE_BAND_ROWS
        count = -(-self.h // height)
        low = np.floor(np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2]) / s)      # (T, 2), in pixels
        high = np.ceil(np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2]) / s) + 1
        left, right = (np.clip(v[:, 0] - x0, 0, self.w).astype(np.int64) for v in (low, high))
        top, bottom = (np.clip(v[:, 1] - y0, 0, self.h).astype(np.int64) for v in (low, high))
        first = top // height
        n = np.where(bottom > top, (bottom - 1) // height + 1 - first, 0)
        self.first = np.full(count, self.w, dtype=np.int64)     # pixel columns [first, end) of each band
        self.end = np.zeros(count, dtype=np.int64)
        if n.sum() > TRIANGLE_BAND_BOXES:                        # huge triangles by the thousand: whole rows
            self.first[:], self.end[:] = 0, self.w
        else:
            band = np.repeat(first - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))
            np.minimum.at(self.first, band, np.repeat(left, n))
            np.maximum.at(self.end, band, np.repeat(right, n))
        self.width = np.maximum(self.end - self.first, 0)
        self.first = np.where(self.width > 0, self.first, 0)
        self.top = np.arange(count) * height                      # and pixel rows [top, top + rows)
        self.rows = np.minimum(height, self.h - self.top)
        size = self.rows * self.width * s * s
        self.offset = np.cumsum(size) - size                     # of each band's first sample
        self.samples = int(size.sum())
        r = np.arange(self.h * s)
        b = r // (height * s)
        # per row of samples: where its (perhaps absent) sample at the region's column 0 would be
        self.row_start = self.offset[b] + (r - self.top[b] * s) * (self.width[b] * s) - self.first[b] * s

    def blocks(self, winner):
        """(band, (rows * s, width * s) view of its samples) of the bands with any width."""
        for b in np.flatnonzero(self.width):
            size = int(self.rows[b] * self.width[b] * self.s * self.s)
            yield b, winner[self.offset[b]:self.offset[b] + size].reshape(-1, int(self.width[b] * self.s))


def _winners(tri, ids, bands, region):
    """The samples of ``bands`` (a ``_Bands``): 1 + the id (``ids``,
    ascending) of the last of triangles ``tri`` (T, 3, 2) covering each, 0
    for none. region: x0, y0, x1, y1 in samples."""
    most = int(ids[-1]) + 1
    dtype = np.uint16 if most <= np.iinfo(np.uint16).max else np.int32 if most <= np.iinfo(np.int32).max else np.int64
    winner = np.zeros(bands.samples, dtype=dtype)
    index = np.int32 if bands.samples < np.iinfo(np.int32).max else np.int64
    row_start = bands.row_start.astype(index)
    for (value, count), rows, left, right in _row_spans(tri, (ids + 1).astype(dtype), region, index):
        start = row_start[rows] + left
        length = right - left
        first_span = np.cumsum(count) - count                   # of each trapezoid
        samples = np.add.reduceat(length, first_span)           # of each trapezoid
        total = np.cumsum(samples)
        first = 0
        while first < len(count):                      # chunks of trapezoids, about TRIANGLE_BLOCK_SAMPLES samples
            last = max(first + 1, int(np.searchsorted(total, total[first] - samples[first] + TRIANGLE_BLOCK_SAMPLES,
                                                      "right")))
            spans = slice(first_span[first], first_span[last - 1] + count[last - 1])
            if last - first == 1 and samples[first] > TRIANGLE_BLOCK_SAMPLES:          # one large trapezoid
                _paint_spans(winner, start[spans], length[spans], value[first])
            else:      # the value repeated trapezoid by trapezoid: np.repeat costs mostly per item repeated
                _paint(winner, start[spans], length[spans], np.repeat(value[first:last], samples[first:last]))
            first = last
    return winner


def _paint(winner, start, length, value):
    """winner[start[k] + j] = max(winner[...], value[...]) for the spans'
    samples j < length[k], in order; ``value`` (samples,): one a sample."""
    flat = np.repeat(start - (np.cumsum(length, dtype=start.dtype) - length), length)
    flat += _counting(len(flat), start.dtype)
    np.maximum.at(winner, flat, value)


def _paint_spans(winner, start, length, value):
    """``_paint`` of spans of one ``value``, in chunks of about
    TRIANGLE_BLOCK_SAMPLES samples."""
    ends = np.cumsum(length)
    first = 0
    while first < len(length):
        last = max(first + 1, int(np.searchsorted(ends, ends[first] - length[first] + TRIANGLE_BLOCK_SAMPLES, "right")))
        n = length[first:last]
        _paint(winner, start[first:last], n, np.full(int(n.sum()), value))
        first = last


def _row_spans(tri, values, region, index):
    """Blocks of ((value, rows) of its trapezoids, sample row, first
    column, end column) of the spans of triangles ``tri`` (T, 3, 2) over
    the region's rows and columns (x0, y0, x1, y1 in samples), counted from
    its top left, as ``index`` (empty spans have end = first); ``values``
    (T,) are the triangles'. A block's spans are its trapezoids' rows, one
    trapezoid after another.

    Sample (i, j) has its centre at (i + 0.5, j + 0.5). A triangle takes the
    rows whose centre is at or below its top and above its bottom, and on a
    row the samples whose centre is at or right of its left edge and left of
    its right edge: ``ceil(v - 0.5)`` is the first sample at or past v. An
    edge's crossing of a row is computed from its two ends in the same order
    (top to bottom) whichever triangle it belongs to, so triangles that
    share it agree on it to the last bit. A triangle is two trapezoids, above
    and below its middle vertex, each between its long edge (top to bottom)
    and one short edge.
    """
    col_lo, row_lo, col_hi, row_hi = region
    (xt, yt), (xm, ym), (xb, yb) = _top_to_bottom(tri)

    def first_row(y):
        return (np.clip(np.ceil(y - 0.5), row_lo, row_hi) - row_lo).astype(index)

    r_top, r_mid, r_bottom = first_row(yt), first_row(ym), first_row(yb)
    # the middle vertex right of the long edge: the long edge is the left one
    long_left = (xb - xt) * (ym - yt) - (yb - yt) * (xm - xt) < 0
    # level edges, and edges so nearly level that the slope overflows (a height of 1e-300 under a width
    # of 1e17): never asked of a row (no row's centre lies between their ends)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        long_edge = (xt, yt, (xb - xt) / (yb - yt))
        upper_edge = (xt, yt, (xm - xt) / (ym - yt))
        lower_edge = (xm, ym, (xb - xm) / (yb - ym))
    count = np.concatenate([r_mid - r_top, r_bottom - r_mid])
    starts = np.concatenate([r_top, r_mid])
    # top to bottom, so that a block of rows paints a band of the winners, not all of them; the order
    # changes no winner (the maximum needs none), so a coarse key, sorted by radix, is enough
    by_row = np.argsort(np.minimum(starts >> 3, np.iinfo(np.uint16).max).astype(np.uint16), kind="stable")
    by_row = by_row[count[by_row] > 0]                  # trapezoids with rows
    count, starts, values = count[by_row], starts[by_row], np.tile(values, 2)[by_row]
    on_left = np.tile(long_left, 2)[by_row]
    along = [np.tile(v, 2)[by_row] for v in long_edge]
    short = [np.concatenate(pair)[by_row] for pair in zip(upper_edge, lower_edge)]
    left_edge = [np.where(on_left, a, b) for a, b in zip(along, short)]          # x, y, slope
    right_edge = [np.where(on_left, b, a) for a, b in zip(along, short)]
    total = np.cumsum(count)
    first = 0
    while first < len(count):                           # blocks of about TRIANGLE_BLOCK_ROWS rows
        last = max(first + 1, int(np.searchsorted(total, total[first] - count[first] + TRIANGLE_BLOCK_ROWS, "right")))
        n = count[first:last]
        row = np.repeat(starts[first:last] - (np.cumsum(n, dtype=index) - n), n)
        row += np.arange(len(row), dtype=index)
        centre = row + (row_lo + 0.5)
        left, right = (_first_sample_at_or_past([np.repeat(v[first:last], n) for v in edge], centre, region, index)
                       for edge in (left_edge, right_edge))
        yield (values[first:last], n), row, left, np.maximum(left, right)
        first = last


def _top_to_bottom(tri):
    """The corners of triangles (T, 3, 2) as ((x, y) top, middle, bottom),
    each (T,): sorted by y, ties kept in their order, by three
    compare-and-swaps."""
    corners = [(tri[:, k, 0], tri[:, k, 1]) for k in range(3)]

    def swap(p, q):
        down = p[1] > q[1]
        return ((np.where(down, q[0], p[0]), np.where(down, q[1], p[1])),
                (np.where(down, p[0], q[0]), np.where(down, p[1], q[1])))

    a, b, c = corners
    a, b = swap(a, b)
    b, c = swap(b, c)
    a, b = swap(a, b)
    return a, b, c


def _first_sample_at_or_past(edge, centre, region, index):
    """The column of the first sample whose centre is at or right of where
    the edges (x, y at the top end, dx / dy) cross the rows at ``centre``,
    clipped to the region and counted from its left."""
    x, y, slope = edge
    cross = centre - y
    cross *= slope
    cross += x                         # x + (centre - y) * slope, in this order: shared edges agree
    cross -= 0.5
    np.ceil(cross, out=cross)
    np.clip(cross, region[0], region[2], out=cross)
    cross -= region[0]
    return cross.astype(index)


def _box_filter(winner, bands, shades, s, canvas):
    """The pixels some triangle reaches, as indices y * width + x into a
    canvas (x0, y0 of the region of ``bands``, width), with their
    premultiplied colour (n, 3) and coverage (n,), float32, averaged over
    each pixel's s x s samples (``winner``: the samples of ``bands``, 1 +
    triangle, 0 for none). A pixel whose samples all share one winner (the
    inside of a triangle) takes its colour as it is; the others (edges) add
    up their samples."""
    x0, y0, width = canvas
    index = np.int32 if len(winner) < np.iinfo(np.int32).max else np.int64
    found = []
    for b, block in bands.blocks(winner):
        mixed = _mixed(block, s)
        at = np.flatnonzero(mixed | (block[0::s, 0::s] != 0))
        py, px = np.divmod(at.astype(index), index(bands.width[b]))
        row = index(bands.width[b] * s)                 # samples in a row of the band
        corner = py * (s * row) + px * s                # of each pixel's first sample, in the band
        found.append(((py + (y0 + bands.top[b])).astype(np.intp) * width + (px + (x0 + bands.first[b])),
                      mixed.reshape(-1)[at],
                      np.take(block.reshape(-1), corner), corner + index(bands.offset[b]),
                      np.full(len(at), row, dtype=index)))
    if not found:
        return np.zeros(0, np.int64), np.zeros((0, 3), np.float32), np.zeros(0, np.float32)
    at, mixed, first, corner, row = (np.concatenate(v) for v in zip(*found))
    colour = np.concatenate([np.zeros((1, 3), np.float32), shades])      # winner 0: nothing
    cover = np.ones(len(at), dtype=np.float32)
    rgb = np.take(colour, first, axis=0)
    edge = np.flatnonzero(mixed)
    if len(edge):
        dy, dx = (v.astype(index)[:, None] for v in np.divmod(np.arange(s * s), s))
        samples = np.take(winner, dy * row[edge] + dx + corner[edge])     # (s * s, n), row by row
        cover[edge] = np.count_nonzero(samples, axis=0) / np.float32(s * s)
        for ch in range(3):      # samples in a fixed order, row by row: the same sum on any machine
            taken = np.take(colour[:, ch], samples)
            total = taken[0].copy()
            for k in range(1, s * s):      # not sum(axis=0): of one pixel (one column), numpy sums pairwise
                total += taken[k]
            rgb[edge, ch] = total / np.float32(s * s)
    return at, rgb, cover


def _mixed(winner, s):
    """(h, w): whether a pixel's s x s samples have more than one winner.
    Whole rows at a time, not a column of samples: a sample differs from
    the next in its row (within a pixel), or a pixel's first column differs
    down its rows."""
    rows, columns = winner.shape
    step = np.empty((rows, columns), dtype=bool)
    np.not_equal(winner[:, 1:], winner[:, :-1], out=step[:, :-1])
    step[:, -1] = False
    across = step.reshape(-1, s, columns)                # (h, s, columns): a pixel row's sample rows
    anywhere = across[:, 0].copy()
    for k in range(1, s):
        anywhere |= across[:, k]
    mixed = anywhere[:, 0::s].copy()                     # the steps inside a pixel: after its samples 0 .. s - 2
    for k in range(1, s - 1):
        mixed |= anywhere[:, k::s]
    down = winner[:, 0::s].reshape(-1, s, columns // s)
    for k in range(1, s):
        mixed |= down[:, k] != down[:, 0]
    return mixed
