"""Coverage and colour of flat triangles (mesh silhouettes), filled at
TRIANGLE_SUPERSAMPLE x TRIANGLE_SUPERSAMPLE samples a pixel and
box-filtered down.

A triangle is filled row by row of samples: each row's span between its
left and right edge, vectorised over all triangles' rows at once, so the
work is the samples a triangle covers, not every sample of its bounding
box. Samples follow the top-left rule (the one Direct3D specifies): a
sample centre exactly on an edge belongs to the triangle right of the
edge, or below it when it is level, so two triangles that share an edge
never both take a sample on it and leave none out between them.
"""

from __future__ import annotations

import math

import numpy as np

TRIANGLE_SUPERSAMPLE = 3
TRIANGLE_BLOCK_ROWS = 1 << 14      # triangles' rows of samples found at once
TRIANGLE_BLOCK_SAMPLES = 1 << 18   # covered samples painted at once
TRIANGLE_FARTHEST = 2.0 ** 60      # samples from the origin: any farther has no meaningful edge on the canvas


def triangle_cover(points, shades, size):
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
    cover of it.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3, 2)
    shades = np.asarray(shades, dtype=np.float32).reshape(-1, 3)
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
        return None
    canvas_w, canvas_h = size
    low, high = pts[keep].min(axis=(0, 1)) / s, pts[keep].max(axis=(0, 1)) / s
    x0, y0 = (int(math.floor(min(max(v, 0.0), limit))) for v, limit in zip(low, size))
    x1 = min(canvas_w, int(math.ceil(min(max(high[0], 0.0), canvas_w))) + 1)
    y1 = min(canvas_h, int(math.ceil(min(max(high[1], 0.0), canvas_h))) + 1)
    if x0 >= x1 or y0 >= y1:
        return None
    winner = _winners(pts[keep], keep, (x0 * s, y0 * s, x1 * s, y1 * s))
    at, rgb, cover = _box_filter(winner.reshape((y1 - y0) * s, (x1 - x0) * s), shades, s)
    if not len(at):
        return None
    py, px = np.divmod(at, x1 - x0)
    return (py + y0) * canvas_w + (px + x0), rgb, cover


def _winners(tri, ids, region):
    """(rows * columns,) of the region's samples (x0, y0, x1, y1 in
    samples, row by row): 1 + the id (``ids``, ascending) of the last of
    triangles ``tri`` (T, 3, 2) covering each, 0 for none."""
    sx0, sy0, sx1, sy1 = region
    columns = sx1 - sx0
    most = int(ids[-1]) + 1
    dtype = np.uint16 if most <= np.iinfo(np.uint16).max else np.int32 if most <= np.iinfo(np.int32).max else np.int64
    winner = np.zeros((sy1 - sy0) * columns, dtype=dtype)
    index = np.int32 if len(winner) < np.iinfo(np.int32).max else np.int64
    for t, rows, left, right in _row_spans(tri, sy0, sy1, sx0, sx1):
        start = ((rows - sy0) * columns - sx0 + left).astype(index)
        length = right - left
        ends = np.cumsum(length)
        first = 0
        while first < len(length):                      # chunks of about TRIANGLE_BLOCK_SAMPLES samples
            last = max(first + 1, int(np.searchsorted(ends, ends[first] - length[first] + TRIANGLE_BLOCK_SAMPLES,
                                                      "right")))
            n = length[first:last]
            flat = np.repeat(start[first:last] - (np.cumsum(n) - n).astype(index), n)
            flat += np.arange(len(flat), dtype=index)
            np.maximum.at(winner, flat, np.repeat((ids[t[first:last]] + 1).astype(dtype), n))
            first = last
    return winner


def _row_spans(tri, row_lo, row_hi, col_lo, col_hi):
    """Blocks of (triangle, sample row, first column, end column) of the
    spans of triangles ``tri`` (T, 3, 2) over rows [row_lo, row_hi) and
    columns [col_lo, col_hi) in sample units (empty ones have end = first).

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
    order = np.argsort(tri[..., 1], axis=1, kind="stable")
    (xt, yt), (xm, ym), (xb, yb) = (np.take_along_axis(tri, order[:, k, None, None], axis=1)[:, 0].T
                                    for k in range(3))

    def first_row(y):
        return np.clip(np.ceil(y - 0.5), row_lo, row_hi).astype(np.int64)

    r_top, r_mid, r_bottom = first_row(yt), first_row(ym), first_row(yb)
    # the middle vertex right of the long edge: the long edge is the left one
    long_left = (xb - xt) * (ym - yt) - (yb - yt) * (xm - xt) < 0
    with np.errstate(divide="ignore", invalid="ignore"):      # level edges: never asked of a row
        long_edge = (xt, yt, (xb - xt) / (yb - yt))
        upper_edge = (xt, yt, (xm - xt) / (ym - yt))
        lower_edge = (xm, ym, (xb - xm) / (yb - ym))
    count = np.concatenate([r_mid - r_top, r_bottom - r_mid])
    starts = np.concatenate([r_top, r_mid])
    triangle = np.tile(np.arange(len(tri)), 2)
    short = [np.concatenate(pair) for pair in zip(upper_edge, lower_edge)]
    along = [np.tile(v, 2) for v in long_edge]
    on_left = np.tile(long_left, 2)
    # top to bottom: a block of rows paints a band of the winners, not all of them (the maximum needs no order)
    by_row = np.argsort(starts, kind="stable")
    count, starts, triangle = count[by_row], starts[by_row], triangle[by_row]
    left_edge = [np.where(on_left, a, b)[by_row] for a, b in zip(along, short)]
    right_edge = [np.where(on_left, b, a)[by_row] for a, b in zip(along, short)]
    ends = np.cumsum(count)
    first = 0
    while first < len(count):                           # blocks of about TRIANGLE_BLOCK_ROWS rows
        last = max(first + 1, int(np.searchsorted(ends, ends[first] - count[first] + TRIANGLE_BLOCK_ROWS, "right")))
        n = count[first:last]
        rows = np.repeat(starts[first:last] - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))
        centre = rows + 0.5
        left, right = (_first_sample_at_or_past(edge, first, last, n, centre, col_lo, col_hi)
                       for edge in (left_edge, right_edge))
        yield np.repeat(triangle[first:last], n), rows, left, np.maximum(left, right)
        first = last


def _first_sample_at_or_past(edge, first, last, n, centre, col_lo, col_hi):
    """The column of the first sample whose centre is at or right of where
    the edges (x, y at the top end, dx / dy; trapezoids first:last, of n
    rows each) cross the rows at ``centre``, clipped to [col_lo, col_hi]."""
    x, y, slope = (np.repeat(v[first:last], n) for v in edge)
    cross = x + (centre - y) * slope
    return np.clip(np.ceil(cross - 0.5), col_lo, col_hi).astype(np.int64)


def _box_filter(winner, shades, s):
    """The pixels some triangle reaches (indices into the (h, w) pixels of
    the (h * s, w * s) winners: 1 + triangle, 0 for none), with their
    premultiplied colour (n, 3) and coverage (n,), float32, averaged over
    each pixel's s x s samples. A pixel whose samples all share one winner
    (the inside of a triangle) takes its colour as it is; the others (edges)
    add up their samples."""
    w = winner.shape[1] // s
    colour = np.concatenate([np.zeros((1, 3), np.float32), shades])      # winner 0: nothing
    column = [winner[:, k::s] for k in range(s)]          # (h * s, w): the k-th sample column of each pixel
    # mixed: a row of a pixel's samples differs within itself, or the first column within itself
    row_differs = column[0] != column[1]
    for k in range(1, s - 1):
        row_differs |= column[k] != column[k + 1]
    mixed = row_differs[0::s].copy()
    for k in range(1, s):
        mixed |= row_differs[k::s]
    for k in range(s - 1):
        mixed |= column[0][k::s] != column[0][k + 1::s]
    first = column[0][0::s]
    at = np.flatnonzero(mixed | (first != 0))
    mixed = mixed.reshape(-1)[at]
    cover = np.ones(len(at), dtype=np.float32)
    rgb = np.take(colour, np.take(first.reshape(-1), at), axis=0)
    edge = np.flatnonzero(mixed)
    if len(edge):
        py, px = np.divmod(at[edge], w)
        dy, dx = np.divmod(np.arange(s * s), s)
        samples = winner[dy[:, None] + py * s, dx[:, None] + px * s]          # (s * s, n)
        cover[edge] = np.count_nonzero(samples, axis=0) / np.float32(s * s)
        for ch in range(3):      # samples in a fixed order, row by row: the same sum on any machine
            rgb[edge, ch] = np.take(colour[:, ch], samples).sum(axis=0) / np.float32(s * s)
    return at, rgb, cover
