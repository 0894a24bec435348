"""An independent GLB reader (glTF 2.0 §4.4, §3.6): the container checked, accessors read through
their bufferViews."""

from __future__ import annotations

import json
import struct

import numpy as np


def read_glb(data: bytes):
    """(json dict, BIN chunk bytes), checking the container's lengths and alignment."""
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    chunks, offset = [], 12
    while offset < len(data):
        assert offset % 4 == 0
        size, kind = struct.unpack_from("<I4s", data, offset)
        assert size % 4 == 0, "chunk lengths are multiples of 4"
        chunks.append((kind, data[offset + 8:offset + 8 + size]))
        offset += 8 + size
    assert offset == len(data)
    assert [kind for kind, _ in chunks] == [b"JSON", b"BIN\x00"]
    text, binary = chunks[0][1], chunks[1][1]
    stripped = text.rstrip(b" ")
    assert len(text) - len(stripped) < 4, "JSON padding is at most 3 spaces"
    doc = json.loads(stripped.decode("utf-8"))
    declared = doc["buffers"][0]["byteLength"]
    assert declared <= len(binary) < declared + 4 and set(binary[declared:]) <= {0}
    return doc, binary


def accessor(doc, binary, index):
    """(count, width) array of one accessor, read through its bufferView's stride."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype({5126: "<f4", 5123: "<u2", 5125: "<u4"}[acc["componentType"]])
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    stride = view.get("byteStride", dtype.itemsize * width)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    assert start % dtype.itemsize == 0
    assert acc.get("byteOffset", 0) + stride * (acc["count"] - 1) + dtype.itemsize * width \
        <= view["byteLength"]
    return np.ndarray((acc["count"], width), dtype, buffer=binary, offset=start,
                      strides=(stride, dtype.itemsize)).copy()


def decode(data: bytes):
    """doc and the primitive's arrays by semantic, plus 'indices' (F, 3)."""
    doc, binary = read_glb(data)
    prim = doc["meshes"][0]["primitives"][0]
    arrays = {k: accessor(doc, binary, i) for k, i in prim["attributes"].items()}
    arrays["indices"] = accessor(doc, binary, prim["indices"]).reshape(-1, 3)
    return doc, arrays

