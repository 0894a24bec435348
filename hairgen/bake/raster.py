"""A level's triangles rasterised in UV, interpolated per texel, and the fill past the chart.

Texel (row r, column c) of an n × n map has its centre at UV (x, y) = ((c + ½)/n, 1 − (r + ½)/n)
(row 0 the image's top, hairgen's V up). A texel belongs to the first triangle (in face order)
that holds its centre, edges included: deterministic, and charts do not overlap (SPEC §5).
"""

from __future__ import annotations

import numpy as np

from hairgen.jit import Kernel


def _raster_kernel(uv, corners, n, face, bary):
    """face[r, c] = the first triangle holding texel (r, c)'s centre (−1: none), bary[r, c] its
    barycentric weights. uv (S, 2), corners (F, 3)."""
    eps = 1e-12
    for f in range(corners.shape[0]):
        i0, i1, i2 = corners[f, 0], corners[f, 1], corners[f, 2]
        x0, y0 = uv[i0, 0] * n, (1.0 - uv[i0, 1]) * n  # texel units, y down the image
        x1, y1 = uv[i1, 0] * n, (1.0 - uv[i1, 1]) * n
        x2, y2 = uv[i2, 0] * n, (1.0 - uv[i2, 1]) * n
        det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if det == 0.0:
            continue
        c_lo = max(int(np.floor(min(x0, x1, x2) - 0.5)), 0)
        c_hi = min(int(np.ceil(max(x0, x1, x2) - 0.5)), n - 1)
        r_lo = max(int(np.floor(min(y0, y1, y2) - 0.5)), 0)
        r_hi = min(int(np.ceil(max(y0, y1, y2) - 0.5)), n - 1)
        for r in range(r_lo, r_hi + 1):
            py = r + 0.5
            for c in range(c_lo, c_hi + 1):
                if face[r, c] >= 0:
                    continue
                px = c + 0.5
                b1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) / det
                b2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) / det
                if b1 >= -eps and b2 >= -eps and b1 + b2 <= 1.0 + eps:
                    face[r, c] = f
                    bary[r, c, 0] = 1.0 - b1 - b2
                    bary[r, c, 1] = b1
                    bary[r, c, 2] = b2


def _fill_kernel(inside, order, source):
    """source[t] = the inside texel whose value texel t takes: itself inside, else the one a
    breadth-first search from every inside texel at once reaches it from (8 neighbours, in a
    fixed order): the chessboard-nearest inside texel, ties by scan order. order (n²,) is
    scratch for the queue."""
    n = inside.shape[0]
    head = tail = 0
    for t in range(n * n):
        if inside.flat[t]:
            source[t] = t
            order[tail] = t
            tail += 1
        else:
            source[t] = -1
    while head < tail:
        t = order[head]
        head += 1
        r, c = t // n, t % n
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < n and 0 <= cc < n and source[rr * n + cc] < 0:
                    source[rr * n + cc] = source[t]
                    order[tail] = rr * n + cc
                    tail += 1


_raster = Kernel(_raster_kernel, nogil=True)
_fill = Kernel(_fill_kernel, nogil=True)


def rasterise(uv: np.ndarray, corners: np.ndarray, resolution: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """(face (n, n) int64, −1 outside every triangle; weights (n, n, 3) barycentric) of the
    triangles corners (F, 3) over uv (S, 2) at n = resolution."""
    n = int(resolution)
    face = np.full((n, n), -1, np.int64)
    weights = np.zeros((n, n, 3))
    _raster(np.ascontiguousarray(uv, np.float64), np.ascontiguousarray(corners, np.int64), n,
            face, weights)
    return face, weights


def interpolate(values: np.ndarray, corners: np.ndarray, face: np.ndarray,
                weights: np.ndarray) -> np.ndarray:
    """(m, k) the per-vertex values (S, k) interpolated at the m texels of face (m,) with
    barycentric weights (m, 3)."""
    tri = corners[face]
    return sum(weights[:, j, None] * values[tri[:, j]] for j in range(3))


def fill_outside(image: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The image (n, n, k) with every texel outside the chart (inside False) set to its nearest
    inside texel's value (`_fill_kernel`: chessboard distance, ties by scan order): the
    dilation, to the whole square, that keeps mipmaps of the chart's edge from mixing in the
    empty background."""
    if inside.all() or not inside.any():
        return image
    n = inside.shape[0]
    source = np.empty(n * n, np.int64)
    _fill(np.ascontiguousarray(inside), np.empty(n * n, np.int64), source)
    return image.reshape(n * n, -1)[source].reshape(image.shape)
