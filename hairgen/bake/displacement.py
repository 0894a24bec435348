"""The displacement map's texels: the surface's point minus the level's flat point.

Per texel (a point of face f with barycentric weights w): P̄ = Σ_k w_k·P_k, the level's flat,
linearly interpolated point (the GLB's positions, as a renderer subdividing the level linearly
gets it), and the texel X* − P̄, float32 x, y, z in metres, export frame. One compiled pass.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen.bake.raster import BLOCK, TEXEL_ID, WEIGHT_HELPERS, texel_weights
from hairgen.jit import Kernel, prange


def _offsets_kernel(uv, n, corners, index, face, points, target, image, partial):
    """image[index[i]] (float32 xyz) = target[index[i]] − the level's interpolated point at
    the centre of texel index[i] in face[i]; partial[b] = (max, sum of squares) of the
    offsets' lengths over block b of BLOCK texels."""
    m = index.shape[0]
    for b in prange((m + BLOCK - 1) // BLOCK):
        longest = squares = 0.0
        for i in range(b * BLOCK, min(m, (b + 1) * BLOCK)):
            t, f = index[i], face[i]
            w0, w1, w2 = texel_weights(uv, corners, n, t, f)
            v0, v1, v2 = corners[f, 0], corners[f, 1], corners[f, 2]
            length2 = 0.0
            for k in range(3):
                flat = 0.0 + w0 * points[v0, k]  # summed from 0, as numpy's sum() did
                flat = flat + w1 * points[v1, k]
                flat = flat + w2 * points[v2, k]
                offset = target[t, k] - flat
                image[t, k] = np.float32(offset)
                length2 += offset * offset
            longest = max(longest, math.sqrt(length2))
            squares += length2
        partial[b, 0], partial[b, 1] = longest, squares


_offsets = Kernel(_offsets_kernel, helpers=WEIGHT_HELPERS, inline=WEIGHT_HELPERS,
                  parallel=True, nogil=True)


def displacement_texels(frames: dict, resolution: int, index: np.ndarray, face: np.ndarray,
                        target: np.ndarray, image: np.ndarray) -> dict[str, float]:
    """Write the displacement map's texels index (m,) (flat ids, `raster.rasterise`, in
    triangles face (m,)) into image (n², 3) float32, the surface's point at texel t being
    target[t] (n², 3); frames: `tangent_space.tangent_frames` of the level. Returns the
    offsets' max and RMS length in metres ("max_m", "rms_m")."""
    m = len(index)
    if not m:
        return {"max_m": 0.0, "rms_m": 0.0}
    partial = np.empty(((m + BLOCK - 1) // BLOCK, 2))
    _offsets(frames["uv"], int(resolution), np.ascontiguousarray(frames["corners"], np.int64),
             np.ascontiguousarray(index, TEXEL_ID), np.ascontiguousarray(face, TEXEL_ID),
             frames["points"], target, image, partial)
    return {"max_m": float(partial[:, 0].max()), "rms_m": float(np.sqrt(partial[:, 1].sum() / m))}
