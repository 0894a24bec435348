"""PNG bytes of an RGB image, the same bytes for the same pixels (SPEC §7's preview.png)."""

from __future__ import annotations

import struct
import zlib

import numpy as np


def encode_png(rgb: np.ndarray) -> bytes:
    """PNG bytes of a (H, W, 3) uint8 image: 8-bit RGB, sRGB intent, no time or text chunks.

    Deterministic for the same pixels: every row uses the Up filter (row minus the row above,
    mod 256; cheap in numpy and good for smooth shading), deflated with zlib's run-length
    strategy: the filtered rows are mostly runs of zeros, which it packs almost as small as the
    default strategy does, several times faster.
    """
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    height, width, _ = rgb.shape
    rows = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 0] = 2  # filter type Up
    diff = rgb.copy()
    diff[1:] -= rgb[:-1]  # uint8 arithmetic wraps: exactly PNG's mod-256 difference
    rows[:, 1:] = diff.reshape(height, -1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"sRGB", b"\x00")
            + chunk(b"IDAT", _deflate(rows.tobytes()))
            + chunk(b"IEND", b""))


def _deflate(data: bytes) -> bytes:
    """One zlib stream of data, run-length strategy (see encode_png)."""
    packer = zlib.compressobj(6, zlib.DEFLATED, 15, 9, zlib.Z_RLE)
    return packer.compress(data) + packer.flush()
