"""A level's triangles rasterised in UV, the weights of a texel in its triangle, and the fill past
the chart.

Texel (row r, column c) of an n × n map has its centre at UV (x, y) = ((c + ½)/n, 1 − (r + ½)/n)
(row 0 the image's top, hairgen's V up). A texel belongs to the first triangle (in face order)
that holds its centre, edges included: deterministic, and charts do not overlap (SPEC §5).
"""

from __future__ import annotations

import numpy as np

from hairgen.jit import Kernel


def _corners(uv, i0, i1, i2, n):
    """A triangle's corners in texel units, y down the image, and twice its signed area."""
    x0, y0 = uv[i0, 0] * n, (1.0 - uv[i0, 1]) * n
    x1, y1 = uv[i1, 0] * n, (1.0 - uv[i1, 1]) * n
    x2, y2 = uv[i2, 0] * n, (1.0 - uv[i2, 1]) * n
    det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    return x0, y0, x1, y1, x2, y2, det


def _barycentric(x0, y0, x1, y1, x2, y2, det, r, c):
    """(b1, b2): texel (r, c)'s centre's weights of the second and third corner."""
    px, py = c + 0.5, r + 0.5
    b1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) / det
    b2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) / det
    return b1, b2


def _raster_kernel(uv, corners, n, face):
    """face[r, c] = the first triangle holding texel (r, c)'s centre (−1: none). uv (S, 2),
    corners (F, 3)."""
    eps = 1e-12
    for f in range(corners.shape[0]):
        x0, y0, x1, y1, x2, y2, det = _corners(uv, corners[f, 0], corners[f, 1],
                                               corners[f, 2], n)
        if det == 0.0:
            continue
        c_lo = max(int(np.floor(min(x0, x1, x2) - 0.5)), 0)
        c_hi = min(int(np.ceil(max(x0, x1, x2) - 0.5)), n - 1)
        r_lo = max(int(np.floor(min(y0, y1, y2) - 0.5)), 0)
        r_hi = min(int(np.ceil(max(y0, y1, y2) - 0.5)), n - 1)
        for r in range(r_lo, r_hi + 1):
            for c in range(c_lo, c_hi + 1):
                if face[r, c] >= 0:
                    continue
                b1, b2 = _barycentric(x0, y0, x1, y1, x2, y2, det, r, c)
                if b1 >= -eps and b2 >= -eps and b1 + b2 <= 1.0 + eps:
                    face[r, c] = f


def texel_weights(uv, corners, n, texel, f):
    """The barycentric weights (w0, w1, w2) of texel (flat id) texel's centre in triangle f."""
    x0, y0, x1, y1, x2, y2, det = _corners(uv, corners[f, 0], corners[f, 1], corners[f, 2], n)
    b1, b2 = _barycentric(x0, y0, x1, y1, x2, y2, det, texel // n, texel % n)
    return 1.0 - b1 - b2, b1, b2


def _fill_kernel(inside, queue, reached, image):
    """image (n², k) uint16 or uint8 (a view of the map's bytes) with every texel outside
    (inside (n, n) False) set to the value of the inside texel a breadth-first search from every
    inside texel at once reaches it from (8 neighbours, in a fixed order): the chessboard-nearest inside
    texel, ties by scan order. A texel reached takes the value of the one it is reached from,
    which holds its own source's. The search starts from the inside texels with an outside
    neighbour only: from the others it reaches nothing that is not reached already, so every
    texel gets the same source. queue (n²,), reached (n, n) bool: scratch."""
    n = inside.shape[0]
    k = image.shape[1]
    tail = 0
    # an inside texel is a seed unless its 3 x 3 block (within the image) is inside: per row r,
    # column[c + 1] = whether column c of rows r - 1..r + 1 is, then three columns side by side
    column = np.empty(n + 2, np.bool_)
    column[0] = column[n + 1] = True
    for r in range(n):
        above, below = max(r - 1, 0), min(r + 1, n - 1)
        for c in range(n):
            column[c + 1] = inside[above, c] and inside[r, c] and inside[below, c]
            reached[r, c] = inside[r, c]
        for c in range(n):
            if inside[r, c] and not (column[c] and column[c + 1] and column[c + 2]):
                queue[tail] = r * n + c
                tail += 1
    head = 0
    while head < tail:
        t = queue[head]
        head += 1
        r, c = t // n, t % n
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < n and 0 <= cc < n and not reached[rr, cc]:
                    reached[rr, cc] = True
                    u = rr * n + cc
                    for j in range(k):
                        image[u, j] = image[t, j]
                    queue[tail] = u
                    tail += 1


def _listed_kernel(face, index, faces):
    """The texels holding a face, in flat order: index[k], faces[k] the k-th's flat id and
    face (index and faces sized to their count)."""
    m = 0
    for t in range(face.shape[0]):
        if face[t] >= 0:
            index[m], faces[m] = t, face[t]
            m += 1


_listed = Kernel(_listed_kernel, nogil=True)
_raster = Kernel(_raster_kernel, helpers=(_corners, _barycentric),
                 inline=(_corners, _barycentric), nogil=True)
# the helpers a kernel needs to call `texel_weights`
WEIGHT_HELPERS = (_corners, _barycentric, texel_weights)
# a raster's flat texel ids and face ids (and the fill's queue of texels): int32, half the
# memory of int64 at every resolution the config allows (n² < 2³¹ up to n = 46340)
TEXEL_ID = np.int32
# texels per task of a map kernel's parallel loop (`tangent`, `displacement`), each task's
# report sums kept apart: a fixed split, so that a report is the same on every machine
BLOCK = 4096
_fill = Kernel(_fill_kernel, nogil=True)


def rasterise(uv: np.ndarray, corners: np.ndarray, resolution: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """(index (m,) the flat ids (row · n + column) of the texels inside a triangle, ascending;
    face (m,) the first triangle holding each) of the triangles corners (F, 3) over uv (S, 2)
    at n = resolution. Their barycentric weights are computed where used (`texel_weights`:
    an (n, n, 3) array of them would be 100 MB at 2048²)."""
    n = int(resolution)
    uv = np.ascontiguousarray(uv, np.float64)
    corners = np.ascontiguousarray(corners, np.int64)
    face = np.full((n, n), -1, np.int32)  # a face id per texel: int32 halves a large map's memory
    _raster(uv, corners, n, face)
    flat = face.reshape(-1)
    count = int(np.count_nonzero(flat >= 0))
    index, faces = np.empty(count, TEXEL_ID), np.empty(count, TEXEL_ID)
    _listed(flat, index, faces)
    return index, faces


def covering(uv: np.ndarray, corners: np.ndarray, resolution: int) -> np.ndarray:
    """(n²,) bool: the texels inside a triangle of corners (F, 3) over uv (S, 2) at n =
    resolution (`rasterise`'s index as a mask, without listing them)."""
    n = int(resolution)
    face = np.full((n, n), -1, np.int32)
    _raster(np.ascontiguousarray(uv, np.float64), np.ascontiguousarray(corners, np.int64), n,
            face)
    return face.reshape(-1) >= 0


def fill_outside(image: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The image (n, n, k), changed in place and returned, with every texel outside the chart
    (inside False) set to its nearest inside texel's value (`_fill_kernel`: chessboard
    distance, ties by scan order): the dilation, to the whole square, that keeps mipmaps of the
    chart's edge from mixing in the empty background. Only the texels outside are written."""
    image = np.ascontiguousarray(image)  # itself if it is (a reshape of it is then a view)
    if inside.all() or not inside.any():
        return image
    n = inside.shape[0]
    rows = image.reshape(n * n, -1)
    # the texels as raw words (the fill copies them whole): 2-byte ones where a texel's bytes
    # allow, else bytes (an 8-bit RGB texel)
    word = np.uint16 if rows.shape[1] * rows.dtype.itemsize % 2 == 0 else np.uint8
    _fill(np.ascontiguousarray(inside), np.empty(n * n, TEXEL_ID), np.empty((n, n), bool),
          rows.view(word))
    return image


def fill_sources(inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(outside (o,), source (o,)): the flat ids of the texels outside the chart (inside (n, n)
    False) and of the inside texel each takes its value from in `fill_outside`, so that
    image[outside] = image[source] is that fill, for several maps at the cost of one search."""
    n = inside.shape[0]
    ids = np.arange(n * n, dtype=np.int32).reshape(n, n, 1)
    outside = np.flatnonzero(~inside.reshape(-1)).astype(TEXEL_ID)
    if not inside.any():
        return outside[:0], outside[:0]
    return outside, fill_outside(ids, inside).reshape(-1)[outside]
