"""fkcore.raster: analytic coverage, 8-bit blending, one blend per stroke, text as OpenImageIO draws it."""

import math

import numpy as np
import pytest

from fkcore import raster
from fkcore.raster import strokes

WHITE, BLACK = (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)


def ink(canvas):
    """Per-pixel coverage of black ink on a white canvas (to 8 bits)."""
    return 1.0 - canvas.image()[..., 0]


def coverage(canvas, a, b, r):
    """The coverage the canvas computes for capsules, before it is blended
    and rounded to 8 bits: the union (maximum) per pixel, (H, W)."""
    a, b = np.asarray(a, dtype=float).reshape(-1, 2), np.asarray(b, dtype=float).reshape(-1, 2)
    [(idx, cover)] = strokes.capsule_pixels(a, b, np.full(len(a), float(r)), (canvas.w, canvas.h))
    dense = np.zeros(canvas.w * canvas.h)
    np.maximum.at(dense, idx, cover)
    return dense.reshape(canvas.h, canvas.w)


@pytest.mark.parametrize("y, r", [(20.0, 1.0), (20.37, 1.7), (31.5, 2.4), (12.81, 0.75)])
def test_an_axis_aligned_stroke_covers_exactly_its_area_in_every_column(y, r):
    # Along a straight edge, clip(r + 0.5 - d, 0, 1) is the pixel's exact box coverage.
    canvas = raster.Canvas(80, 60, WHITE, False)
    columns = coverage(canvas, [[10.3, y]], [[60.8, y]], r)[:, 15:55].sum(axis=0)
    np.testing.assert_allclose(columns, 2 * r, atol=1e-5)
    # the same stroke drawn vertically
    canvas = raster.Canvas(60, 80, WHITE, False)
    np.testing.assert_allclose(coverage(canvas, [[y, 10.3]], [[y, 60.8]], r)[15:55].sum(axis=1), 2 * r, atol=1e-5)


@pytest.mark.parametrize("angle", [0.0, 17.0, 45.0, 71.0, 135.0, 200.0, 300.0])
def test_a_capsule_covers_its_area_at_any_angle(angle):
    r, length = 2.2, 50.0
    a = np.array([64.3, 63.7])
    b = a + length * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    canvas = raster.Canvas(128, 128, WHITE, False)
    canvas.capsules([a], [b], r, BLACK)
    area = 2 * r * length + math.pi * r * r
    assert ink(canvas).sum() == pytest.approx(area, rel=0.02)
    # the middle of the stroke is solid, one stroke-width away it is untouched
    mid, normal = (a + b) / 2, np.array([-(b - a)[1], (b - a)[0]]) / length
    x, y = np.floor(mid).astype(int)
    assert ink(canvas)[y, x] == pytest.approx(1.0, abs=0.2)
    x, y = np.floor(mid + normal * (r + 2)).astype(int)
    assert ink(canvas)[y, x] == 0.0


@pytest.mark.parametrize("seed", range(6))
def test_capsules_cover_every_pixel_a_brute_force_evaluation_does(seed):
    # Each capsule looks only at a few rows per column; evaluating the same
    # coverage formula at every pixel of the canvas finds nothing it missed.
    rng = np.random.default_rng(seed)
    n, r = 40, float(rng.uniform(0.75, 5.0))
    a, b = rng.uniform(-10, 74, (n, 2)), rng.uniform(-10, 74, (n, 2))
    b[:5] = a[:5] + rng.uniform(-2, 2, (5, 2))                        # some very short ones
    canvas = raster.Canvas(64, 64, WHITE, False)
    ys, xs = np.mgrid[0:64, 0:64] + 0.5
    p = np.stack([xs, ys], -1)[:, :, None, :]                          # (64, 64, 1, 2)
    d = b - a
    t = np.clip(((p - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0, 1)
    distance = np.linalg.norm(p - (a + t[..., None] * d), axis=-1).min(axis=-1)
    expected = np.clip(r + 0.5 - distance, 0, 1)
    np.testing.assert_allclose(coverage(canvas, a, b, r), expected, atol=2e-5)
    # drawn, each pixel is that coverage rounded to the nearest of 255 levels
    canvas.capsules(a, b, r, BLACK)
    level = canvas.image8()[..., 0].astype(float)
    assert np.abs(level - np.round(255 * (1 - expected))).max() <= 1
    assert (level == np.round(255 * (1 - expected))).mean() > 0.99


def test_strokes_of_several_calls_are_each_blended_in_order():
    # One geometry pass for every call, then the blends call by call: a later
    # call covers an earlier one, whatever the widths, with discs between.
    red, blue = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    canvas = raster.Canvas(64, 64, WHITE, False)
    canvas.strokes([("capsules", [[5, 20.5]], [[60, 20.5]], 4.0, red, 1.0),
                    ("discs", [[30.5, 20.5]], 3.0, BLACK, 1.0),
                    ("capsules", [[30.5, 2]], [[30.5, 60]], 1.0, blue, 1.0),
                    ("capsules", [[5, 40.5]], [[60, 40.5]], 0.0, red, 1.0)])      # nothing to draw
    image = canvas.image8()
    assert tuple(image[20, 10]) == (255, 0, 0)                   # the red stroke
    assert tuple(image[20, 32]) == (0, 0, 0)                     # the disc over it, beside the blue line
    assert tuple(image[20, 30]) == (0, 0, 255)                   # the blue line over both
    assert tuple(image[40, 10]) == (255, 255, 255)


@pytest.mark.parametrize("r", [1.6, 2.2, 4.0])
def test_discs_cover_their_area_and_their_centre(r):
    # (fk plot's smallest disc is 1.6 pixels; below about 1.5 the coverage
    # formula overestimates a disc's area)
    canvas = raster.Canvas(64, 64, WHITE, False)
    centres = np.array([[16.3, 16.9], [40.55, 20.1], [20.0, 44.0]])
    canvas.discs(centres, r, BLACK)
    cover = ink(canvas)
    assert cover.sum() == pytest.approx(3 * math.pi * r * r, rel=0.04)
    for x, y in centres:
        assert cover[int(y), int(x)] > 0.6
    assert cover[60, 60] == 0.0


def test_one_stroke_blends_once_where_its_pieces_overlap():
    # Two overlapping segments of one call at half opacity: the overlap is as
    # dark as the rest (their union is blended), not darker.
    canvas = raster.Canvas(64, 64, WHITE, False)
    canvas.capsules([[10, 32], [20, 32]], [[40, 32], [50, 32]], 3.0, BLACK, opacity=0.5)
    row = canvas.image8()[32, :, 0]
    assert np.all(row[12:48] == 128)                             # 255 * 0.5, rounded
    # a second call over the first darkens it: strokes still layer
    canvas.capsules([[10, 32]], [[50, 32]], 3.0, BLACK, opacity=0.5)
    assert np.all(canvas.image8()[32, 12:48, 0] == 64)


def test_transparent_canvas_keeps_colour_straight_and_coverage_in_alpha():
    canvas = raster.Canvas(32, 32, WHITE, True)
    colour = (0.2, 0.6, 0.9)
    canvas.capsules([[4, 16.5]], [[28, 16.5]], 1.0, colour, opacity=0.5)
    image = canvas.image()
    assert image[0, 0, 3] == 0.0
    np.testing.assert_allclose(image[16, 10], (*colour, 0.5), atol=1.5 / 255)   # straight colour, half alpha
    # Fainter pixels keep fewer bits of straight colour (8-bit premultiplied,
    # as cairo's and Skia's surfaces): what stays exact to a level is the
    # colour they put over whatever they are composited on.
    edge = image[17, 10]
    assert edge[3] == pytest.approx(0.25, abs=1 / 255)
    np.testing.assert_allclose(edge[:3] * edge[3], np.array(colour) * edge[3], atol=1 / 255)


def test_the_background_colour_erases_on_a_transparent_canvas():
    # A ring's centre is painted with the background: a hole when transparent.
    canvas = raster.Canvas(32, 32, WHITE, True)
    canvas.discs([[16, 16]], 8.0, BLACK)
    canvas.discs([[16, 16]], 4.0, raster.BACKGROUND)
    image = canvas.image8()
    assert image[16, 16, 3] == 0 and image[16, 22, 3] == 255 and tuple(image[16, 22, :3]) == (0, 0, 0)
    opaque = raster.Canvas(32, 32, (0.2, 0.4, 0.6), False)
    opaque.discs([[16, 16]], 8.0, BLACK)
    opaque.discs([[16, 16]], 4.0, raster.BACKGROUND)
    assert tuple(opaque.image8()[16, 16]) == (51, 102, 153) == tuple(opaque.image8()[0, 0])


def test_strokes_off_the_canvas_are_clipped_not_wrapped():
    canvas = raster.Canvas(40, 30, WHITE, False)
    cover = coverage(canvas, [[-50.0, 5.0], [35.0, -20.0]], [[80.0, 5.0], [35.0, 60.0]], 2.0)
    np.testing.assert_allclose(cover[3:8].sum(axis=0)[:33], 4.0, atol=1e-5)       # the full-width line
    np.testing.assert_allclose(cover[10:25, 32:39].sum(axis=1), 4.0, atol=1e-5)   # the vertical one
    assert cover[15, :25].sum() == 0.0                          # no wrap-around into other rows


def test_triangles_fill_their_area_with_soft_edges():
    canvas = raster.Canvas(64, 64, WHITE, False)
    tri = np.array([[[8.2, 8.7], [56.1, 12.3], [20.4, 55.9]]])
    canvas.triangles(tri, np.array([BLACK]))
    (x0, y0), (x1, y1), (x2, y2) = tri[0]
    area = abs((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)) / 2
    cover = ink(canvas)
    assert cover.sum() == pytest.approx(area, rel=0.01)
    assert ((cover > 0.05) & (cover < 0.95)).sum() > 50            # edges are anti-aliased


@pytest.mark.parametrize("size", [11, 13, 15])
def test_text_is_drawn_as_openimageio_draws_it(size):
    import OpenImageIO as oiio

    for text in ("front   frame 17", "t = 0.0333", "l_hand r_elbow /World/Char", "0.5 m", "x"):
        canvas = raster.Canvas(320, 40, WHITE, False)
        canvas.texts([(10, 25, text, size, BLACK)])
        ours = ink(canvas)
        reference = oiio.ImageBuf(oiio.ImageSpec(320, 40, 1, oiio.FLOAT))
        oiio.ImageBufAlgo.render_text(reference, 10, 25, text, size, raster.FONT, [1.0])
        theirs = reference.get_pixels(oiio.FLOAT)[..., 0]
        assert theirs.sum() > 5
        # identical but where two glyphs' anti-aliased edges meet
        assert (np.abs(ours - theirs) > 1e-3).sum() <= 3, text
        assert np.abs(ours - theirs).max() < 0.15, text


def test_transparent_pngs_store_straight_colour(tmp_path):
    import OpenImageIO as oiio

    from fkcore import images

    canvas = raster.Canvas(40, 20, WHITE, True)
    colour = (0.0, 0.447, 0.698)
    canvas.capsules([[5.0, 10.3]], [[35.0, 10.3]], 2.0, colour, opacity=0.3)
    path = tmp_path / "t.png"
    images.write_png(str(path), canvas.image8())
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)             # the bytes as stored
    image = oiio.ImageInput.open(str(path), config)
    stored = image.read_image(oiio.UINT8)
    image.close()
    drawn = stored[..., 3] > 0
    assert drawn.sum() > 100 and abs(int(stored[..., 3].max()) - 0.3 * 255) <= 1
    # saturated colours would be far off; faint edge pixels keep fewer bits
    # of straight colour, but put the right colour over a background
    # (a premultiplied level is half a level off at most: straight, that is
    # 127.5 / alpha levels, plus half a level for rounding)
    solid = stored[..., 3] == stored[..., 3].max()
    np.testing.assert_allclose(stored[solid][:, :3], np.round(np.array(colour) * 255)[None].repeat(solid.sum(), 0),
                               atol=0.5 + 127.5 / stored[..., 3].max())
    alpha = stored[drawn][:, 3:] / 255.0
    np.testing.assert_allclose(stored[drawn][:, :3] * alpha, np.array(colour)[None] * 255 * alpha, atol=1)


def test_later_triangles_cover_earlier_ones():
    canvas = raster.Canvas(40, 40, WHITE, False)
    far = np.array([[[2.0, 2.0], [38.0, 2.0], [2.0, 38.0]]])
    near = np.array([[[10.0, 10.0], [30.0, 10.0], [10.0, 30.0]]])
    red, blue = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    canvas.triangles(np.concatenate([far, near]), np.array([red, blue]))
    image = canvas.image()
    np.testing.assert_allclose(image[15, 15, :3], blue)          # both cover it: the later one shows
    np.testing.assert_allclose(image[5, 5, :3], red)             # only the first covers it
    np.testing.assert_allclose(image[35, 35, :3], WHITE)         # neither


def test_text_survives_characters_without_a_glyph():
    # An undecodable byte of a file name reaches the title as a lone surrogate.
    canvas = raster.Canvas(120, 30, WHITE, False)
    canvas.texts([(5, 20, "run\udc80.json", 13, BLACK)])
    assert (canvas.image8() < 128).any()


def test_canvases_of_one_size_share_a_scratch_left_clean():
    first = raster.Canvas(50, 40, WHITE, False)
    first.capsules([[5, 5]], [[45, 35]], 3.0, BLACK, opacity=0.5)
    first.discs([[20, 20]], 4.0, BLACK)
    first.texts([(5, 30, "fk", 13, BLACK)])
    second = raster.Canvas(50, 40, WHITE, False)
    assert second.coverage is first.coverage and not second.coverage.any()
    second.capsules([[5, 5]], [[45, 35]], 3.0, BLACK, opacity=0.5)
    alone = raster.Canvas(50, 40, WHITE, False)
    alone.coverage = np.zeros(50 * 40, dtype=np.float32)            # a fresh one
    alone.capsules([[5, 5]], [[45, 35]], 3.0, BLACK, opacity=0.5)
    np.testing.assert_array_equal(second.image8(), alone.image8())


def test_discs_over_the_edges_are_clipped_not_wrapped():
    canvas = raster.Canvas(40, 30, WHITE, False)
    canvas.discs([[1.2, 15.0], [39.5, 2.0], [20.0, 29.8]], 3.0, BLACK)
    cover = ink(canvas)
    inside = raster.Canvas(40, 30, WHITE, False)
    inside.discs([[20.0, 15.0]], 3.0, BLACK)
    assert cover[13:18, 36:40].sum() == 0                   # the left disc does not come back on the right
    assert cover[25:30, 0:3].sum() == 0 and cover[0:4, 0:3].sum() == 0
    assert 0.25 < cover[10:21, 0:6].sum() / ink(inside).sum() < 0.75      # about half of it is on the canvas
