"""Findings of the fourth bug hunt: each test failed before its fix."""

from __future__ import annotations

import numpy as np

from fkcore.raster import triangles as raster_triangles
from tests.hostile import assert_refused, run_in_process


def _urdf_of_visuals(folder, visuals: list[str], name="robot.urdf"):
    """A one-link URDF carrying ``visuals`` (each a <visual> element)."""
    path = folder / name
    path.write_text('<robot name="r"><link name="base">' + "".join(visuals) + "</link></robot>")
    return path


# -- plot --mesh: the fill's bands are weighed -----------------------------------------------------------------------

def test_a_needle_spends_the_pixels_of_the_bands_it_makes_as_wide_as_the_canvas():
    """A needle from corner to corner has no area and a few hundred rows,
    but every band of pixel rows it reaches is as wide as its box: the box
    filter passes over the whole canvas for it (9 ms at 1024x768, 0.4 s at
    8192x8192), and that was not weighed."""
    size = (1024, 768)
    needle = np.array([[[0.0, 0.0], [1024.0, 768.0], [1024.0, 768.01]]])
    spent = []
    raster_triangles.triangle_cover(needle, np.ones((1, 3)), size, spend=spent.append)
    assert len(spent) == 1 and spent[0] >= 1024 * 768


def test_a_mesh_of_many_needles_is_refused_not_filled_for_minutes(tmp_path):
    """1,000 thin boxes seen diagonally (a 100 kB URDF) took 46 s at 4096x4096
    in two views, weighed as a few million pixels."""
    visual = ('<visual><origin rpy="0.785 0 0"/><geometry><box size="0.001 0.001 10"/></geometry></visual>')
    robot = _urdf_of_visuals(tmp_path, [visual] * 100)
    out = tmp_path / "needles.png"
    options = ["--mesh", "--view", "side", "--size", "400x400", "--max-pixels", "1000000"]
    line = assert_refused(run_in_process("plot", robot, *options, "-o", out), robot)
    assert "pixels filled by the mesh's triangles" in line and "--max-pixels" in line
    assert not out.exists()
    few = _urdf_of_visuals(tmp_path, [visual] * 2, "few.urdf")          # the same needles, a few: drawn
    assert run_in_process("plot", few, *options, "-o", out, "-q").code == 0 and out.stat().st_size > 0
