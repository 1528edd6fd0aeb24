"""fkcore.raster.triangles: mesh silhouettes filled row by row of samples,
checked against a brute-force test of every sample, the top-left rule on
shared edges, and input that is degenerate, off the canvas, not finite or huge."""

import os
import platform
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fkcore import raster
from fkcore.raster import triangles

S = triangles.TRIANGLE_SUPERSAMPLE


def dense(found, size):
    """triangle_cover's pixels as (H, W) coverage and (H, W, 3) colour."""
    w, h = size
    cover, rgb = np.zeros(w * h, np.float32), np.zeros((w * h, 3), np.float32)
    if found is not None:
        idx, colour, c = found
        cover[idx], rgb[idx] = c, colour
    return cover.reshape(h, w), rgb.reshape(h, w, 3)


def sample_winners(points, size):
    """(H * S, W * S): 1 + the last triangle whose edge functions take each
    sample centre (the top-left rule on edges), 0 for none."""
    w, h = size
    jj, ii = np.mgrid[0:h * S, 0:w * S] + 0.5
    winner = np.zeros((h * S, w * S), dtype=np.int64)
    for t, tri in enumerate(np.asarray(points, dtype=float) * S):
        a, b, c = tri
        if (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]) < 0:
            b, c = c, b
        inside = np.ones_like(winner, dtype=bool)
        for p, q in ((a, b), (b, c), (c, a)):
            edge = (q[0] - p[0]) * (jj - p[1]) - (q[1] - p[1]) * (ii - p[0])
            inside &= (edge > 0) | ((edge == 0) & (q[1] < p[1] or (q[1] == p[1] and q[0] > p[0])))
        winner[inside] = t + 1
    return winner


def brute_force(points, shades, size):
    """Every sample centre tested against every triangle with edge
    functions (the last triangle covering a sample wins), box-filtered."""
    w, h = size
    winner = sample_winners(points, size)
    colour = np.concatenate([np.zeros((1, 3)), np.asarray(shades, dtype=float)])
    cover = (winner > 0).reshape(h, S, w, S).mean(axis=(1, 3))
    rgb = colour[winner].reshape(h, S, w, S, 3).mean(axis=(1, 3))
    return cover, rgb


@pytest.mark.parametrize("seed", range(8))
def test_rows_of_spans_cover_the_samples_a_test_of_every_sample_finds(seed):
    # overlapping triangles of every size and orientation, some reaching off the canvas
    rng = np.random.default_rng(seed)
    size = (37, 29)
    n = int(rng.integers(1, 25))
    centres = rng.uniform(-5, 42, (n, 1, 2))
    points = centres + rng.normal(0, rng.choice([0.7, 3.0, 12.0]), (n, 3, 2))
    shades = rng.uniform(0, 1, (n, 3))
    cover, rgb = dense(triangles.triangle_cover(points, shades, size), size)
    want_cover, want_rgb = brute_force(points, shades, size)
    np.testing.assert_array_equal(np.rint(cover * S * S), np.rint(want_cover * S * S))
    np.testing.assert_allclose(rgb, want_rgb, atol=1e-6)


def half_sample_grid(k):
    """Pixel coordinates on a grid of half a sample: sample centres fall on edges."""
    return k / (2.0 * S)


@st.composite
def fanned_rectangles(draw):
    """A rectangle (on the half-sample grid) cut into a fan of triangles
    from a point inside it to points along its sides."""
    x0, x1 = sorted(draw(st.lists(st.integers(-8, 80), min_size=2, max_size=2, unique=True)))
    y0, y1 = sorted(draw(st.lists(st.integers(-8, 66), min_size=2, max_size=2, unique=True)))
    if x1 - x0 < 2 or y1 - y0 < 2:
        x1, y1 = x0 + 2 + abs(x1 - x0), y0 + 2 + abs(y1 - y0)
    centre = (draw(st.integers(x0 + 1, x1 - 1)), draw(st.integers(y0 + 1, y1 - 1)))

    def along(lo, hi):
        return sorted(draw(st.sets(st.integers(lo + 1, hi - 1), max_size=3))) if hi - lo > 1 else []

    ring = ([(x, y0) for x in [x0] + along(x0, x1)] + [(x1, y) for y in [y0] + along(y0, y1)]
            + [(x, y1) for x in [x1] + along(x0, x1)[::-1]] + [(x0, y) for y in [y1] + along(y0, y1)[::-1]])
    fan = [[centre, ring[k], ring[(k + 1) % len(ring)]] for k in range(len(ring))]
    return (x0, y0, x1, y1), half_sample_grid(np.array(fan, dtype=float))


@settings(max_examples=150, deadline=None)
@given(fanned_rectangles())
def test_triangles_sharing_edges_take_each_sample_once(case):
    # Drawn one at a time, the fan's triangles add up to the rectangle's
    # samples exactly: none taken twice on an edge they share, none missed;
    # on the rectangle's own sides the left and top take their samples.
    (x0, y0, x1, y1), fan = case
    size = (12, 10)
    total = np.zeros(size[0] * size[1])
    for tri in fan:
        found = triangles.triangle_cover(tri[None], [[0.5, 0.5, 0.5]], size)
        if found is not None:
            np.add.at(total, found[0], np.rint(found[2] * S * S))

    def taken(lo, hi, n):                    # sample centres k + 0.5 in [lo, hi), both in half samples
        k = np.arange(n * S)
        return (lo <= 2 * k + 1) & (2 * k + 1 < hi)
    inside = np.outer(taken(y0, y1, size[1]), taken(x0, x1, size[0]))
    per_pixel = inside.reshape(size[1], S, size[0], S).sum(axis=(1, 3))
    np.testing.assert_array_equal(total.reshape(size[1], size[0]), per_pixel)


# Pairs on the half-sample grid (in half samples) where an edge evaluated
# from its two ends in different orders crosses a row of samples a last bit
# either side of a sample centre: found by search, kept as they are.
SHARED_EDGE_PAIRS = [([-2, 72], [52, 26], [68, 62], [57, 12]), ([58, 52], [-8, 22], [34, 70], [63, 15]),
                     ([15, 19], [0, 9], [77, 70], [60, 33])]


@pytest.mark.parametrize("p, q, r1, r2", SHARED_EDGE_PAIRS)
def test_two_triangles_agree_to_the_last_bit_on_the_edge_they_share(p, q, r1, r2):
    size = (12, 10)
    pair = half_sample_grid(np.array([[p, q, r1], [q, p, r2]], dtype=float))
    apart = np.zeros(size[0] * size[1])
    for tri in pair:
        found = triangles.triangle_cover(tri[None], [[0.5, 0.5, 0.5]], size)
        np.add.at(apart, found[0], np.rint(found[2] * S * S))
    together = np.zeros(size[0] * size[1])
    found = triangles.triangle_cover(pair, [[0.5, 0.5, 0.5]] * 2, size)
    together[found[0]] = np.rint(found[2] * S * S)
    np.testing.assert_array_equal(apart, together)          # no sample on the shared edge taken twice


def test_a_square_takes_the_samples_on_its_left_and_top_sides_only():
    # sides through the centres of samples 0 and 6: samples 0-5 both ways,
    # the 2 x 2 pixels they make up, not 7 x 7 samples reaching into a third
    square = half_sample_grid(np.array([[[1, 1], [13, 1], [13, 13]], [[1, 1], [13, 13], [1, 13]]], dtype=float))
    cover, _ = dense(triangles.triangle_cover(square, [[0, 0, 0]] * 2, (8, 8)), (8, 8))
    expected = np.zeros((8, 8))
    expected[:2, :2] = 1.0
    np.testing.assert_array_equal(cover, expected)


def test_degenerate_off_canvas_and_not_finite_triangles_draw_nothing():
    size = (20, 16)
    nothing = [
        [[2, 2], [10, 10], [18, 18]],                     # collinear
        [[5, 5], [5, 5], [9, 2]],                         # two corners in one place
        [[-30, 2], [-10, 3], [-20, 12]],                  # left of the canvas
        [[2, 40], [10, 30], [18, 45]],                    # below it
        [[np.nan, 2], [10, 3], [5, 12]],
        [[1, 2], [np.inf, 3], [5, 12]],
        [[1, 2], [10, -np.inf], [5, 12]],
        [[-1e300, -1e300], [1e300, -1e300], [0, 1e300]],  # beyond TRIANGLE_FARTHEST: no meaningful edge
    ]
    for tri in nothing:
        assert triangles.triangle_cover([tri], [[0, 0, 0]], size) is None, tri
    drawn = [[3.2, 2.1], [15.7, 4.4], [8.3, 13.9]]
    alone = dense(triangles.triangle_cover([drawn], [[0.2, 0.4, 0.6]], size), size)
    among = dense(triangles.triangle_cover(nothing + [drawn], [[0.9, 0.9, 0.9]] * len(nothing) + [[0.2, 0.4, 0.6]],
                                           size), size)
    np.testing.assert_array_equal(alone[0], among[0])
    np.testing.assert_array_equal(alone[1], among[1])


def test_huge_triangles_are_clipped_to_the_canvas_before_any_row_is_made():
    size = (40, 30)
    huge = [[[-1e12, -1e12], [1e12, -1e12], [0.0, 1e12]],       # covers the whole canvas
            [[-5e11, 15.2], [5e11, 15.2], [5e11, 1e12]]]        # its lower half, below a level edge
    tracemalloc.start()
    try:
        cover, rgb = dense(triangles.triangle_cover(huge, [[0.2, 0.4, 0.6], [0.8, 0.6, 0.4]], size), size)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2_000_000                     # a few arrays of the canvas's samples, not of the boxes
    np.testing.assert_array_equal(cover, 1.0)
    np.testing.assert_allclose(rgb[5, 20], [0.2, 0.4, 0.6], atol=1e-6)
    np.testing.assert_allclose(rgb[20, 20], [0.8, 0.6, 0.4], atol=1e-6)
    # the edge at 15.2: pixel row 15's samples at 15.17 above it, 15.5 and 15.83 below
    np.testing.assert_allclose(rgb[15, 20], (np.array([0.2, 0.4, 0.6]) + 2 * np.array([0.8, 0.6, 0.4])) / 3,
                               atol=1e-6)


def test_the_canvas_blends_only_the_pixels_the_triangles_reach():
    canvas = raster.Canvas(30, 20, (0.1, 0.2, 0.3), True)
    canvas.triangles([[[2.2, 3.1], [12.5, 4.0], [6.0, 15.8]]], [[1.0, 0.0, 0.0]])
    pixels = canvas.image8()
    assert (pixels[:, 14:, 3] == 0).all()                      # transparent where nothing was drawn
    assert pixels[8, 6, 3] == 255 and tuple(pixels[8, 6, :3]) == (255, 0, 0)
    edge = (pixels[..., 3] > 0) & (pixels[..., 3] < 255)
    assert edge.sum() > 20 and (pixels[edge][:, :3] == [255, 0, 0]).all()   # straight colour at soft edges


# -- bit for bit: the fill against every sample tested, box-filtered as the fill does it ----------------

def box_filtered(winner, shades, size):
    """Coverage (H, W) and colour (H, W, 3) in float32 as the fill makes
    them: a pixel whose S x S samples share one winner takes that colour as
    it is; the others add their samples' colours in order, row by row."""
    w, h = size
    colour = np.concatenate([np.zeros((1, 3), np.float32), np.clip(np.asarray(shades, np.float32), 0, 1)])
    samples = winner.reshape(h, S, w, S).transpose(0, 2, 1, 3).reshape(h, w, S * S)
    pure = (samples == samples[..., :1]).all(axis=-1)
    total = colour[samples[..., 0]].copy()
    for k in range(1, S * S):
        total += colour[samples[..., k]]
    cover = np.where(pure, samples[..., 0] > 0, np.count_nonzero(samples, axis=-1) / np.float32(S * S))
    rgb = np.where(pure[..., None], colour[samples[..., 0]], total / np.float32(S * S))
    return cover.astype(np.float32), rgb


def drawn(points, shades):
    """The triangles triangle_cover draws: finite and near, of some area, finitely shaded."""
    p = np.asarray(points, dtype=float) * S
    with np.errstate(invalid="ignore", over="ignore"):
        u, v = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        area = u[:, 0] * v[:, 1] - v[:, 0] * u[:, 1]
        return ((np.abs(p) <= triangles.TRIANGLE_FARTHEST).all(axis=(1, 2)) & (np.abs(area) > 1e-12)
                & np.isfinite(np.asarray(shades, dtype=float)).all(axis=1))


def mixed_scene(rng, size):
    """Triangles of every size in two clusters far apart (bands with nothing
    between them), slivers, one over the whole canvas and one mostly off it,
    shades outside 0..1, and triangles that draw nothing."""
    w, h = size
    n = int(rng.integers(5, 30))
    centres = np.where(rng.random((n, 1, 1)) < 0.5, [[[0.2 * w, 0.15 * h]]], [[[0.8 * w, 0.85 * h]]])
    points = centres + rng.normal(0, rng.choice([0.4, 2.0, 8.0], (n, 1, 1)), (n, 3, 2))
    slivers = rng.uniform(0, [w, h], (4, 3, 2))
    slivers[:, 1] = slivers[:, 0] + rng.normal(0, 0.05, (4, 2))         # two corners a twentieth of a pixel apart
    extra = np.array([[[-1e6, -1e6], [1e6, -1e6], [0.0, 1e6]],          # the whole canvas
                      [[-40.0, 3.0], [w * 0.3, h * 0.5], [-15.0, h + 20.0]],
                      [[np.nan, 1.0], [3.0, 4.0], [5.0, 1.0]],
                      [[1e300, 0.0], [0.0, 1e300], [1e300, 1e300]],
                      [[2.0, 2.0], [2.0, 2.0], [9.0, 4.0]]])
    points = np.concatenate([points[: n // 2], slivers, extra[int(rng.integers(0, 2)):], points[n // 2:]])
    shades = rng.uniform(-0.2, 1.2, (len(points), 3))
    shades[int(rng.integers(0, len(points)))] = np.nan
    return points, shades


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("band_rows, block_rows, block_samples", [(64, 1 << 14, 1 << 18), (3, 50, 40), (1, 7, 300)])
def test_coverage_and_colour_are_those_of_every_sample_tested_bit_for_bit(seed, band_rows, block_rows, block_samples,
                                                                         monkeypatch):
    # bands of 3 and 1 pixel rows: many bands, of different widths, some empty; small blocks of rows and
    # chunks of samples: trapezoids split across blocks, chunks of a few trapezoids, and one trapezoid
    # of more samples than a chunk painted span by span
    monkeypatch.setattr(triangles, "TRIANGLE_BAND_ROWS", band_rows)
    monkeypatch.setattr(triangles, "TRIANGLE_BLOCK_ROWS", block_rows)
    monkeypatch.setattr(triangles, "TRIANGLE_BLOCK_SAMPLES", block_samples)
    rng = np.random.default_rng(seed)
    size = (61, 47)
    points, shades = mixed_scene(rng, size)
    cover, rgb = dense(triangles.triangle_cover(points, shades, size), size)
    keep = drawn(points, shades)
    want_cover, want_rgb = box_filtered(sample_winners(points[keep], size), shades[keep], size)
    np.testing.assert_array_equal(cover, want_cover)
    np.testing.assert_array_equal(rgb, want_rgb)


def test_bands_as_wide_as_the_region_when_triangle_boxes_are_too_many(monkeypatch):
    rng = np.random.default_rng(5)
    size = (61, 47)
    points, shades = mixed_scene(rng, size)
    monkeypatch.setattr(triangles, "TRIANGLE_BAND_ROWS", 2)
    narrow = triangles.triangle_cover(points, shades, size)
    monkeypatch.setattr(triangles, "TRIANGLE_BAND_BOXES", 0)
    wide = triangles.triangle_cover(points, shades, size)
    for a, b in zip(narrow, wide):
        np.testing.assert_array_equal(a, b)


def test_corners_sorted_top_to_bottom_keep_ties_in_their_order():
    rng = np.random.default_rng(0)
    tri = rng.integers(0, 3, (500, 3, 2)).astype(float)          # many corners level with another
    tri[:, :, 0] += np.arange(3)                                 # tell the corners apart by x
    order = np.argsort(tri[..., 1], axis=1, kind="stable")
    want = np.take_along_axis(tri, order[..., None], axis=1)
    got = np.stack([np.stack(c, axis=-1) for c in triangles._top_to_bottom(tri)], axis=1)
    np.testing.assert_array_equal(got, want)


def test_mixed_pixels_are_those_whose_samples_differ():
    rng = np.random.default_rng(1)
    h, w = 9, 11
    # mostly uniform pixels, some with one sample changed, anywhere in the pixel
    winner = np.repeat(np.repeat(rng.integers(0, 3, (h, w)), S, axis=0), S, axis=1).astype(np.uint16)
    changed = rng.random((h, w)) < 0.3
    for py, px in zip(*np.nonzero(changed)):
        dy, dx = rng.integers(0, S, 2)
        winner[py * S + dy, px * S + dx] += 1
    np.testing.assert_array_equal(triangles._mixed(winner, S), changed)


KEPT_MEMORY_SCRIPT = """
import ctypes, resource, sys
# no transparent huge pages (prctl PR_SET_THP_DISABLE): numpy asks for them on arrays of 4 MiB and up,
# and one fault may then map 512 pages
assert ctypes.CDLL(None, use_errno=True).prctl(41, 1, 0, 0, 0) == 0
import numpy as np
from fkcore.raster import triangles
triangles.TRIANGLE_KEPT_MEMORY = int(sys.argv[1])
rng = np.random.default_rng(0)
points = rng.uniform([100, 100], [900, 650], (5000, 1, 2)) + rng.normal(0, 4, (5000, 3, 2))
shades = rng.uniform(0, 1, (5000, 3))
for _ in range(3):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    triangles.triangle_cover(points, shades, (1024, 768))
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(sys.platform != "linux" or platform.libc_ver()[0] != "glibc", reason="glibc's malloc")
def test_fills_after_the_first_reuse_their_memory_instead_of_faulting_it_in_again():
    # a fresh process: the third fill takes (almost) no page from the system, where without the block
    # handed back once it takes every page of its work arrays again. Whether it does without the block
    # hangs on where small blocks happen to lie when the fills begin: that moves with what the process
    # read before, its environment too (7,978 faults; 8 with a variable of 1,000 bytes more; pytest-xdist
    # adds some; -I keeps out the starting folder, first on sys.path, and PYTHON* variables). Both are
    # counted in the same environment: the first of a few, padded more each time, in which the third fill
    # without the block does fault its pages in again.
    def faults(kept, env):
        done = subprocess.run([sys.executable, "-I", "-B", "-c", KEPT_MEMORY_SCRIPT, str(kept)],
                              capture_output=True, check=True, env=env)      # -B: -I ignores PYTHONDONTWRITEBYTECODE
        return int(done.stdout)
    for padding in range(0, 1600, 200):
        env = {**os.environ, "MALLOC_LAYOUT_PADDING": "x" * padding}
        not_kept = faults(0, env)
        if not_kept > 500:
            break
    assert not_kept > 500                                    # the test sees the difference it is about
    kept = faults(triangles.TRIANGLE_KEPT_MEMORY, env)
    # (a handful in a quiet process; a few hundred after a long test run, the
    # kernel's state differing: a ratio, not a count, so that it never flakes)
    assert kept < not_kept / 4, (kept, not_kept)
