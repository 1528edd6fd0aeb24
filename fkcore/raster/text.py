"""Text: glyphs rendered one at a time by OpenImageIO's font rendering
(imported when first used), cached as flat tables, and laid out here,
vectorised over characters (``render_text`` per string would be paid again
for every label of a contact sheet)."""

from __future__ import annotations

import functools

import numpy as np

from ..arrays import sorted_unique

FONT = "DroidSans"
# A text is drawn and measured up to this many characters (wider than any
# image fk draws: a 100,000-character joint name is cut, not laid out whole).
MAX_TEXT_CHARS = 4096
# Distinct characters rendered per size (OpenImageIO takes ~0.16 ms each):
# past them, characters show as "?" (a name of a million distinct code
# points took minutes to label).
MAX_GLYPHS = 4096


def glyph_pixels(items, size):
    """Text items (x, y, string, size, rgb), (x, y) the start of the
    baseline as for OpenImageIO's render_text, on a canvas of ``size``
    (width, height): per colour and size, in the order they first appear,
    (flat pixel indices, coverages, rgb) of all their characters."""
    canvas_w, canvas_h = size
    groups: dict[tuple, list] = {}
    for item in items:
        color = item[4]
        key = (color if type(color) is tuple else tuple(float(c) for c in color), int(item[3]))
        groups.setdefault(key, []).append(item)
    for (color, text_size), group in groups.items():
        font = _font(text_size)
        strings = [item[2][:MAX_TEXT_CHARS] for item in group]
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
        ok = (xs >= 0) & (xs < canvas_w) & (ys >= 0) & (ys < canvas_h)
        yield (ys * canvas_w + xs)[ok], gv[pixel][ok], color


def text_width(string: str, size: int) -> int:
    """Pixels the pen advances over ``string`` (as ``Canvas.texts`` lays it out)."""
    font = _font(int(size))
    numbers = font.numbers(string[:MAX_TEXT_CHARS])
    return int(font.tables()[0][numbers].sum()) if len(numbers) else 0


def prefix_widths(string: str, size: int) -> np.ndarray:
    """(len(string) + 1,) the text_width of each prefix of ``string``
    (at most MAX_TEXT_CHARS + 1: of the text as drawn): string[:k] is
    element k wide, all found in one pass."""
    font = _font(int(size))
    numbers = font.numbers(string[:MAX_TEXT_CHARS])
    widths = np.zeros(len(numbers) + 1, dtype=np.int64)
    if len(numbers):
        np.cumsum(font.tables()[0][numbers], out=widths[1:])
    return widths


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
            for code in sorted_unique(codes[glyph < 0]).tolist():
                if len(self.glyphs) >= MAX_GLYPHS:
                    self._lookup[code] = self._stand_in()
                    continue
                self._lookup[code] = len(self.glyphs)
                self.glyphs.append(_render_glyph(chr(code), self.size))
            self._tables = None
            glyph = self._lookup[codes]
        return glyph

    def _stand_in(self) -> int:
        """The glyph number of "?", for characters past MAX_GLYPHS."""
        code = ord("?")
        if self._lookup[code] < 0:
            self._lookup[code] = len(self.glyphs)
            self.glyphs.append(_render_glyph("?", self.size))
        return int(self._lookup[code])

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


def clear_glyphs() -> None:
    """Forget the glyphs rendered so far."""
    _FONTS.clear()
    _l_end.cache_clear()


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
