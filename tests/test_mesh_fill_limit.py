"""A plot's mesh fill is weighed before it is drawn: thousands of large
triangles over each other (a hostile or broken mesh) are refused under
--max-pixels in one line, not filled for minutes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fkcore import limits
from fkcore.errors import InputError
from fkcore.raster import Canvas
from fkcore.raster import triangles as raster_triangles
from tests.conftest import run_fk


def _stacked_triangles(folder, n: int):
    """A JSON hierarchy whose one joint carries an OBJ of ``n`` large
    triangles, one behind the other (each a little apart, so none is
    merged away on loading)."""
    lines = []
    for i in range(n):
        e = i * 1e-4
        lines += [f"v {-1 + e} -1 {e}", f"v {1} {-1 + e} {e}", f"v 0 {1 + e} {e}"]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(n)]
    (folder / "slab.obj").write_text("\n".join(lines) + "\n")
    path = folder / "slab.json"
    path.write_text(json.dumps({"joints": [{"name": "root", "rotate": "y", "geometry": {"shape": "mesh", "file": "slab.obj"}}]}))
    return path


def _covered_samples(points, size):
    """Samples a fill paints, counted the slow way: every triangle alone."""
    s = raster_triangles.TRIANGLE_SUPERSAMPLE
    total = 0
    for tri in points:
        found = raster_triangles.triangle_cover(tri[None], np.ones((1, 3)), size)
        total += 0 if found is None else float(found[2].sum()) * s * s
    return total / (s * s)


def test_the_fill_work_is_the_pixels_each_triangle_covers_overlaps_counted():
    rng = np.random.default_rng(3)
    size = (120, 90)
    points = rng.uniform(-30, 150, size=(40, 3, 2))
    s = raster_triangles.TRIANGLE_SUPERSAMPLE
    work = raster_triangles.fill_work(points * s, size, s)
    covered = _covered_samples(points, size)
    # what the fill does is covered pixels plus a row's set-up each: never less, and not far more
    assert covered <= work <= 1.5 * covered + 40 * size[1]
    # twice the triangles, twice the work: overlaps count each time
    assert raster_triangles.fill_work(np.concatenate([points, points]) * s, size, s) in (2 * work - 1, 2 * work,
                                                                                          2 * work + 1)
    # off the canvas: none
    assert raster_triangles.fill_work(points * s + 10_000, size, s) == 0


def test_an_allowance_is_spent_over_several_canvases_and_refuses_before_drawing(monkeypatch):
    monkeypatch.setattr(limits.LIMITS, "pixels", 60_000)
    work = limits.PlotWork("model.json")
    allowance = work.fill
    big = np.array([[[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]]])          # 5,000 pixels and its rows
    first = Canvas(100, 100, (1.0, 1.0, 1.0), False, work)
    first.triangles(big, np.full((1, 3), 0.5))
    spent = allowance.spent
    # the box filter's pass over its bands (the whole 100 x 100 canvas), the call's set-up, its triangle's
    bands = 100 * 100 + raster_triangles.TRIANGLE_SETUP_WORK + raster_triangles.TRIANGLE_WORK
    assert 5_000 + bands <= spent <= 5_400 + bands
    for _ in range(6):                  # the next canvases draw on what is left of one allowance
        canvas = Canvas(100, 100, (1.0, 1.0, 1.0), False, work)
        canvas.triangles(big, np.full((1, 3), 0.5))
    assert allowance.spent == 7 * spent
    last = Canvas(100, 100, (1.0, 1.0, 1.0), False, work)
    many = np.repeat(big, 100, axis=0)
    s = raster_triangles.TRIANGLE_SUPERSAMPLE
    asked = raster_triangles.fill_work(many * s, (100, 100), s) + bands + 99 * raster_triangles.TRIANGLE_WORK
    assert 99 * (spent - bands) <= asked - bands - 99 * raster_triangles.TRIANGLE_WORK <= 101 * (spent - bands)
    with pytest.raises(InputError) as refused:
        last.triangles(many, np.full((100, 3), 0.5))
    assert refused.value.source == "model.json"
    assert refused.value.message == (
        f"pixels filled by the mesh's triangles, each overlap counted: {7 * spent + asked:,} is over "
        "fk's limit of 240,000 (4 x --max-pixels, which raises it)")
    assert (last.pixels == 255).all()                   # refused before anything was drawn
    assert allowance.spent == 7 * spent


def test_a_mesh_of_many_stacked_large_triangles_is_one_line_and_no_file(tmp_path):
    hierarchy = _stacked_triangles(tmp_path, 300)
    out = tmp_path / "slab.png"
    done = run_fk("plot", hierarchy, "--mesh", "--size", "400x300", "--max-pixels", "1000000", "-o", out)
    assert done.returncode == 2
    lines = done.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fk: error: {hierarchy}: pixels filled by the mesh's triangles")
    assert "(4 x --max-pixels, which raises it)" in lines[0]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["slab.json", "slab.obj"]
    # the same mesh of a few triangles is drawn under the same limit
    few = _stacked_triangles(tmp_path, 3)
    assert run_fk("plot", few, "--mesh", "--size", "400x300", "--max-pixels", "1000000", "-o", out,
                  "-q").returncode == 0
    assert out.stat().st_size > 0


def test_a_gifs_frames_share_one_fill_allowance(tmp_path):
    """Each frame alone is within the limit, all of them are not."""
    hierarchy = _stacked_triangles(tmp_path, 40)
    angles = tmp_path / "turn.csv"
    angles.write_text("frame,root\n" + "".join(f"{f},{5 * f}\n" for f in range(8)))
    single = tmp_path / "one.csv"
    single.write_text("frame,root\n0,15\n")
    one = tmp_path / "one.png"
    common = ["--mesh", "--size", "200x150", "--max-pixels", "250000"]
    assert run_fk("plot", hierarchy, "-a", single, *common, "-o", one, "-q").returncode == 0
    gif = tmp_path / "turn.gif"
    done = run_fk("plot", hierarchy, "-a", angles, *common, "-o", gif)
    assert done.returncode == 2, done.stderr
    assert "pixels filled by the mesh's triangles" in done.stderr.decode()
    assert not gif.exists()
