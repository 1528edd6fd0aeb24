"""Texts, joint dots, rings and the scale bar stand out on any background:
dark ink on a light one, light ink on a dark one (found in a fresh-clone
walk-through: on --background 0.1,0.1,0.1 they were dark grey on black),
and a figure with no extent is drawn at a sane scale."""

import numpy as np
import pytest

import fkcore
from fkcore import plot
from fkcore.plot import layout


def rendered(background):
    from tests.conftest import SAMPLES

    scene = fkcore.load(SAMPLES / "humanoid" / "humanoid.json")
    positions = fkcore.forward(scene.skeleton)[..., 3, :3]
    spec = plot.PlotSpec(400, 300, [("front", 0.0, 0.0)], "y", background=background, title="humanoid.json")
    return scene, positions, spec, plot.render(scene.skeleton, positions, spec).astype(float) / 255


def joint_windows(scene, positions, spec, image):
    scale, cx, cy, _ = layout.fit(positions, [0], spec, 0.0, 0.0, 400, 300)
    px = 200 + (positions[0, :, 0] - cx) * scale
    py = 17 + 150 - (positions[0, :, 1] - cy) * scale
    return [image[int(round(y)) - 3:int(round(y)) + 4, int(round(x)) - 3:int(round(x)) + 4, :3]
            for x, y in zip(px, py)]


@pytest.mark.parametrize("background, dark", [((1.0, 1.0, 1.0), False), ((0.1, 0.1, 0.1), True),
                                              ((0.05, 0.1, 0.3), True), ((0.9, 0.85, 0.6), False)])
def test_ink_contrasts_with_the_background(background, dark):
    scene, positions, spec, image = rendered(background)
    title = image[6:24, 6:120, :3]          # "humanoid.json" at the top left
    # the title's strongest pixels are far from the background, on its far side
    contrast = title.max() if dark else title.min()
    assert abs(contrast - np.mean(background)) > 0.6
    for j, window in enumerate(joint_windows(scene, positions, spec, image)):
        # a dot or ring at every joint, in the ink (bones have colours of their own)
        ink = window.mean(axis=2)
        assert (ink.max() > 0.75) if dark else (ink.min() < 0.3), scene.skeleton.names[j]


def test_a_transparent_plot_keeps_dark_ink():
    spec = plot.PlotSpec(background=(0.0, 0.0, 0.0), transparent=True)
    assert spec.ink == plot.marks.DARK


@pytest.mark.parametrize("where", [(0.0, 0.0, 0.0), (1e6, -3e5, 2.0)])
def test_a_figure_with_no_extent_is_shown_one_unit_across(where):
    # one joint, or all at one spot (found in a fresh-clone walk-through:
    # a scale bar of "2e-10 m" across the whole panel, over the axes)
    spec = plot.PlotSpec(400, 300)
    positions = np.array([[where, where]], dtype=float)
    scale, cx, cy, span = layout.fit(positions, [0], spec, 0.0, 0.0, 400, 300)
    assert span == 1.0 and (cx, cy) == pytest.approx(where[:2])
    bar = plot.marks.nice_length(span) * scale
    assert 20 < bar < 200


def test_a_tiny_figure_is_still_fitted_by_its_own_extent():
    spec = plot.PlotSpec(400, 300)
    positions = np.array([[(0.0, 0.0, 0.0), (0.0, 2e-6, 0.0)]])     # a two-micrometre chain
    scale, _, _, span = layout.fit(positions, [0], spec, 0.0, 0.0, 400, 300)
    assert span == pytest.approx(2e-6) and 2e-6 * scale > 100


def test_views_side_by_side_share_one_scale():
    # found in a fresh-clone walk-through: front, side and top had scale
    # bars of 0.5 m over 68 pixels, 0.5 m over 130 and 0.2 m
    from tests.conftest import SAMPLES

    scene = fkcore.load(SAMPLES / "humanoid" / "humanoid.json")
    positions = fkcore.forward(scene.skeleton)[..., 3, :3]
    views = plot.parse_views("front,side,top", "y")
    image = plot.render(scene.skeleton, positions, plot.PlotSpec(960, 360, views, "y"))
    bar_row = image[360 - 22, :, :3].max(axis=1) < 100          # the bars' dark line, one per panel
    lengths = [int(bar_row[v * 320:(v + 1) * 320].sum()) for v in range(3)]
    assert min(lengths) > 20 and max(lengths) - min(lengths) <= 1, lengths
