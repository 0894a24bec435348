"""A PNG reader for the tests (8- or 16-bit RGB, every filter type), independent of the writers:
Pillow reads 16-bit RGB as 8-bit, so the maps' 16 bits are checked with this."""

from __future__ import annotations

import struct
import zlib

import numpy as np


def read_png(data: bytes) -> np.ndarray:
    """(H, W, 3) uint8 or uint16 of PNG bytes (colour type 2, no interlace); raises
    AssertionError on anything else or a bad CRC."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, f"bad CRC in {kind!r}"
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = header
    assert colour == 2 and interlace == 0 and depth in (8, 16), header
    bpp = 3 * depth // 8  # bytes per pixel
    stride = width * bpp
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(height, 1 + stride)
    out = np.zeros((height, stride), np.int64)
    previous = np.zeros(stride, np.int64)
    for r in range(height):
        kind, line = raw[r, 0], raw[r, 1:].astype(np.int64)
        if kind in (0, 2):  # None and Up need no left neighbour: whole rows at once
            row = (line + (previous if kind == 2 else 0)) % 256
            out[r] = previous = row
            continue
        row = np.zeros(stride, np.int64)
        for i in range(stride):  # slow but plain: the tests read small maps
            left = row[i - bpp] if i >= bpp else 0
            up = previous[i]
            corner = previous[i - bpp] if i >= bpp else 0
            if kind == 0:
                pred = 0
            elif kind == 1:
                pred = left
            elif kind == 2:
                pred = up
            elif kind == 3:
                pred = (left + up) // 2
            else:
                p = left + up - corner
                pa, pb, pc = abs(p - left), abs(p - up), abs(p - corner)
                pred = left if pa <= pb and pa <= pc else up if pb <= pc else corner
            row[i] = (line[i] + pred) % 256
        out[r] = row
        previous = row
    if depth == 8:
        return out.astype(np.uint8).reshape(height, width, 3)
    pairs = out.reshape(height, width * 3, 2)
    return (pairs[:, :, 0] * 256 + pairs[:, :, 1]).astype(np.uint16).reshape(height, width, 3)
