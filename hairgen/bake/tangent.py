"""The normal map's texels: the surface's normal in a level's interpolated tangent frame.

Per texel (a point of face f with barycentric weights w): N̄, T̄ and B̄ interpolated from the
GLB's vertices, B = cross(N, T)·w per vertex (glTF's bitangent, as three.js and the glTF Sample
Viewer build it), each normalised (per fragment, as they do); M = [T̂ B̂ N̂] and the texel
t = M⁻¹n* normalised, so that a reader's normalize(M·t) gives n* back. Stored in 16 bits as
round((t + 1)/2 · 65535). The angles to n* of what a reader decodes from the stored texel:
in that frame, and in MikkTSpace's per-fragment one (Unreal, Blender: B = sign·cross(N̄, T̄) of
the interpolated, unnormalised N̄ and T̄, the result normalised once). One compiled pass.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen.jit import Kernel, prange


def _angle(x, y, z, n0, n1, n2):
    """The angle in degrees between (x, y, z) and the unit (n0, n1, n2)."""
    length = math.sqrt(x * x + y * y + z * z)
    cos = (x * n0 + y * n1 + z * n2) / length
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def _unit3(x, y, z):
    length = math.sqrt(x * x + y * y + z * z)
    return x / length, y / length, z / length


def _quantise(value):
    """A component in [−1, 1] -> its 16-bit texel, and what a reader decodes from it."""
    q = np.rint((min(1.0, max(-1.0, value)) + 1.0) * 32767.5)
    return np.uint16(q), q / 65535.0 * 2.0 - 1.0


def _texels_kernel(corners, face, weights, normals, tangents, target, row, texels, angles):
    """texels[i] (uint16 RGB) and angles[i] = (glTF frame, per-fragment frame) in degrees of
    the texel with face[i], weights[i] (3,) and the surface's unit normal target[row[i]].
    Scalars only: an array allocated per texel would cost more than the arithmetic."""
    for i in prange(face.shape[0]):
        nx = ny = nz = tx = ty = tz = bx = by = bz = sign = 0.0
        for k in range(3):
            v = corners[face[i], k]
            w = weights[i, k]
            n0, n1, n2 = normals[v, 0], normals[v, 1], normals[v, 2]
            t0, t1, t2, tw = tangents[v, 0], tangents[v, 1], tangents[v, 2], tangents[v, 3]
            nx += w * n0
            ny += w * n1
            nz += w * n2
            tx += w * t0
            ty += w * t1
            tz += w * t2
            bx += w * (n1 * t2 - n2 * t1) * tw
            by += w * (n2 * t0 - n0 * t2) * tw
            bz += w * (n0 * t1 - n1 * t0) * tw
            sign += w * tw
        # M = [T̂ B̂ N̂] (columns); M⁻¹ by the adjugate: its rows are cross products of columns
        a0, a1, a2 = _unit3(tx, ty, tz)
        b0, b1, b2 = _unit3(bx, by, bz)
        c0, c1, c2 = _unit3(nx, ny, nz)
        r00, r01, r02 = b1 * c2 - b2 * c1, b2 * c0 - b0 * c2, b0 * c1 - b1 * c0   # B̂ × N̂
        r10, r11, r12 = c1 * a2 - c2 * a1, c2 * a0 - c0 * a2, c0 * a1 - c1 * a0   # N̂ × T̂
        r20, r21, r22 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0   # T̂ × B̂
        det = a0 * r00 + a1 * r01 + a2 * r02
        t = row[i]
        g0, g1, g2 = target[t, 0], target[t, 1], target[t, 2]
        x, y, z = _unit3((r00 * g0 + r01 * g1 + r02 * g2) / det,
                         (r10 * g0 + r11 * g1 + r12 * g2) / det,
                         (r20 * g0 + r21 * g1 + r22 * g2) / det)
        texels[i, 0], sx = _quantise(x)
        texels[i, 1], sy = _quantise(y)
        texels[i, 2], sz = _quantise(z)
        angles[i, 0] = _angle(a0 * sx + b0 * sy + c0 * sz, a1 * sx + b1 * sy + c1 * sz,
                              a2 * sx + b2 * sy + c2 * sz, g0, g1, g2)
        sg = 1.0 if sign >= 0.0 else -1.0
        f0, f1, f2 = sg * (ny * tz - nz * ty), sg * (nz * tx - nx * tz), sg * (nx * ty - ny * tx)
        angles[i, 1] = _angle(sx * tx + sy * f0 + sz * nx, sx * ty + sy * f1 + sz * ny,
                              sx * tz + sy * f2 + sz * nz, g0, g1, g2)


_texels = Kernel(_texels_kernel, helpers=(_angle, _unit3, _quantise),
                 inline=(_angle, _unit3, _quantise), parallel=True, nogil=True)


def normal_texels(frames: dict, face: np.ndarray, weights: np.ndarray, target: np.ndarray,
                  row: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(texels (m, 3) uint16, angles (m, 2) degrees: glTF frame, per-fragment frame) of the m
    texels of face (m,) with barycentric weights (m, 3) where the surface's unit normal is
    target[row] (row None: target (m, 3) itself); frames: `exporters.gltf.tangent_frames` of
    the level."""
    m = len(face)
    texels = np.empty((m, 3), np.uint16)
    angles = np.empty((m, 2))
    row = np.arange(m) if row is None else row
    _texels(np.ascontiguousarray(frames["corners"], np.int64), np.ascontiguousarray(face),
            np.ascontiguousarray(weights), frames["normals"], frames["tangents"],
            np.ascontiguousarray(target), np.ascontiguousarray(row, np.int64), texels, angles)
    return texels, angles


def empty_texel() -> np.ndarray:
    """The texel of an unbent normal, (0, 0, 1): the fill where nothing is baked."""
    return np.array([32768, 32768, 65535], np.uint16)
