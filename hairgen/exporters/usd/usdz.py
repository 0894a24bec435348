"""USDZ (SPEC §6): the root layer and the files it references in one zip archive."""

from __future__ import annotations

import struct
import zlib

from hairgen.errors import ExportError

# USDZ: a zip with every file stored (no compression) and its data 64-byte aligned, the root
# layer first. UsdUtils.CreateNewUsdzPackage stamps the current time into each entry, which breaks
# byte-identical output, so hairgen writes the zip itself with a fixed time (1980-01-01 00:00).
_ALIGN = 64
_PAD_ID = 0x1986  # the extra-field id USD's own zip writer uses for its alignment padding
_DOS_TIME, _DOS_DATE = 0, (0 << 9) | (1 << 5) | 1


def usdz_package(entries: list[tuple[str, bytes]]) -> bytes:
    """A USDZ archive of (name inside the archive, bytes) entries, the first being the root layer.

    Stored entries, data offsets multiples of 64, fixed time stamps: the same entries always give
    the same bytes. Raises ExportError past the classic zip's 4 GiB limits (no zip64).
    """
    out = bytearray()
    central = bytearray()
    for arcname, data in entries:
        raw = arcname.encode("utf-8")
        offset = len(out)
        pad = -(offset + 30 + len(raw)) % _ALIGN
        if 0 < pad < 4:  # an extra field needs 4 bytes of header
            pad += _ALIGN
        extra = struct.pack("<HH", _PAD_ID, pad - 4) + bytes(pad - 4) if pad else b""
        crc = zlib.crc32(data)
        if len(data) >= 2**32 or offset >= 2**32:
            raise ExportError("USDZ export: the package exceeds the zip format's 4 GiB")
        flags = 0x800 if not raw.isascii() else 0  # UTF-8 names
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 10, flags, 0, _DOS_TIME, _DOS_DATE, crc,
                           len(data), len(data), len(raw), len(extra))
        out += raw + extra
        out += data
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 10, 10, flags, 0, _DOS_TIME,
                               _DOS_DATE, crc, len(data), len(data), len(raw), 0, 0, 0, 0, 0,
                               offset)
        central += raw
    out += central
    out += struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(entries), len(entries), len(central),
                       len(out) - len(central), 0)
    return bytes(out)
