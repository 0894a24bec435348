"""Binary glTF 2.0 (`<name>.glb`) of the export-frame mesh, written with numpy, json and struct.

SPEC §6: one mesh, one primitive with POSITION (min/max), NORMAL (unit), TEXCOORD_0 and TANGENT
(xyz along the strands, w the handedness), uint16 or uint32 indices, a metallic-roughness
material equivalent to the plastic shader, `doubleSided: true`, `asset.generator` naming hairgen
and its version. The mesh arrives in the export frame (Y up, metres); nothing is transformed.

glTF has one index per vertex, so the face-varying UVs (`Mesh.uv_faces`, SPEC §5) are resolved
by splitting each vertex once per distinct UV it carries: a GLB vertex is a unique
(vertex, uv index) pair. Positions and normals of the copies are identical, so the shading stays
smooth across UV seams (SPEC §6: "UV seams split vertices in the files, not in the welded mesh").

Tangent convention (glTF 2.0 §3.7.2.1: bitangent = cross(normal, tangent.xyz) · tangent.w):

- tangent.xyz is the unit strand direction, root -> tip (`Mesh.tangents`, else the direction of
  decreasing V of the UVs: hairgen's flow chart has the roots at the top of the image, SPEC §5),
  made orthogonal to the normal.
- tangent.w is the handedness of the UV chart, exactly as MikkTSpace defines it: +1 where the
  (U, V) frame (V up, OBJ/hairgen convention) keeps the surface's orientation seen from outside
  (the texture is not mirrored), -1 where it is mirrored. It does not depend on tangent.xyz.
- Hence (T, B = cross(N, T)·w) is always the texture frame (+U, +V) *rotated* about N, never
  mirrored: with the strands along −V (flow UVs) B points toward increasing U, the texture frame
  turned by −90°. A tangent-space map authored with x along the strands therefore reads right,
  and w still marks mirrored charts the way engines expect. Note that glTF's own normal-map
  basis has the tangent along +U; an ordinary (U-aligned) normal map would be read rotated by
  90° with these tangents, which is the price of the strand-aligned tangents SPEC §6 asks for.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np

from hairgen.version import __version__
from hairgen.errors import ExportError
from hairgen.mesh import Mesh, vertex_normals

_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = b"glTF", b"JSON", b"BIN\x00"
_DEFAULT_IOR = 1.5  # glTF's dielectric ior (F0 = 0.04) without KHR_materials_ior
ACROSS = math.pi / 2  # KHR_materials_anisotropy's rotation from TANGENT: across the strands


def encode(mesh: Mesh, plastic, name: str) -> dict[str, bytes]:
    """{f"{name}.glb": GLB bytes} of `mesh` (export frame, SPEC §6) shaded with `plastic`.

    mesh       Mesh with vertices (V, 3) metres, faces (F, 3) CCW from outside; normals (V, 3),
               tangents (V, 3) and uv (T, 2) / uv_faces (F, 3) optional (without uv there is no
               TEXCOORD_0 and no TANGENT; without normals smooth area-weighted ones are used).
    plastic    hairgen.material.Plastic: base colour, metallic 0, pbr_roughness, ior.
    name       asset name: names the file, the scene, the node, the mesh and the material.

    Pure and deterministic: the same input gives the same bytes. Raises ExportError on a mesh
    glTF cannot carry (no faces, out-of-range indices, non-finite values).
    """
    _check(mesh)
    points, normals, tangents, src_uv, corners = _attributes(mesh)
    if tangents is not None:
        # glTF's texture origin is the top-left corner, OBJ's (and hairgen's) the bottom-left.
        texcoord = np.stack([mesh.uv[src_uv, 0], 1.0 - mesh.uv[src_uv, 1]])
        columns = [points, normals, tangents, texcoord]
        semantics = ["POSITION", "NORMAL", "TANGENT", "TEXCOORD_0"]
    else:
        columns = [points, normals]
        semantics = ["POSITION", "NORMAL"]

    # One interleaved vertex buffer (byteStride = 48 or 24). NORMAL and TANGENT.xyz are unit in
    # float64, so their float32 casts are the correctly rounded unit vectors (|n| - 1 ~ 1e-7,
    # no better after a second normalisation in float32).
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
    if plastic.normal_texture is not None and mesh.uv is not None:
        arrays += _embed_normal_map(doc, plastic.normal_texture, vertex_bytes + index_bytes)
    return {f"{name}.glb": _glb(doc, arrays)}


_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071


def _embed_normal_map(doc: dict, texture, offset: int) -> list[np.ndarray]:
    """Reference the baked normal map (SPEC §10) as the material's normalTexture, its PNG (in
    glTF's convention, green up) embedded in the binary buffer after `offset` bytes: an image
    with a bufferView, a sampler (trilinear, clamped: the chart is padded), a texture. Returns
    the arrays to append to the buffer (alignment padding, the PNG)."""
    pad = -offset % 4
    data = np.frombuffer(texture.gltf_data or texture.data, np.uint8)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": offset + pad,
                               "byteLength": len(data)})
    doc["buffers"][0]["byteLength"] = offset + pad + len(data)
    doc["images"] = [{"bufferView": len(doc["bufferViews"]) - 1, "mimeType": "image/png",
                      "name": texture.file}]
    doc["samplers"] = [{"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR,
                        "wrapS": _CLAMP_TO_EDGE, "wrapT": _CLAMP_TO_EDGE}]
    doc["textures"] = [{"sampler": 0, "source": 0}]
    doc["materials"][0]["normalTexture"] = {"index": 0, "texCoord": 0}
    return [np.zeros(pad, np.uint8), data]


def _attributes(mesh: Mesh):
    """The GLB's vertices: (points (3, S), unit normals (3, S), tangents (4, S) or None, src_uv
    (S,) or None, corners (F, 3)) float64, one vertex per distinct (vertex, uv) pair of the
    face corners where there are UVs (`_split_by_uv`), else the mesh's own."""
    # Component-major (3, n) arrays throughout: numpy gathers and sums rows of them far faster
    # than the columns of (n, 3) ones, which matters at a million faces.
    points = np.ascontiguousarray(mesh.vertices.T)
    normals = _unit_normals(mesh)
    if mesh.uv is None:
        return points, normals, None, None, mesh.faces
    src_vertex, src_uv, corners = _split_by_uv(mesh.faces, mesh.uv_faces, len(mesh.vertices),
                                               len(mesh.uv))
    normals = np.take(normals, src_vertex, axis=1)
    tangents = _tangents(mesh, points, normals, src_vertex, corners)
    return np.take(points, src_vertex, axis=1), normals, tangents, src_uv, corners


def tangent_frames(mesh: Mesh) -> dict[str, np.ndarray]:
    """The tangent frames a glTF reader gets from this module's GLB of `mesh` (which has UVs),
    as the float32 values written, in float64: {"corners" (F, 3) GLB vertex per face corner,
    "uv" (S, 2) (hairgen's convention, V up), "points", "normals" (S, 3), "tangents" (S, 4)}
    (S GLB vertices; tangents' w the handedness). What a baked tangent-space map is relative to.
    """
    points, normals, tangents, src_uv, corners = _attributes(mesh)

    def written(a):
        return np.ascontiguousarray(a.T.astype(np.float32).astype(np.float64))

    return {"corners": corners, "uv": written(mesh.uv[src_uv].T), "points": written(points),
            "normals": written(normals), "tangents": written(tangents)}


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
    if plastic.anisotropy > 0:
        # SPEC §10: the extension's direction is the one the highlight stretches along (its
        # roughness raised), across the micro-grooves; the strands are the grooves and TANGENT
        # runs along them, so the direction is the bitangent's, a quarter turn from it.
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


def _check(mesh: Mesh) -> None:
    """Raise ExportError unless glTF can carry the mesh: faces, indices in range, finite data."""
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


def _split_by_uv(faces, uv_faces, n_vertices: int, n_uv: int):
    """One glTF vertex per unique (vertex, uv index) pair of the face corners.

    faces, uv_faces  (F, 3) int64
    Returns src_vertex (S,) and src_uv (S,) int64, the mesh vertex and uv index of each split
    vertex, and corners (F, 3) int64, the split vertex of each face corner. Split vertices are
    ordered by the key uv_index·V + vertex, i.e. exactly as np.unique on that key would order
    them; but an unwrapper gives each uv index one vertex, and then the pairs are the used uv
    indices themselves, found in O(F) without sorting the 3F keys.
    """
    f, t = faces.ravel(), uv_faces.ravel()
    owner = np.full(n_uv, -1, dtype=np.int64)
    owner[t] = f  # the last corner wins; a uv index with one vertex has it in every corner
    used = np.zeros(n_uv, dtype=bool)
    used[t] = True
    clash = owner[t] != f
    if not clash.any():
        if used.all():
            return owner, np.arange(n_uv), uv_faces
        new = np.cumsum(used) - 1
        src_uv = np.flatnonzero(used)
        return owner[src_uv], src_uv, new[uv_faces]

    # Rare general case: some uv indices are shared by several vertices. Sort only their corners.
    shared = np.zeros(n_uv, dtype=bool)
    shared[t[clash]] = True
    on_shared = shared[t]
    key, inverse = np.unique(t[on_shared] * n_vertices + f[on_shared], return_inverse=True)
    key_uv, key_vertex = key // n_vertices, key % n_vertices
    counts = np.bincount(key_uv, minlength=n_uv)
    counts[used & ~shared] = 1
    start = np.cumsum(counts) - counts  # first split vertex of each uv index
    rank = np.arange(len(key)) - np.searchsorted(key_uv, key_uv, side="left")
    key_split = start[key_uv] + rank
    corners = start[t]
    corners[on_shared] = key_split[inverse.ravel()]
    src_uv = np.repeat(np.arange(n_uv), counts)
    src_vertex = np.empty(len(src_uv), dtype=np.int64)
    single = used & ~shared
    src_vertex[start[single]] = owner[single]
    src_vertex[key_split] = key_vertex
    return src_vertex, src_uv, corners.reshape(-1, 3)


def _unit_normals(mesh: Mesh) -> np.ndarray:
    """(3, V) float64 unit normals: the mesh's, with zero or non-finite ones recomputed."""
    if mesh.normals is None:
        return np.ascontiguousarray(vertex_normals(mesh.vertices, mesh.faces).T)
    n = np.ascontiguousarray(mesh.normals.T)
    length = np.sqrt(_dot(n, n))
    bad = ~(np.isfinite(length) & (length > 1e-12))
    n /= np.where(bad, 1.0, length)
    if bad.any():
        n[:, bad] = vertex_normals(mesh.vertices, mesh.faces)[bad].T
    return n


def _tangents(mesh: Mesh, points, normals, src_vertex, corners) -> np.ndarray:
    """(4, S) float64 TANGENT of the split vertices: xyz unit along the strands, w = ±1.

    points (3, V) the mesh's vertices, normals (3, S) unit at the split vertices, src_vertex
    (S,), corners (F, 3) split-vertex indices. See the module docstring for the convention.
    """
    s = len(src_vertex)
    corner = np.ascontiguousarray(corners.T)  # (3, F)
    tex = np.ascontiguousarray(mesh.uv_faces.T)
    u, v = (np.ascontiguousarray(mesh.uv[:, k])[tex] for k in range(2))  # (3, F) each
    du1, du2, dv1, dv2 = u[1] - u[0], u[2] - u[0], v[1] - v[0], v[2] - v[0]
    # Twice the signed UV area of each face; the faces are CCW seen from outside, so a positive
    # area is a chart that keeps the surface's orientation (w = +1, as MikkTSpace has it).
    det = du1 * dv2 - du2 * dv1
    w = np.where(_gather_sum(corner, det, s) < 0, -1.0, 1.0)

    def uv_direction():
        # −dP/dV·|det| per face (UV-area weighted; root -> tip on the flow chart, whose V falls
        # from the roots to the tips), summed at each split vertex. From
        # [e1; e2] = [du1 dv1; du2 dv2]·[dP/dU; dP/dV]: dP/dV = (du1·e2 − du2·e1) / det.
        p = [np.take(points, mesh.faces[:, k], axis=1) for k in range(3)]
        e1, e2 = p[1] - p[0], p[2] - p[0]
        g = np.sign(det) * (du2 * e1 - du1 * e2)
        return np.stack([_gather_sum(corner, g[k], s) for k in range(3)])

    if mesh.tangents is not None:
        given = np.take(mesh.tangents.T, src_vertex, axis=1)
        t, bad = _perpendicular(given, normals)
        if bad.any():
            from_uv, bad_uv = _perpendicular(uv_direction()[:, bad], normals[:, bad])
            t[:, bad] = from_uv
            bad[bad] = bad_uv
    else:
        t, bad = _perpendicular(uv_direction(), normals)
    if bad.any():
        t[:, bad] = _fallback_direction(normals[:, bad])
    return np.concatenate([t, w[None]])


def _gather_sum(corner, values, n: int) -> np.ndarray:
    """(n,) sums of a per-face value (F,) at the vertices of corner (3, F)."""
    return sum(np.bincount(corner[k], weights=values, minlength=n) for k in range(3))


def _dot(a, b):
    """Row-wise dot products of (3, n) arrays, (n,)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _perpendicular(t, normals):
    """Unit part of t (3, n) orthogonal to the unit normals (3, n), and a (n,) mask of columns
    where that part vanishes (|t⊥| <= 1e-6·|t|, zero or non-finite; set to 0 there)."""
    scale = np.sqrt(_dot(t, t))
    t = t - _dot(t, normals) * normals
    length = np.sqrt(_dot(t, t))
    bad = ~(length > 1e-6 * scale)  # NaN compares False: bad
    t /= np.where(bad, 1.0, length)
    if bad.any():
        t[:, bad] = 0.0
    return t, bad


def _fallback_direction(normals):
    """(3, n) unit tangents for vertices with no usable strand direction (a degenerate UV
    neighbourhood and no given tangent): the way hair hangs, -Y (export frame, SPEC §6),
    projected on the tangent plane; where the normal is along Y (the crown), toward the back."""
    down = np.zeros_like(normals)
    down[1] = -1.0
    t, bad = _perpendicular(down, normals)
    if bad.any():
        back = np.zeros((3, int(bad.sum())))
        back[2] = -1.0
        t[:, bad] = _perpendicular(back, normals[:, bad])[0]
    return t
