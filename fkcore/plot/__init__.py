"""Skeleton plots drawn with ``fkcore.raster``, written with ``fkcore.images``.

Orthographic views of joint world positions: bones as anti-aliased lines,
joints as dots, roots as larger dots with a ring, end effectors as rings;
chains coloured with the colour-blind safe Okabe-Ito palette (left limbs
orange, right limbs blue, others from the rest of the palette, the trunk in
grey). Each panel has a title, an axis gizmo and a scale bar in the
hierarchy's length unit (a contact sheet shares one of each, as its panels
share one scale). Nothing depends on a display or a GPU, and the same input
gives the same bytes.

The modules, one job each: ``spec`` (what to plot: ``PlotSpec``),
``layout`` (views, cameras, projection, fitting, a contact sheet's
panels), ``labels`` (where joint labels go), ``marks`` (what is drawn:
bones, joints, colours, traces, silhouettes, gizmo, scale bar) and
``canvas`` (``render``: marks to pixels).

    spec = PlotSpec(640, 360, parse_views("front,side", "y"), "y")
    write_png("out.png", render(skeleton, positions, spec))
"""

from __future__ import annotations

from ..images import write_frames, write_png
from .canvas import render
from .figure import Figure
from .labels import LABEL_SIZE
from .layout import NAMED_VIEWS, auto_view, camera, parse_views
from .marks import chain_colors, nice_length
from .spec import PlotSpec

__all__ = ["Figure", "LABEL_SIZE", "NAMED_VIEWS", "PlotSpec", "auto_view", "camera", "chain_colors", "nice_length",
           "parse_views", "render", "write_frames", "write_png"]
