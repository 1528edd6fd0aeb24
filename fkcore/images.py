"""Reading and writing images: plots written as PNG with OpenImageIO
(imported when first used) or as animated GIF by ``fkcore.gif``, images
read with OpenImageIO for comparison.

Every step of a write is checked, and so is the written file's end: a full
disk or a file size limit must not pass for a written image. A read refuses
what is not a whole image with an InputError naming the file, and keeps
libpng's complaints off stderr.
"""

from __future__ import annotations

import errno
import os

import numpy as np

from . import diagnostics, limits
from .errors import InputError
from .files import checked_file

PNG_FILTER_NONE = 0x08          # libpng's PNG_FILTER_NONE
PNG_ZLIB_LEVEL = 3              # a fast zlib level: writing a plot matters more than a few percent of its size
# what the last bytes of a complete file are: libpng and giflib may report
# success on a short write (a full disk, a file size limit)
_TRAILERS = {".png": b"IEND\xaeB`\x82", ".gif": b"\x3b"}


def write_png(path: str, image: np.ndarray) -> None:
    """Write (H, W, 3) RGB or (H, W, 4) RGBA (straight alpha) 8-bit pixels,
    as ``fkcore.plot.render`` makes them, as a PNG."""
    write_frames(path, [image])


def write_frames(path: str, images, fps: float | None = None) -> None:
    """Write one image, or several as the subimages of an animated GIF
    playing at ``fps``; the format follows the path's extension. OSError
    when any step fails."""
    pixels = [np.ascontiguousarray(image, dtype=np.uint8) for image in images]
    if os.path.splitext(path)[1].lower() == ".gif":
        _write_gif(path, pixels, fps)
        return
    import OpenImageIO as oiio

    h, w, channels = pixels[0].shape
    spec = oiio.ImageSpec(w, h, channels, oiio.UINT8)
    # plots are mostly flat colour: unfiltered rows compress smaller and faster than adaptive filters
    spec.attribute("png:filter", PNG_FILTER_NONE)
    spec.attribute("png:compressionLevel", PNG_ZLIB_LEVEL)
    # The pixels are straight (unassociated) alpha, as PNG stores them; told
    # nothing, OpenImageIO takes them for premultiplied and divides by alpha.
    spec.attribute("oiio:UnassociatedAlpha", 1)
    if fps is not None:
        spec.attribute("FramesPerSecond", oiio.TypeRational, [int(round(fps * 1000)), 1000])
        spec.attribute("oiio:Movie", 1)
    out = oiio.ImageOutput.create(path)
    if out is None or not out.open(path, [spec] * len(pixels) if len(pixels) > 1 else spec):
        raise OSError(errno.EIO, oiio.geterror() or f"cannot write {path}")
    ok = True
    for i, px in enumerate(pixels):
        if i:
            ok = ok and out.open(path, spec, "AppendSubimage")
        ok = ok and out.write_image(px)
    message = out.geterror() if not ok else ""
    closed = out.close()
    if not ok or not closed:
        raise OSError(errno.EIO, message or out.geterror() or oiio.geterror() or "the image was not written whole")
    _require_complete(path)


def _write_gif(path: str, pixels: list, fps: float | None) -> None:
    """fk's own GIF encoder (``fkcore.gif``: one palette, changed
    rectangles), as OpenImageIO's takes 0.5-0.7 s a 1024x768 frame and
    drops alpha; a frame's delay is whole hundredths of a second."""
    from . import gif

    h, w = pixels[0].shape[:2]
    if max(w, h) > gif.MAX_SIDE:
        raise OSError(errno.EINVAL, f"a GIF is at most {gif.MAX_SIDE:,} pixels a side, not {w}x{h}")
    delay = 100 if not fps else max(1, round(100.0 / fps))
    with open(path, "wb") as stream:
        stream.write(gif.encode(pixels, delay))
    _require_complete(path)


def _require_complete(path: str) -> None:
    trailer = _TRAILERS.get(os.path.splitext(path)[1].lower())
    if trailer is None:
        return
    with open(path, "rb") as stream:
        size = stream.seek(0, os.SEEK_END)
        stream.seek(max(0, size - len(trailer)))
        if size < len(trailer) or stream.read() != trailer:
            raise OSError(errno.EIO, "the image came out cut short (a full disk or a file size limit?)")


def read_image(path):
    """An OpenImageIO ImageBuf with its pixels read, or an InputError naming
    the file: missing, not a regular file, too large, not an image, or broken
    (a truncated PNG is bad input, not a difference). What libpng prints on
    the way is kept off stderr."""
    import OpenImageIO as oiio

    source = str(path)
    checked_file(source, "image file", source)
    with diagnostics.library_output():
        buf = oiio.ImageBuf(source)
        spec = buf.spec() if not buf.has_error else None
        if spec is not None and not buf.has_error:
            limits.check("elements", spec.width * spec.height * max(spec.depth, 1) * spec.nchannels,
                         "pixel values", source)
            buf.read(0, 0, True)
        error = buf.geterror() if buf.has_error else ""
        oiio.geterror()                     # clear what the failed read left behind
    if error or spec is None or spec.width * spec.height == 0:
        reason = " ".join(error.split())[:200] or "no pixels"
        raise InputError(f"cannot read the image: {reason}", source)
    return buf
