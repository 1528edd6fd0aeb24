"""Images compared pixel by pixel as OpenImageIO's idiff does: a pixel
fails above a threshold in any channel, and a fraction of pixels may fail.
A NaN pixel of a float image never passes."""

from __future__ import annotations

import numpy as np

from .. import diagnostics
from ..images import read_image
from .comparison import Comparison


def compare_images(a, b, pixel_threshold, fail_fraction) -> Comparison:
    import OpenImageIO as oiio

    bufs = [read_image(a), read_image(b)]
    sa, sb = bufs[0].spec(), bufs[1].spec()
    if (sa.width, sa.height, sa.nchannels) != (sb.width, sb.height, sb.nchannels):
        return Comparison(False, f"images differ in size: {sa.width}x{sa.height}x{sa.nchannels} against "
                                 f"{sb.width}x{sb.height}x{sb.nchannels}")
    with diagnostics.library_output():
        result = oiio.ImageBufAlgo.compare(bufs[0], bufs[1], pixel_threshold, pixel_threshold)
    total = sa.width * sa.height
    # OpenImageIO counts a NaN pixel as passing (NaN > threshold is false)
    nfail = int(result.nfail) + _nan_pixels_passed(bufs, pixel_threshold)
    fraction = nfail / total
    worst = [{"x": int(result.maxx), "y": int(result.maxy), "channel": int(result.maxc), "error": float(result.maxerror)}]
    text = (f"{nfail} of {total} pixels ({fraction:.2%}) differ by more than {pixel_threshold:.3g}; "
            f"largest {result.maxerror:.3g} at ({result.maxx}, {result.maxy})")
    if fraction > fail_fraction or nfail > int(result.nfail):
        return Comparison(False, "images differ: " + text, worst)
    return Comparison(True, "images equal within tolerance: " + text, worst)


def _nan_pixels_passed(bufs, threshold) -> int:
    """Pixels with a NaN channel in either float image that OpenImageIO did
    not already fail on another channel: NaN is never equal to anything."""
    import OpenImageIO as oiio

    if not any(buf.spec().format.basetype in (oiio.FLOAT, oiio.HALF, oiio.DOUBLE) for buf in bufs):
        return 0
    pa, pb = (np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float64) for buf in bufs)
    nan = np.any(np.isnan(pa) | np.isnan(pb), axis=-1)
    with np.errstate(invalid="ignore"):
        failed = np.any(np.abs(pa - pb) > threshold, axis=-1)
    return int(np.count_nonzero(nan & ~failed))
