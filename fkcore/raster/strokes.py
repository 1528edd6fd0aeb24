"""Coverage of strokes: capsules (thick segments with round ends) and discs.

Capsules are walked along their major axis a pixel column at a time over a
fixed number of rows, so all capsules of a draw call are one vectorised
array operation, whatever their lengths; discs use coverage stamps
precomputed for quarter-pixel centre positions. Both give flat pixel indices
(y * width + x, with repeats) and coverages, for ``Canvas._blend``.
"""

from __future__ import annotations

import math

import numpy as np

DISC_SUBPIXELS = 4          # disc centres snap to quarter pixels (stamps per position)
BLOCK_COLUMNS = 8192        # capsule columns evaluated at once: temporaries stay in cache, blocks stay few


def capsule_pixels(a: np.ndarray, b: np.ndarray, r: np.ndarray, size, groups=None, spend=None):
    """Flat pixel indices and coverages (with repeats) of the capsules
    a (N, 2) -> b (N, 2) of radii r (N,) on a canvas of ``size`` (width,
    height), one (indices, coverages) per group of capsules (``groups``:
    where each group ends; default one). ``spend(samples)``, if given, is
    told the samples the walk will test before it starts (it may refuse).

    Each capsule is walked along its major axis, one pixel column (or
    row) at a time, over the pixels within reach of its axis there.
    Capsules go in blocks of about BLOCK_COLUMNS columns, so that the
    temporaries stay small and in cache however much is drawn; a block
    holds capsules of one group only.
    """
    groups = [len(a)] if groups is None else [int(g) for g in groups]
    a, b = _clipped_to_canvas(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64), r, size)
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
    if spend is not None and len(columns):
        spend(int(ends[-1]) * _window_rows(float(r.max())))
    out, start = [], 0
    for group_end in groups:
        idx, cover = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.float32)]
        while start < group_end:
            stop = int(np.searchsorted(ends, ends[start] - columns[start] + BLOCK_COLUMNS, "right"))
            stop = min(max(start + 1, stop), group_end)
            i, c = _capsule_block([x[start:stop] for x in segment], size)
            idx.append(i)
            cover.append(c)
            start = stop
        out.append((np.concatenate(idx), np.concatenate(cover)))
    return out


def _clipped_to_canvas(a: np.ndarray, b: np.ndarray, r: np.ndarray, size):
    """Segments cut to the canvas grown by their reach (r + 1): a pixel of
    the canvas within reach of a segment has its nearest point on it inside
    that box, so the same pixels are drawn, but the walk no longer runs
    along columns off the canvas (a bone 1e18 pixels long, under a view a
    far root gave, was an allocation numpy refused). Segments inside the
    box, all of them in an ordinary plot, are returned as they are."""
    reach = (np.asarray(r, dtype=np.float64) + 1.0)[:, None]
    low, high = -reach + np.zeros((1, 2)), np.asarray(size, dtype=np.float64)[None, :] + reach
    outside = ((a < low) | (a > high) | (b < low) | (b > high)).any(axis=1)
    if not np.any(outside):
        return a, b
    a, b = a.copy(), b.copy()
    pa, pb, lo, hi = a[outside], b[outside], low[outside], high[outside]
    # along each segment's major axis (u; v the other), by slopes: a
    # parameter t in [0, 1] has no resolution left on a segment of 1e18
    u_of = np.where(np.abs(pb[:, 0] - pa[:, 0]) >= np.abs(pb[:, 1] - pa[:, 1]), 0, 1)
    rows = np.arange(len(pa))
    v_of = 1 - u_of
    au, bu = pa[rows, u_of], pb[rows, u_of]
    av, bv = pa[rows, v_of], pb[rows, v_of]
    flip = au > bu
    au, bu, av, bv = np.where(flip, bu, au), np.where(flip, au, bu), np.where(flip, bv, av), np.where(flip, av, bv)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        slope = np.where(bu > au, (bv - av) / (bu - au), 0.0)          # |slope| <= 1
        u0, u1 = np.maximum(au, lo[rows, u_of]), np.minimum(bu, hi[rows, u_of])
        # where v crosses its band (slope 0: everywhere or nowhere)
        v_lo, v_hi = lo[rows, v_of], hi[rows, v_of]
        cross_a, cross_b = au + (v_lo - av) / slope, au + (v_hi - av) / slope
        sloped = slope != 0
        u0 = np.where(sloped, np.maximum(u0, np.minimum(cross_a, cross_b)), u0)
        u1 = np.where(sloped, np.minimum(u1, np.maximum(cross_a, cross_b)), u1)
        flat_out = ~sloped & ((av < v_lo) | (av > v_hi))
        gone = flat_out | ~(u0 <= u1)
        cv0, cv1 = av + (u0 - au) * slope, av + (u1 - au) * slope
    ca, cb = np.empty_like(pa), np.empty_like(pb)
    ca[rows, u_of], ca[rows, v_of] = u0, cv0
    cb[rows, u_of], cb[rows, v_of] = u1, cv1
    # a segment that misses the box: a point off the canvas, drawing nothing
    ca[gone], cb[gone] = lo[gone] - 1.0, lo[gone] - 1.0
    a[outside], b[outside] = ca, cb
    return a, b


def _capsule_block(segment, size):
    """``capsule_pixels`` for one block of capsules (arrays per capsule).

    Arrays are (K, C), a row of the window for every column: numpy's loops
    run along the last axis, and K is only a handful of rows."""
    au, av, bu, du, dv, u0, columns, x_major, r = segment
    w, h = size
    f32 = np.float32
    seg = np.repeat(np.arange(len(au)), columns)
    u = np.arange(len(seg)) + np.repeat(u0 - (np.cumsum(columns) - columns), columns)
    # per column (1-D): where the axis is
    uc = u + 0.5
    au_c, av_c = au[seg], av[seg]
    slope = np.divide(dv, du, out=np.zeros_like(du), where=du > 0)[seg]
    v_axis = np.floor(av_c + slope * (np.clip(uc, au_c, bu[seg]) - au_c))
    width = _window_rows(float(r.max()))
    half = width // 2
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
    v_limit = np.where(xm, h, w)
    on = (u >= 0) & (u < np.where(xm, w, h))
    if not (on.all() and v_first.min() >= 0 and (v_first + width <= v_limit).all()):
        lo = np.where(on, np.clip(-v_first, 0, width), width)
        hi = np.clip(v_limit - v_first, 0, width)
        inside &= (rows >= lo) & (rows < hi)
    # Pixel numbers and coverages of the whole window, then the covered
    # ones picked out: cheaper than working out each one's column and row.
    found = np.flatnonzero(inside)
    v_step = np.where(xm, w, 1)
    pixel = np.arange(width)[:, None] * v_step
    pixel += np.where(xm, u, u * w) + v_first * v_step
    cover = np.sqrt(distance2, out=distance2)
    np.subtract(reach, cover, out=cover)
    np.minimum(cover, f32(1), out=cover)
    return pixel.ravel()[found], cover.ravel()[found]


def _window_rows(r: float) -> int:
    """The rows tested across a capsule of radius ``r`` in each column: a
    covered pixel centre p is within R = r + 0.5 of its closest axis point
    q, and the axis point in p's column is at most |slope| |pu - qu| from q
    vertically, so |pv - v_axis| < |dv| + |slope| |du| <= sqrt(2) R
    (Cauchy-Schwarz, |slope| <= 1): rows within that of floor(v_axis)."""
    half = int(math.ceil(0.5 + math.sqrt(2.0) * (r + 0.5))) - 1
    return 2 * half + 1


def disc_samples(count: int, radius: float) -> int:
    """The samples ``disc_pixels`` takes for ``count`` discs of ``radius``."""
    return count * len(_disc_stamps(float(radius))[0]) if count and radius > 0 else 0


def disc_pixels(centres, radius: float, size):
    """Flat pixel indices and coverages of discs of ``radius`` pixels around
    centres (N, 2) on a canvas of ``size`` (width, height), from coverage
    stamps precomputed for centres on a quarter-pixel grid (a disc moves by
    at most 1/8 pixel); None when there is nothing to draw."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    if not len(centres) or radius <= 0:
        return None
    w, h = size
    # discs wholly off the canvas draw nothing; far ones (1e18 pixels) would
    # not even cast to int64 cells
    near = np.all((centres > -radius - 1.0) & (centres < np.array([w, h]) + radius + 1.0), axis=1)
    if not np.all(near):
        centres = centres[near]
        if not len(centres):
            return None
    offsets, stamps = _disc_stamps(float(radius))
    q = DISC_SUBPIXELS
    cell = np.floor(centres * q).astype(np.int64)
    base, frac = cell // q, cell % q
    klass = frac[:, 1] * q + frac[:, 0]
    cover = stamps[klass]                                          # (N, K)
    pixel = np.add.outer(base[:, 1] * w + base[:, 0], offsets[:, 1] * w + offsets[:, 0])
    inside = cover > 0
    reach = int(np.abs(offsets).max())
    if not ((base >= reach).all() and (base[:, 0] < w - reach).all() and (base[:, 1] < h - reach).all()):
        xs = base[:, 0, None] + offsets[None, :, 0]                # some stamps reach off the canvas
        ys = base[:, 1, None] + offsets[None, :, 1]
        inside &= (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    found = np.flatnonzero(inside)                # (faster than a 2-D boolean index)
    return pixel.ravel()[found], cover.ravel()[found]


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


def clear_stamps() -> None:
    """Forget the disc stamps computed so far."""
    _DISC_STAMPS.clear()
