"""An anti-aliased rasteriser in numpy for ``fk plot``: capsules (thick
segments and discs), flat triangles and text on an 8-bit RGB(A) canvas.

Coverage is analytic, computed at the output resolution: a pixel's coverage
by a capsule of radius r is ``clip(r + 0.5 - d, 0, 1)``, d the distance from
the pixel's centre to the capsule's axis (the area of the pixel that a
straight edge covers, close to it near the round ends; discs smaller than
about 1.5 pixels in radius come out a little too large). The pixels of one
draw call merge into one coverage mask (their union, by maximum) that is
blended once, so overlapping pieces of a stroke do not darken each other.

The modules, one job each: ``surface`` (the ``Canvas``: the image drawn
on, and blending into it), ``strokes`` (capsules' and discs' coverage),
``triangles`` (mesh silhouettes' coverage and colour) and ``text`` (glyphs
from OpenImageIO's font rendering, laid out here).
"""

from __future__ import annotations

from . import strokes, text
from .surface import BACKGROUND, Canvas
from .text import FONT, MAX_TEXT_CHARS, prefix_widths, text_width

__all__ = ["BACKGROUND", "FONT", "MAX_TEXT_CHARS", "Canvas", "clear_glyph_and_stamp_caches", "prefix_widths",
           "text_width"]


def clear_glyph_and_stamp_caches() -> None:
    """Forget the glyphs rendered from the font and the disc stamps: the
    next render pays for them again, as a process's first render does."""
    text.clear_glyphs()
    strokes.clear_stamps()
