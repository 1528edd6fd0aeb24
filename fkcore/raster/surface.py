"""The surface drawn on: an 8-bit RGB image (RGBA, premultiplied by alpha,
when transparent), and the blending of coverage into it.

The canvas is the output image itself, 8 bits a channel, premultiplied by
alpha, each blend rounded to the nearest level, as the 2D libraries of the
field (cairo, Skia, AGG) keep their image surfaces: a quarter of the memory
of float pixels to set up and move, and no conversion pass at the end for
an opaque plot. Rounding once per layer moves a pixel by at most half a
level a layer; plots stack a handful of layers.
"""

from __future__ import annotations

import numpy as np

from .. import limits
from . import strokes, text, triangles

BACKGROUND = None           # a colour that paints the background back (transparent: erases)


class Canvas:
    """An 8-bit RGB image being drawn (RGBA, premultiplied by alpha, when
    transparent), stored as (H * W, channels) pixels. Pixels are (x right,
    y down), pixel (i, j) covering [i, i+1) x [j, j+1)."""

    def __init__(self, width: int, height: int, background, transparent: bool, work=None):
        self.w, self.h = int(width), int(height)
        # what the triangles may fill and the strokes test (``limits.PlotWork``):
        # a mesh of thousands of large triangles over each other, or a
        # sheet of a million long bones, is refused, not drawn for minutes
        self.work = work if work is not None else limits.PlotWork()
        self.transparent = transparent
        self.channels = 4 if transparent else 3
        base = (0.0, 0.0, 0.0, 0.0) if transparent else background
        self._background = _levels(base)
        if (self._background == self._background[0]).all():          # grey, white, black, transparent
            self.pixels = np.full((self.h * self.w, self.channels), self._background[0], dtype=np.uint8)
        else:
            self.pixels = np.empty((self.h * self.w, self.channels), dtype=np.uint8)
            # one row pixel by pixel, then whole rows: numpy fills 3 or 4 channels at a time slowly
            rows = self.pixels.reshape(self.h, self.w * self.channels)
            rows[0] = np.tile(self._background.astype(np.uint8), self.w)
            rows[1:] = rows[0]
        # Coverage of the draw call in progress, (H * W,) float32, shared by
        # the canvases of one size; all zero between calls.
        self.coverage = _zeroed_scratch(self.h * self.w)

    # -- drawing ---------------------------------------------------------------
    def capsules(self, a, b, radius: float, color, opacity: float = 1.0) -> None:
        """Capsules of ``radius`` around the segments a (N, 2) -> b (N, 2), in pixels."""
        self.strokes([("capsules", a, b, radius, color, opacity)])

    def strokes(self, calls) -> None:
        """Draw calls in order, each ``("capsules", a, b, radius, color,
        opacity)`` or ``("discs", centres, radius, color, opacity)``. The
        capsules of all calls are walked together (a contact sheet's
        thousands of short bones make a few large blocks, not a small one
        per colour), then blended call by call. InputError (before drawing)
        when they would test more samples than ``work.strokes`` has left."""
        calls = [(c[0], np.asarray(c[1], dtype=np.float64).reshape(-1, 2), *c[2:]) if c[0] == "discs" else c
                 for c in calls]
        self.work.strokes.spend(sum(strokes.disc_samples(len(c[1]), c[2]) for c in calls if c[0] == "discs"))
        capsules = [c for c in calls if c[0] == "capsules"]
        pixels = []
        if capsules:
            a = [np.asarray(c[1], dtype=np.float64).reshape(-1, 2) for c in capsules]
            b = [np.asarray(c[2], dtype=np.float64).reshape(-1, 2) for c in capsules]
            counts = [len(x) if c[3] > 0 else 0 for x, c in zip(a, capsules)]
            a = np.concatenate([x[:n] for x, n in zip(a, counts)])
            b = np.concatenate([x[:n] for x, n in zip(b, counts)])
            radii = np.repeat([float(c[3]) for c in capsules], counts)
            pixels = strokes.capsule_pixels(a, b, radii, (self.w, self.h), np.cumsum(counts),
                                            spend=self.work.strokes.spend)
        k = 0
        for call in calls:
            if call[0] == "discs":
                found = strokes.disc_pixels(call[1], call[2], (self.w, self.h))
                if found is not None:
                    self._blend(*found, *call[3:])
                continue
            self._blend(*pixels[k], call[4], call[5])
            k += 1

    def discs(self, centres, radius: float, color, opacity: float = 1.0) -> None:
        """Discs of ``radius`` pixels around centres (N, 2) (each moved by at
        most 1/8 pixel: see ``strokes.disc_pixels``)."""
        self.strokes([("discs", centres, radius, color, opacity)])

    def triangles(self, points, shades) -> None:
        """Opaque flat triangles, each over the ones before it (a painter's
        order): points (T, 3, 2) in pixels, shades (T, 3) RGB. InputError
        (before drawing) when they would fill more than the canvas's
        ``work.fill`` has left."""
        found = triangles.triangle_cover(points, shades, (self.w, self.h), spend=self.work.fill.spend)
        if found is None:
            return
        idx, rgb, cover = found
        keep = np.float32(1.0) - cover
        for ch, paint in enumerate([rgb[:, 0], rgb[:, 1], rgb[:, 2], cover][:self.channels]):
            column = self.pixels[:, ch]
            level = column[idx] * keep + paint * np.float32(255.0) + np.float32(0.5)
            column[idx] = level.astype(np.uint8)

    def texts(self, items) -> None:
        """Text items (x, y, string, size, rgb): (x, y) is the start of the
        baseline, as for OpenImageIO's render_text. Items of one colour and
        size are laid out and blended together, vectorised over characters."""
        for idx, values, color in text.glyph_pixels(items, (self.w, self.h)):
            self._blend(idx, values, color, 1.0)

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
            np.maximum.at(self.coverage, idx, values)
            c = self.coverage[idx]
        finally:
            self.coverage[idx] = 0.0          # the scratch is shared: leave it all zero, whatever happens
        if opacity != 1.0:
            c *= np.float32(opacity)
        keep = np.subtract(np.float32(1.0), c)
        paint = self._background if color is BACKGROUND else _paint(color, self.channels)
        # planar (channels, n) levels, cast by assignment: faster than interleaved channels or casts in indexing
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
