"""What a plot shows and how: the options ``fk plot`` parses, in one object."""

from __future__ import annotations


class PlotSpec:
    """Image size in pixels; views [(label, azimuth, elevation)] in degrees
    (``layout.parse_views``); the world's up axis; background RGB in [0, 1]
    (or a transparent image); joint labels; a contact sheet (``grid``); the
    joints whose paths to trace; how many frames an onion skin draws; the
    title; the hierarchy's length unit, for the scale bar."""

    def __init__(self, width=1024, height=768, views=(("front", 0.0, 0.0),), up="y", background=(1.0, 1.0, 1.0),
                 transparent=False, labels=False, grid=False, trace=(), onion=8, title="", unit=None):
        self.width, self.height = width, height
        self.views, self.up = list(views), up
        self.background, self.transparent = background, transparent
        self.labels, self.grid, self.trace, self.onion = labels, grid, list(trace), onion
        self.title, self.unit = title, unit

    @property
    def ink(self) -> tuple:
        """The colour of texts, joint dots, rings and the scale bar: dark on
        a light background (and a transparent one), light on a dark one."""
        from .marks import DARK, LIGHT_INK

        r, g, b = self.background
        dark_background = not self.transparent and 0.2126 * r + 0.7152 * g + 0.0722 * b < 0.5
        return LIGHT_INK if dark_background else DARK
