"""PNG bytes of an RGB image, the same bytes for the same pixels (SPEC §7's preview.png)."""

from __future__ import annotations

import io
import zlib

import numpy as np
from PIL import Image, PngImagePlugin


def encode_png(rgb: np.ndarray) -> bytes:
    """PNG bytes of a (H, W, 3) uint8 image: 8-bit RGB, sRGB intent, no time or text chunks.

    Pillow's encoder, which writes nothing but the chunks asked for: the same pixels give the
    same bytes. Deflated with zlib's run-length strategy: the filtered rows of smooth shading
    are mostly runs, which it packs about as small as the default strategy does, faster.
    """
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    chunks = PngImagePlugin.PngInfo()
    chunks.add(b"sRGB", b"\x00")  # rendering intent: perceptual
    buf = io.BytesIO()
    Image.fromarray(rgb, "RGB").save(buf, format="PNG", optimize=False, compress_level=6,
                                     compress_type=zlib.Z_RLE, pnginfo=chunks)
    return buf.getvalue()
