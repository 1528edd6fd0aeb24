"""Coverage and colour of flat triangles (mesh silhouettes), filled at
TRIANGLE_SUPERSAMPLE x TRIANGLE_SUPERSAMPLE samples a pixel over their
bounding box and box-filtered down."""

from __future__ import annotations

import math

import numpy as np

TRIANGLE_SUPERSAMPLE = 3
TRIANGLE_BLOCK_SAMPLES = 1 << 18   # triangle samples tested at once


def triangle_cover(points, shades, size):
    """Opaque flat triangles, each over the ones before it (a painter's
    order), on a canvas of ``size`` (width, height): points (T, 3, 2) in
    pixels, shades (T, 3) RGB. Returns ((x0, y0, x1, y1), rgb (h, w, 3)
    premultiplied by coverage, coverage (h, w)) over the pixels [x0, x1) x
    [y0, y1) they reach, float32; None when they reach none.

    Samples are tested against every triangle whose bounding box holds them,
    all at once (in blocks of triangles); each sample keeps the last
    triangle that covers it, and the samples are box-filtered into coverage
    and colour.
    """
    points = np.asarray(points, dtype=np.float64)
    shades = np.asarray(shades, dtype=np.float32).reshape(-1, 3)
    if not len(points):
        return None
    canvas_w, canvas_h = size
    s = TRIANGLE_SUPERSAMPLE
    x0, y0 = (max(0, int(math.floor(v))) for v in points.reshape(-1, 2).min(axis=0))
    x1 = min(canvas_w, int(math.ceil(points[..., 0].max())) + 1)
    y1 = min(canvas_h, int(math.ceil(points[..., 1].max())) + 1)
    if x0 >= x1 or y0 >= y1:
        return None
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
    return (x0, y0, x1, y1), rgb, cover
