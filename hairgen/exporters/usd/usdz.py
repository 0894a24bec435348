"""USDZ (SPEC §6): the root layer and the files it references in one zip archive.

Every file stored (no compression), its data 64-byte aligned, the root layer first, as USD's
package format requires. Not `UsdUtils.CreateNewUsdzPackage` nor `Sdf.ZipFileWriter`: both
stamp the current time into each entry, so the same asset would not give the same bytes.
"""

from __future__ import annotations

import io
import struct
import zipfile

from hairgen.errors import ExportError

ALIGN = 64
PAD_ID = 0x1986  # the extra-field id USD's own zip writer uses for its alignment padding
DATE_TIME = (1980, 1, 1, 0, 0, 0)  # the earliest a zip entry can say: no build's clock
LIMIT = 2**32  # the classic zip's offsets and sizes (no zip64)


def usdz_package(entries: list[tuple[str, bytes]]) -> bytes:
    """A USDZ archive of (name inside the archive, bytes) entries, the first being the root layer.

    Stored entries, data offsets multiples of 64, fixed time stamps: the same entries always give
    the same bytes. Raises ExportError past the classic zip's 4 GiB limits (no zip64).
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED, allowZip64=False) as archive:
        for name, data in entries:
            offset = buf.tell()
            if len(data) >= LIMIT or offset >= LIMIT:
                raise ExportError("USDZ export: the package exceeds the zip format's 4 GiB")
            info = zipfile.ZipInfo(name, date_time=DATE_TIME)
            info.create_system = 0  # MS-DOS: no Unix permissions in the entry
            info.create_version = info.extract_version = 10  # stored files need no more
            info.extra = _padding(offset + 30 + len(name.encode("utf-8")))
            archive.writestr(info, data)
        # The padding places the data, in the local headers; the central directory's records,
        # written at the close, need none, nor the Unix permissions zipfile gives a new entry.
        for info in archive.infolist():
            info.extra, info.external_attr = b"", 0
    return buf.getvalue()


def _padding(data_at: int) -> bytes:
    """The extra field that moves data starting at `data_at` to the next multiple of ALIGN."""
    pad = -data_at % ALIGN
    if 0 < pad < 4:  # an extra field needs 4 bytes of header
        pad += ALIGN
    return struct.pack("<HH", PAD_ID, pad - 4) + bytes(pad - 4) if pad else b""
