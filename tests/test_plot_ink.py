"""Texts, joint dots, rings and the scale bar stand out on any background:
dark ink on a light one, light ink on a dark one (found in a fresh-clone
walk-through: on --background 0.1,0.1,0.1 they were dark grey on black)."""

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
