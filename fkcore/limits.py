"""How much one input may make fk read, allocate or draw: the limits, in one place.

A small hostile file can ask for anything (an accessor of 300 million
elements, a stage ending at time code 1e7, a 20,000-joint chain); fk checks
every such request against these limits before it reads or allocates, and
refuses with a message naming the limit and the option that raises it.
The command line sets them from its options (``--max-frames``, ...);
library users may change ``LIMITS`` directly.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError


@dataclass
class Limits:
    input_mib: int = 1024            # one input file or stream, read whole      (--max-input-mib)
    frames: int = 1_000_000          # frames sampled, read or drawn at once     (--max-frames)
    elements: int = 100_000_000      # vertices, accessor elements, points, ... (--max-elements)
    pixels: int = 100_000_000        # pixels one plot draws, all frames of a GIF (--max-pixels)

    @property
    def input_bytes(self) -> int:
        return self.input_mib << 20


LIMITS = Limits()

OPTIONS = {"input_mib": "--max-input-mib", "frames": "--max-frames", "elements": "--max-elements",
           "pixels": "--max-pixels"}


def over(limit: str, wanted: int, what: str, source: str | None) -> InputError:
    """The error for asking ``wanted`` of ``limit`` (a field of Limits): it
    names what was asked, the limit and the option that raises it."""
    allowed = getattr(LIMITS, limit)
    return InputError(f"{what}: {wanted:,} is over fk's limit of {allowed:,} ({OPTIONS[limit]} raises it)",
                      source)


def check(limit: str, wanted: int, what: str, source: str | None) -> int:
    """``wanted`` when it is within ``limit``; else the InputError of ``over``."""
    if wanted > getattr(LIMITS, limit):
        raise over(limit, wanted, what, source)
    return wanted


class Allowance:
    """A limit spent a request at a time (the pixels a plot's mesh fills,
    over all frames of a GIF): ``spend`` refuses the request that would
    take the total past ``times`` the limit, naming both."""

    def __init__(self, limit: str, what: str, source: str | None = None, times: int = 1):
        self.limit, self.what, self.source, self.times = limit, what, source, times
        self.spent = 0

    def spend(self, amount: int) -> None:
        total = self.spent + int(amount)
        allowed = self.times * getattr(LIMITS, self.limit)
        if total > allowed:
            option = OPTIONS[self.limit]
            how = f"{option} raises it" if self.times == 1 else f"{self.times} x {option}, which raises it"
            raise InputError(f"{self.what}: {total:,} is over fk's limit of {allowed:,} ({how})", self.source)
        self.spent = total


# A mesh covers some pixels several times (front and back, folds), each
# filled anew: its fill may take this many times the pixels a plot draws.
MESH_FILLS_PER_PIXEL = 4


def mesh_fill(source: str | None = None) -> Allowance:
    """What a plot's mesh silhouettes may fill, overlaps counted each time:
    MESH_FILLS_PER_PIXEL x --max-pixels (filling takes some 20-40 ns a pixel:
    the default allows about ten seconds)."""
    return Allowance("pixels", "pixels filled by the mesh's triangles, each overlap counted", source,
                     times=MESH_FILLS_PER_PIXEL)


# A stroke's pixels are found by testing a window around its axis (the
# columns along it, a few rows across), and dots by their stamps: the
# tested samples of a plot's strokes may be this many times --max-pixels.
# (A 1,000-frame contact sheet of a 1,000-joint chain on 8192x8192 tests
# 16 M; CesiumMan's sheet at 30 fps 1.6 M.)
STROKE_SAMPLES_PER_PIXEL = 2


def stroke_reach(source: str | None = None) -> Allowance:
    """What a plot's strokes (bones, dots, traces) may test, overlaps counted
    each time: STROKE_SAMPLES_PER_PIXEL x --max-pixels (some 50-150 ns a
    sample: the default allows ten to thirty seconds). A contact sheet of
    a thousand frames of a thousand long bones is refused, not drawn for minutes."""
    return Allowance("pixels", "pixels tested for the strokes (bones, dots, traces), each overlap counted",
                     source, times=STROKE_SAMPLES_PER_PIXEL)


class PlotWork:
    """What one plot may draw, for all of a GIF's frames together: ``fill``
    for its meshes' triangles, ``strokes`` for its bones, dots and traces,
    ``labels`` (array elements, --max-elements) for placing joint labels."""

    __slots__ = ("fill", "strokes", "labels")

    def __init__(self, source: str | None = None):
        self.fill = mesh_fill(source)
        self.strokes = stroke_reach(source)
        self.labels = Allowance("elements", "joint labels: the overlaps measured to place them, all frames",
                                source)


def check_posing(frames: int, joints: int, source: str | None) -> None:
    """Posing ``frames`` x ``joints`` makes arrays of 16 numbers per joint
    and frame (world and local matrices): counted against the element limit
    before they are allocated."""
    check("elements", frames * joints * 16, f"{frames:,} frames x {joints:,} joints x 16 matrix numbers", source)


def check_posed_vertices(frames: int, vertices: int, source: str | None) -> None:
    """Posed meshes hold 3 numbers per vertex and frame (and as many for
    normals): counted against the element limit before posing."""
    check("elements", frames * vertices * 3, f"{frames:,} frames x {vertices:,} vertices x 3 coordinates", source)
