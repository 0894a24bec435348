"""Wavefront OBJ + MTL (SPEC §6): `o`, `v`, `vt`, `vn`, `f v/vt/vn`.

Positions stay welded: only `vt` splits at UV seams (face corners index uv separately). The MTL
carries the paper's plastic as Phong terms (Ka, Kd, Ks, Ns), plus the common PBR extension
lines (Pr, Pm) that Blender's importer reads.

The text is written by compiled kernels straight into a byte buffer (Python's % formatting
would take most of the export's time). Numbers are fixed-point with six decimals
(`text.put_fixed6`), rounded half-to-even on the scaled value, and a value that rounds to zero is
written without a sign, so the same mesh always gives the same bytes.
"""

from __future__ import annotations

import numpy as np

from hairgen.exporters.text import put_fixed6, put_int
from hairgen.jit import Kernel

_SPACE, _NL, _SLASH = 32, 10, 47


def _rows_kernel(buf, pos, prefix, values):
    """`prefix x y z` lines of floats; returns the position after them."""
    for i in range(values.shape[0]):
        for c in range(prefix.shape[0]):
            buf[pos] = prefix[c]
            pos += 1
        for j in range(values.shape[1]):
            buf[pos] = _SPACE
            pos = put_fixed6(buf, pos + 1, values[i, j])
        buf[pos] = _NL
        pos += 1
    return pos


def _faces_kernel(buf, pos, corners, per_corner, skip_middle):
    """`f a/b/c ...` lines of 1-based indices; corners (F, 3·per_corner), `//` where the middle
    index is skipped (v//vn)."""
    for i in range(corners.shape[0]):
        buf[pos] = 102  # 'f'
        pos += 1
        for k in range(3):
            buf[pos] = _SPACE
            pos += 1
            for j in range(per_corner):
                if j > 0:
                    buf[pos] = _SLASH
                    pos += 1
                    if skip_middle and j == 1:
                        buf[pos] = _SLASH
                        pos += 1
                pos = put_int(buf, pos, corners[i, k * per_corner + j])
        buf[pos] = _NL
        pos += 1
    return pos


_rows = Kernel(_rows_kernel, helpers=(put_int, put_fixed6), nogil=True)
_faces = Kernel(_faces_kernel, helpers=(put_int,), nogil=True)


def _text(prefix: str, values: np.ndarray) -> bytes:
    values = np.ascontiguousarray(values, np.float64)
    if not np.all(np.isfinite(values)):
        from hairgen.errors import ExportError

        raise ExportError(f"obj: non-finite {prefix!r} values")
    if not np.all(np.abs(values) < 1e12):
        from hairgen.errors import ExportError

        raise ExportError(f"obj: {prefix!r} values too large for fixed-point text")
    tag = np.frombuffer(prefix.encode(), np.uint8)
    buf = np.empty(len(values) * (len(tag) + 1 + values.shape[1] * 22), np.uint8)
    return buf[: _rows(buf, 0, tag, values)].tobytes()


def _face_text(corners: np.ndarray, per_corner: int, skip_middle: bool) -> bytes:
    corners = np.ascontiguousarray(corners, np.int64)
    buf = np.empty(len(corners) * (2 + 3 * (1 + per_corner * 21)), np.uint8)
    return buf[: _faces(buf, 0, corners, per_corner, skip_middle)].tobytes()


def encode(mesh, plastic, name: str) -> dict[str, bytes]:
    """{name.obj, name.mtl} bytes of a mesh in the export frame (1-based indices)."""
    parts = [f"# hairgen wave-hair asset\nmtllib {name}.mtl\no {name}\n".encode("ascii"),
             _text("v", mesh.vertices)]
    if mesh.uv is not None:
        parts.append(_text("vt", mesh.uv))
    normals = mesh.normals is not None
    if normals:
        parts.append(_text("vn", mesh.normals))
    parts.append(f"usemtl {name}\ns 1\n".encode("ascii"))
    v = mesh.faces + 1
    if mesh.uv is not None and normals:
        corners = np.stack([v, mesh.uv_faces + 1, v], axis=2).reshape(len(v), 9)
        parts.append(_face_text(corners, 3, False))
    elif normals:
        parts.append(_face_text(np.stack([v, v], axis=2).reshape(len(v), 6), 2, True))
    else:
        parts.append(_face_text(v, 1, False))
    return {f"{name}.obj": b"".join(parts), f"{name}.mtl": mtl(plastic, name).encode("ascii")}


def mtl(plastic, name: str) -> str:
    """The MTL text of the plastic material (see material.py for the mapping); with a colour
    map, Ka and Kd are the plastic's factors on white, which the map (Cs) multiplies."""
    c = np.ones(3) if plastic.color_texture is not None else np.array(plastic.color)

    def rgb(x):
        return " ".join(f"{value:.6f}" for value in x)

    return (
        f"# RenderMan plastic: Ka {plastic.ka:g}, Kd {plastic.kd:g}, Ks {plastic.ks:g}, "
        f"roughness {plastic.roughness:g}\n"
        f"newmtl {name}\n"
        f"Ka {rgb(plastic.ka * c)}\n"
        f"Kd {rgb(plastic.kd * c)}\n"
        f"Ks {rgb([plastic.ks] * 3)}\n"
        f"Ns {plastic.phong_exponent:.6f}\n"
        f"d 1.000000\n"
        f"illum 2\n"
        f"Pr {plastic.pbr_roughness:.6f}\n"
        f"Pm 0.000000\n"
    ) + _maps(plastic)


def _maps(plastic) -> str:
    """The baked maps (SPEC §10): the colour map as `map_Ka` and `map_Kd` (Cs of the ambient
    and diffuse terms), and where its alpha is read (the cards' coverage, SPEC §13) as `map_d`
    too, the MTL's dissolve map (the same RGBA file, its alpha the coverage); the normal map
    as `norm <file>`, the common extension Blender's and other importers read as a
    tangent-space normal map; nothing without them."""
    lines = []
    if plastic.color_texture is not None:
        lines += [f"map_Ka {plastic.color_texture.file}", f"map_Kd {plastic.color_texture.file}"]
        if plastic.alpha_mode != "opaque":
            lines.append(f"map_d {plastic.color_texture.file}")
    if plastic.normal_texture is not None:
        lines.append(f"norm {plastic.normal_texture.file}")
    return "".join(f"{line}\n" for line in lines)
