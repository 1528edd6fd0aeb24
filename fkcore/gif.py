"""Animated GIFs of plots: one palette for the whole animation, each frame
stored as the rectangle that changed since the one before.

OpenImageIO's GIF writer (gif.h) builds and dithers a new palette for every
frame, about 0.66 s for a 1024x768 plot (a 60-frame GIF: 40 s), and drops
alpha. A plot is mostly flat colour and changes only where the figure
moves, so fk writes its GIFs itself:

* **Palette.** Colours are counted in cells of 5 bits a channel over every
  frame; up to 256 occupied cells each become an entry (their mean colour:
  a flat colour exactly), more are merged by median cut, splitting the box
  of cells with the longest side at its pixels' median. A pixel takes its
  cell's entry, without dithering (plots are flat colour and their edges
  already anti-aliased), the same entry in every frame.
* **Frames.** An opaque frame stores the rectangle of pixels that changed
  since the last one, left in place beneath it (disposal 1); a transparent
  plot (RGBA: alpha under half is transparent, GIF has no other kind)
  stores whole frames, each cleared after it is shown (disposal 2).
* **LZW** with 8-bit codes (the GIF89a specification, appendix F): codes
  grow from 9 to 12 bits and the table starts again when full.

The result is checked by reading it back with OpenImageIO in the tests.
"""

from __future__ import annotations

import numpy as np

CELL_BITS = 5                   # bits a channel of the colour cells the palette is made of
MAX_SIDE = 65535                # GIF stores widths and heights in 16 bits


def encode(frames: list, delay: int) -> bytes:
    """The GIF of ``frames`` ((H, W, 3) RGB or (H, W, 4) straight-alpha RGBA
    uint8, all one shape), each shown for ``delay`` hundredths of a second,
    looping forever."""
    frames = [np.ascontiguousarray(f, dtype=np.uint8) for f in frames]
    h, w, channels = frames[0].shape
    if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
        raise ValueError(f"a GIF is at most {MAX_SIDE} pixels a side, not {w}x{h}")
    transparent = channels == 4
    cells = [_cells(f) for f in frames]
    clear = [f[..., 3] < 128 for f in frames] if transparent else None
    palette, entry_of_cell = _palette(frames, cells, clear, 255 if transparent else 256)
    out = bytearray(b"GIF89a")
    out += _u16(w) + _u16(h) + bytes([0xF7, 0, 0])        # a global table of 256 colours, 8 bits each
    out += palette.tobytes() + bytes(3 * (256 - len(palette)))
    out += b"\x21\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00"     # loop forever
    delay = min(max(int(delay), 0), 65535)
    before = None
    for k, frame_cells in enumerate(cells):
        index = entry_of_cell[frame_cells]
        if transparent:
            index[clear[k]] = 255
            box = (0, 0, w, h)
            control = bytes([0x21, 0xF9, 4, (2 << 2) | 1]) + _u16(delay) + bytes([255, 0])
        else:
            box = (0, 0, w, h) if before is None else _changed(before, index)
            control = bytes([0x21, 0xF9, 4, 1 << 2]) + _u16(delay) + bytes([0, 0])
        x0, y0, x1, y1 = box
        out += control
        out += b"\x2c" + _u16(x0) + _u16(y0) + _u16(x1 - x0) + _u16(y1 - y0) + b"\x00"
        out += b"\x08" + _sub_blocks(lzw(index[y0:y1, x0:x1].tobytes()))
        before = index
    out += b"\x3b"
    return bytes(out)


def _u16(value: int) -> bytes:
    return int(value).to_bytes(2, "little")


def _cells(frame: np.ndarray) -> np.ndarray:
    """(H, W) each pixel's colour cell, CELL_BITS a channel."""
    drop = 8 - CELL_BITS
    r, g, b = (frame[..., c].astype(np.uint16) >> drop for c in range(3))
    return (r << (2 * CELL_BITS)) | (g << CELL_BITS) | b


def _palette(frames, cells, clear, room: int) -> tuple[np.ndarray, np.ndarray]:
    """(palette (n, 3) uint8, the entry of every cell (uint8)): at most
    ``room`` entries from the colours of every frame (transparent pixels
    left out)."""
    n_cells = 1 << (3 * CELL_BITS)
    count = np.zeros(n_cells)
    sums = np.zeros((3, n_cells))
    for k, (frame, key) in enumerate(zip(frames, cells)):
        keep = slice(None) if clear is None else ~clear[k]
        key = key[keep].ravel()
        count += np.bincount(key, minlength=n_cells)
        for c in range(3):
            sums[c] += np.bincount(key, weights=frame[..., c][keep].ravel(), minlength=n_cells)
    occupied = np.flatnonzero(count)
    if not len(occupied):                       # every pixel transparent
        return np.zeros((1, 3), dtype=np.uint8), np.zeros(n_cells, dtype=np.uint8)
    boxes = _median_cut(occupied, count[occupied], room)
    palette = np.zeros((len(boxes), 3), dtype=np.uint8)
    entry_of_cell = np.zeros(n_cells, dtype=np.uint8)
    for k, members in enumerate(boxes):
        weight = count[members].sum()
        palette[k] = np.round(sums[:, members].sum(axis=1) / weight)
        entry_of_cell[members] = k
    return palette, entry_of_cell


def _median_cut(cells: np.ndarray, weights: np.ndarray, room: int) -> list[np.ndarray]:
    """The occupied ``cells`` in at most ``room`` boxes: while there is room,
    the box with the longest side (in cells; ties: the most pixels, then
    the first) is cut across that side where its pixels' median lies,
    between two different coordinates, so no colour is far from its entry
    (CesiumMan's shaded frames: 19 levels at most; weighing sides by
    pixels gave 71 on its anti-aliased edges). Each cell alone when they fit."""
    if len(cells) <= room:
        return [cells[k:k + 1] for k in range(len(cells))]
    mask = (1 << CELL_BITS) - 1
    coords = np.stack([(cells >> (2 * CELL_BITS)) & mask, (cells >> CELL_BITS) & mask, cells & mask], axis=1)

    def measured(box):
        return box, np.ptp(coords[box], axis=0), float(weights[box].sum())

    boxes = [measured(np.arange(len(cells)))]
    while len(boxes) < room:
        best = max(range(len(boxes)), key=lambda k: (int(boxes[k][1].max()), boxes[k][2], -k))
        box, sides, total = boxes[best]
        if sides.max() == 0:
            break                                # every box a single cell
        axis = int(np.argmax(sides))
        order = box[np.argsort(coords[box, axis], kind="stable")]
        values = coords[order, axis]
        median = int(np.searchsorted(np.cumsum(weights[order]), total / 2))
        between = np.flatnonzero(np.diff(values)) + 1          # where the coordinate changes
        cut = int(between[np.argmin(np.abs(between - median))])
        boxes[best:best + 1] = [measured(order[:cut]), measured(order[cut:])]
    return [cells[b] for b, _, _ in boxes]


def _changed(before: np.ndarray, index: np.ndarray) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) of the pixels that differ; one pixel when none do
    (a frame must hold an image)."""
    rows = np.flatnonzero((before != index).any(axis=1))
    if not len(rows):
        return 0, 0, 1, 1
    cols = np.flatnonzero((before[rows[0]:rows[-1] + 1] != index[rows[0]:rows[-1] + 1]).any(axis=0))
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def lzw(indices: bytes) -> bytes:
    """GIF's variable-length LZW of 8-bit ``indices``: codes of 9 to 12
    bits, least significant bit first, a clear code first and whenever the
    table of 4,096 codes is full, the end code last."""
    clear, end = 256, 257
    out = bytearray()
    bits = 0                            # pending bits, lowest first
    n_bits = 0
    size = 9
    table: dict[int, int] = {}
    next_code = end + 1

    def emit(code: int) -> None:
        nonlocal bits, n_bits
        bits |= code << n_bits
        n_bits += size
        while n_bits >= 8:
            out.append(bits & 0xFF)
            bits >>= 8
            n_bits -= 8

    emit(clear)
    if indices:
        prefix = indices[0]
        for c in indices[1:]:
            key = (prefix << 8) | c
            code = table.get(key)
            if code is not None:
                prefix = code
                continue
            emit(prefix)
            if next_code < 4096:
                table[key] = next_code
                next_code += 1
                # the decoder adds each entry one code later: it widens as
                # the code after this one is read
                if next_code > (1 << size) and size < 12:
                    size += 1
            else:
                emit(clear)
                table.clear()
                next_code, size = end + 1, 9
            prefix = c
        emit(prefix)
    emit(end)
    if n_bits:
        out.append(bits & 0xFF)
    return bytes(out)


def _sub_blocks(data: bytes) -> bytes:
    """``data`` as GIF data sub-blocks (a length byte, at most 255 bytes),
    ending with the empty block."""
    parts = [bytes([len(data[k:k + 255])]) + data[k:k + 255] for k in range(0, len(data), 255)]
    return b"".join(parts) + b"\x00"
