"""fk's GIF encoder (fkcore/gif.py), read back by OpenImageIO (giflib): every
frame is the palette's picture of the plot's frame, to the pixel."""

from __future__ import annotations

import errno

import numpy as np
import pytest

from fkcore import gif, images
from tests.conftest import SAMPLES, run_fk


def _decoded(path, n_frames):
    import OpenImageIO as oiio

    return [oiio.ImageBuf(str(path), k, 0).get_pixels(oiio.UINT8) for k in range(n_frames)]


def _palette_picture(frames):
    """What each frame should decode to: every pixel its cell's entry."""
    cells = [gif._cells(f) for f in frames]
    palette, entry = gif._palette(frames, cells, None, 256)
    return [palette[entry[c]] for c in cells]


def _lzw_decoded(data: bytes) -> bytes:
    """GIF's LZW read as the GIF89a specification (appendix F) says, for
    8-bit codes: the test's own reader beside giflib's."""
    clear, end = 256, 257
    position, size = 0, 9
    table, previous, next_code, out = {}, None, end + 1, bytearray()
    while position + size <= 8 * len(data):
        # a code of 12 bits at most lies in the 3 bytes from the one it starts in (shifting the whole
        # stream read as one integer instead cost the length of the stream a code: 1 s a test)
        window = int.from_bytes(data[position // 8:position // 8 + 3], "little")
        code = (window >> (position % 8)) & ((1 << size) - 1)
        position += size
        if code == clear:
            table = {i: bytes([i]) for i in range(256)}
            size, next_code, previous = 9, end + 1, None
            continue
        if code == end:
            return bytes(out)
        entry = table[code] if code in table else table[previous] + table[previous][:1]
        if previous is not None and next_code < 4096:
            table[next_code] = table[previous] + entry[:1]
            next_code += 1
            if next_code == (1 << size) and size < 12:
                size += 1
        out += entry
        previous = code
    raise AssertionError("no end code")


@pytest.mark.parametrize("kind", ["empty", "one", "runs", "noise", "few-values"])
def test_lzw_reads_back_as_the_indices(kind):
    rng = np.random.default_rng(7)
    data = {"empty": b"", "one": b"\x05", "runs": bytes(300_000),
            "noise": rng.integers(0, 256, 60_000, dtype=np.uint8).tobytes(),           # tables filled again and again
            "few-values": rng.integers(0, 3, 300_000, dtype=np.uint8).tobytes()}[kind]
    assert _lzw_decoded(gif.lzw(data)) == data


def _plot_like_frames(n=5, h=90, w=120):
    """A background, flat strokes and a moving shaded disc (ramps of more
    than 256 colours): what a plot with a mesh has."""
    yy, xx = np.mgrid[0:h, 0:w]
    frames = []
    for k in range(n):
        f = np.full((h, w, 3), 255, np.uint8)
        f[10:14, 5:100] = (0, 114, 178)
        disc = (yy - 45) ** 2 + (xx - 30 - 8 * k) ** 2 < 400
        f[disc] = np.stack([100 + xx[disc] % 97, 120 + yy[disc] % 89, 160 + (xx[disc] + yy[disc]) % 83], axis=1)
        frames.append(f)
    frames.append(frames[-1].copy())                    # a frame that changes nothing
    return frames


def test_every_frame_decodes_to_its_palette_picture(tmp_path):
    frames = _plot_like_frames()
    path = tmp_path / "a.gif"
    images.write_frames(str(path), frames, fps=25)
    expected = _palette_picture(frames)
    for k, px in enumerate(_decoded(path, len(frames))):
        assert np.array_equal(px[..., :3], expected[k]), k
        assert (px[..., 3] == 255).all()
    # the palette is close to the colours: flat ones exactly, the rest within what median cut merges
    assert np.array_equal(expected[0][0, 0], [255, 255, 255]) and np.array_equal(expected[0][12, 50], [0, 114, 178])
    errors = [np.abs(e.astype(int) - f.astype(int)) for e, f in zip(expected, frames)]
    assert len(np.unique(np.concatenate([f.reshape(-1, 3) for f in frames]), axis=0)) > 1000
    assert max(int(e.max()) for e in errors) <= 24
    assert np.mean([e.mean() for e in errors]) < 3


def test_colours_that_fit_the_palette_come_back_exactly(tmp_path):
    """At most 256 colours, each in its own cell: nothing is merged."""
    rng = np.random.default_rng(5)
    colours = (rng.choice(32, size=(200, 3)) * 8 + rng.integers(0, 8, (200, 3))).astype(np.uint8)
    colours = colours[np.unique(gif._cells(colours[None])[0], return_index=True)[1]]
    frames = [colours[rng.integers(0, len(colours), (40, 50))] for _ in range(3)]
    path = tmp_path / "exact.gif"
    images.write_frames(str(path), frames, fps=10)
    for k, px in enumerate(_decoded(path, 3)):
        assert np.array_equal(px[..., :3], frames[k]), k


def test_a_frame_stores_only_the_rectangle_that_changed():
    frames = _plot_like_frames()
    data = gif.encode(frames, 4)
    boxes = []
    k = data.find(b"\x2c", 800)              # image descriptors, after the palette and loop block
    while k >= 0 and len(boxes) < len(frames):
        boxes.append(tuple(int.from_bytes(data[k + 1 + 2 * i:k + 3 + 2 * i], "little") for i in range(4)))
        k = data.find(b"\x21\xf9\x04", k)
        k = -1 if k < 0 else k + 8
    assert boxes[0] == (0, 0, 120, 90)
    assert all(w < 120 or h < 90 for _, _, w, h in boxes[1:-1])
    assert boxes[-1] == (0, 0, 1, 1)                  # nothing changed: one pixel


def test_transparent_plots_keep_their_transparency(tmp_path):
    """RGBA: alpha under half is transparent (GIF has no other kind), the
    rest opaque; whole frames, each cleared after it is shown."""
    h, w = 30, 40
    frames = []
    for k in range(3):
        f = np.zeros((h, w, 4), np.uint8)
        f[5:15, 5 + 5 * k:20 + 5 * k] = (200, 30, 30, 255)
        f[20, :] = (10, 10, 10, 100)                  # faint: dropped
        frames.append(f)
    path = tmp_path / "t.gif"
    images.write_frames(str(path), frames, fps=10)
    for k, px in enumerate(_decoded(path, 3)):
        opaque = frames[k][..., 3] >= 128
        assert np.array_equal(px[..., 3] == 255, opaque) and (px[..., 3][~opaque] == 0).all(), k
        assert (px[opaque][:, :3] == (200, 30, 30)).all()


def test_fk_plot_transparent_gif_has_a_transparent_background(tmp_path):
    """OpenImageIO's writer dropped alpha: the background came out black."""
    out = tmp_path / "t.gif"
    done = run_fk("plot", SAMPLES / "arm4" / "arm4.json", "-a", SAMPLES / "arm4" / "arm4.angles.csv", "--transparent",
                  "--size", "160x120", "-o", out, "-q")
    assert done.returncode == 0, done.stderr
    for px in _decoded(out, 6):
        assert px[0, 0, 3] == 0 and (px[..., 3] == 0).mean() > 0.8 and (px[..., 3] == 255).any()


def test_a_gif_wider_than_it_can_store_is_an_os_error(tmp_path):
    with pytest.raises(OSError) as refused:
        images.write_frames(str(tmp_path / "wide.gif"), [np.zeros((1, 70_000, 3), np.uint8)], fps=10)
    assert refused.value.errno == errno.EINVAL and "65,535" in str(refused.value)
    assert not (tmp_path / "wide.gif").exists()


def test_noise_decodes_through_giflib_too(tmp_path):
    """Thousands of colours in every cell, the code table full again and
    again: giflib reads what the test's own LZW reader reads."""
    rng = np.random.default_rng(11)
    frames = [rng.integers(0, 256, (200, 300, 3), dtype=np.uint8) for _ in range(2)]
    path = tmp_path / "noise.gif"
    images.write_frames(str(path), frames, fps=10)
    expected = _palette_picture(frames)
    for k, px in enumerate(_decoded(path, 2)):
        assert np.array_equal(px[..., :3], expected[k]), k
