"""Binary glTF 2.0 (`<name>.glb`) of the export-frame mesh, written with numpy, json and struct.

SPEC §6: one mesh, one primitive with POSITION (min/max), NORMAL (unit), TEXCOORD_0 and TANGENT
(MikkTSpace: xyz along +U, across the strands on the flow chart, w the handedness), uint16 or uint32 indices, a metallic-roughness
material equivalent to the plastic shader, `doubleSided: true`, `asset.generator` naming hairgen
and its version. The mesh arrives in the export frame (Y up, metres); nothing is transformed.
The hair cards (SPEC §13, exporters/cards.py) add a second UV set, TEXCOORD_1, and the alpha
mode of their material (MASK at its alphaCutoff, or BLEND).

The vertices, normals and tangents written are `frames.split_vertices` of the mesh: one GLB
vertex per (vertex, uv index) pair, tangents along +U as MikkTSpace derives them (the
convention is frames.py's docstring).
"""

from __future__ import annotations

import json
import struct

import numpy as np

from hairgen.version import __version__
from hairgen.errors import ExportError
from hairgen.frames import split_vertices
from hairgen.mesh import Mesh

_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = b"glTF", b"JSON", b"BIN\x00"
_DEFAULT_IOR = 1.5  # glTF's dielectric ior (F0 = 0.04) without KHR_materials_ior
ACROSS = 0.0  # KHR_materials_anisotropy's rotation from TANGENT, which runs across the strands


def encode(mesh: Mesh, plastic, name: str, uv1: np.ndarray | None = None
           ) -> dict[str, bytes]:
    """{f"{name}.glb": GLB bytes} of `mesh` (export frame, SPEC §6) shaded with `plastic`.

    mesh       Mesh with vertices (V, 3) metres, faces (F, 3) CCW from outside; normals (V, 3),
               tangents (V, 3) and uv (T, 2) / uv_faces (F, 3) optional (without uv there is no
               TEXCOORD_0 and no TANGENT; without normals smooth area-weighted ones are used).
    plastic    hairgen.material.Plastic: base colour, metallic 0, pbr_roughness, ior, its maps
               and alpha mode.
    name       asset name: names the file, the scene, the node, the mesh and the material.
    uv1        (T, 2) a second UV set on uv's indices (uv_faces), written as TEXCOORD_1 with
               V flipped as TEXCOORD_0 (the cards' root on the shell's chart, SPEC §13); None:
               none. Needs uv.

    Pure and deterministic: the same input gives the same bytes. Raises ExportError on a mesh
    glTF cannot carry (no faces, out-of-range indices, non-finite values).
    """
    _check(mesh, uv1)
    points, normals, tangents, src_uv, corners = split_vertices(mesh)
    if tangents is not None:
        # glTF's texture origin is the top-left corner, OBJ's (and hairgen's) the bottom-left.
        texcoord = np.stack([mesh.uv[src_uv, 0], 1.0 - mesh.uv[src_uv, 1]])
        columns = [points, normals, tangents, texcoord]
        semantics = ["POSITION", "NORMAL", "TANGENT", "TEXCOORD_0"]
        if uv1 is not None:
            columns.append(np.stack([uv1[src_uv, 0], 1.0 - uv1[src_uv, 1]]))
            semantics.append("TEXCOORD_1")
    else:
        columns = [points, normals]
        semantics = ["POSITION", "NORMAL"]

    # One interleaved vertex buffer (byteStride = 48, 56 with TEXCOORD_1, or 24). NORMAL and
    # TANGENT.xyz are unit in float64, so their float32 casts are the correctly rounded unit
    # vectors (|n| - 1 ~ 1e-7, no better after a second normalisation in float32).
    n = points.shape[1]
    widths = [c.shape[0] for c in columns]
    offsets = np.cumsum([0] + widths)  # in floats
    interleaved = np.empty((n, offsets[-1]), dtype="<f4")  # glTF data is little-endian
    for col, lo, hi in zip(columns, offsets[:-1], offsets[1:]):
        interleaved[:, lo:hi] = col.T
    if not np.isfinite(interleaved).all():
        raise ExportError(f"{name}.glb: a vertex attribute overflows float32")

    index_type = _USHORT if n <= 0xFFFF else _UINT  # 0xFFFF is the primitive-restart value
    indices = corners.astype("<u2" if index_type == _USHORT else "<u4")

    accessors = [{"bufferView": 0, "byteOffset": 4 * int(lo), "componentType": _FLOAT,
                  "count": n, "type": f"VEC{w}"} for lo, w in zip(offsets, widths)]
    # Exact bounds of the float32 values written: rounding to float32 is monotonic, so the
    # rounded extremes are the extremes of the rounded values; a float32 is exact in JSON.
    accessors[0]["min"] = [float(x) for x in points.min(axis=1).astype(np.float32)]
    accessors[0]["max"] = [float(x) for x in points.max(axis=1).astype(np.float32)]
    accessors.append({"bufferView": 1, "byteOffset": 0, "componentType": index_type,
                      "count": int(indices.size), "type": "SCALAR"})
    vertex_bytes, index_bytes = interleaved.nbytes, indices.nbytes

    doc = {
        "asset": {"version": "2.0", "generator": f"hairgen {__version__}"},
        "scene": 0,
        "scenes": [{"name": name, "nodes": [0]}],
        "nodes": [{"name": name, "mesh": 0}],
        "meshes": [{"name": name, "primitives": [
            {"attributes": {k: i for i, k in enumerate(semantics)},
             "indices": len(accessors) - 1, "material": 0}]}],
        "materials": [_material(plastic, name)],
        "accessors": accessors,
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": vertex_bytes,
             "byteStride": 4 * int(offsets[-1]), "target": _ARRAY_BUFFER},
            {"buffer": 0, "byteOffset": vertex_bytes, "byteLength": index_bytes,
             "target": _ELEMENT_ARRAY_BUFFER},
        ],
        "buffers": [{"byteLength": vertex_bytes + index_bytes}],
    }
    if "extensions" in doc["materials"][0]:
        doc["extensionsUsed"] = sorted(doc["materials"][0]["extensions"])
    arrays = [interleaved, indices]
    if mesh.uv is not None:
        arrays += _embed_maps(doc, plastic, vertex_bytes + index_bytes)
    return {f"{name}.glb": _glb(doc, arrays)}


_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071


def _embed_maps(doc: dict, plastic, offset: int) -> list[np.ndarray]:
    """Reference the plastic's baked maps (SPEC §10) from its material, each PNG embedded in the
    binary buffer after `offset` bytes with an image, a bufferView and a texture, all sharing
    one sampler (trilinear, clamped: the chart is padded): the normal map (in glTF's
    convention, green up) as normalTexture, the colour map as baseColorTexture (sRGB, in the
    base colour factor's stead: it holds Cs), the occlusion map as occlusionTexture (its R).
    Returns the arrays to append to the buffer (alignment padding and PNG, map by map)."""
    slots = [(t, slot) for t, slot in ((plastic.normal_texture, "normalTexture"),
                                       (plastic.color_texture, "baseColorTexture"),
                                       (plastic.occlusion_texture, "occlusionTexture"))
             if t is not None]
    if not slots:
        return []
    material, arrays = doc["materials"][0], []
    doc["images"], doc["textures"] = [], []
    doc["samplers"] = [{"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR,
                        "wrapS": _CLAMP_TO_EDGE, "wrapT": _CLAMP_TO_EDGE}]
    for texture, slot in slots:
        pad = -offset % 4
        data = np.frombuffer(texture.gltf_data or texture.data, np.uint8)
        doc["bufferViews"].append({"buffer": 0, "byteOffset": offset + pad,
                                   "byteLength": len(data)})
        offset += pad + len(data)
        doc["images"].append({"bufferView": len(doc["bufferViews"]) - 1,
                              "mimeType": "image/png", "name": texture.file})
        doc["textures"].append({"sampler": 0, "source": len(doc["images"]) - 1})
        ref = {"index": len(doc["textures"]) - 1, "texCoord": 0}
        if slot == "baseColorTexture":
            material["pbrMetallicRoughness"][slot] = ref
            material["pbrMetallicRoughness"]["baseColorFactor"] = [1.0, 1.0, 1.0, 1.0]
        else:
            material[slot] = ref
        arrays += [np.zeros(pad, np.uint8), data]
    doc["buffers"][0]["byteLength"] = offset
    return arrays


def _material(plastic, name: str) -> dict:
    """The plastic shader as glTF metallic-roughness (hairgen/material.py is the one mapping).

    Ks sets the dielectric F0 = 0.08·Ks; glTF's core F0 is 0.04 (ior 1.5, Ks = 0.5), so only
    another Ks needs KHR_materials_ior (optional: a reader without it keeps F0 = 0.04).
    A strand anisotropy adds KHR_materials_anisotropy (optional too: without it, the plastic).
    """
    material = {
        "name": name,
        "doubleSided": True,  # a shell is seen from inside too (SPEC §6)
        "pbrMetallicRoughness": {
            "baseColorFactor": [float(c) for c in plastic.color] + [1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": float(plastic.pbr_roughness),
        },
    }
    if abs(plastic.ior - _DEFAULT_IOR) > 1e-9:
        material["extensions"] = {"KHR_materials_ior": {"ior": float(plastic.ior)}}
    if plastic.alpha_mode != "opaque":
        # SPEC §13: the base colour's alpha (the cards' coverage) tested at the cutoff or blended
        material["alphaMode"] = plastic.alpha_mode.upper()
        if plastic.alpha_mode == "mask":
            material["alphaCutoff"] = float(plastic.alpha_cutoff)
    if plastic.anisotropy > 0:
        # SPEC §10: the extension's direction is the one the highlight stretches along (its
        # roughness raised), across the micro-grooves; the strands are the grooves and TANGENT
        # (+U of the flow chart) already runs across them.
        material.setdefault("extensions", {})["KHR_materials_anisotropy"] = {
            "anisotropyStrength": float(plastic.anisotropy), "anisotropyRotation": ACROSS}
    return material


def _glb(doc: dict, arrays: list[np.ndarray]) -> bytes:
    """The GLB container: a 12-byte header, a JSON chunk padded with spaces and a BIN chunk
    (the C-contiguous arrays, back to back) padded with zeros, each chunk 4-byte aligned
    (glTF 2.0 §4.4). The arrays are copied once, straight into the result."""
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("ascii")
    text += b" " * (-len(text) % 4)
    size = sum(a.nbytes for a in arrays)
    padding = b"\x00" * (-size % 4)
    total = 12 + 8 + len(text) + 8 + size + len(padding)
    return b"".join([
        struct.pack("<4sII", _GLB_MAGIC, 2, total),
        struct.pack("<I4s", len(text), _JSON_CHUNK), text,
        struct.pack("<I4s", size + len(padding), _BIN_CHUNK),
        *(memoryview(np.ascontiguousarray(a)).cast("B") for a in arrays), padding,
    ])


def _check(mesh: Mesh, uv1: np.ndarray | None = None) -> None:
    """Raise ExportError unless glTF can carry the mesh (and its second UV set): faces, indices
    in range, finite data."""
    nv, faces = len(mesh.vertices), mesh.faces
    if len(faces) == 0:
        raise ExportError("glTF export needs at least one triangle, the mesh has none")
    if faces.min() < 0 or faces.max() >= nv:
        raise ExportError(f"glTF export: face indices must lie in [0, {nv}), found "
                          f"[{faces.min()}, {faces.max()}]")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ExportError("glTF export: vertex positions are not all finite")
    if mesh.uv is not None:
        nt, uvf = len(mesh.uv), mesh.uv_faces
        if uvf.min() < 0 or uvf.max() >= nt:
            raise ExportError(f"glTF export: uv_faces indices must lie in [0, {nt}), found "
                              f"[{uvf.min()}, {uvf.max()}]")
        if not np.all(np.isfinite(mesh.uv)):
            raise ExportError("glTF export: texture coordinates are not all finite")
    if uv1 is not None and (mesh.uv is None or np.shape(uv1) != mesh.uv.shape
                            or not np.all(np.isfinite(uv1))):
        raise ExportError("glTF export: a second UV set needs the first's shape and finite "
                          "values")
