"""The vertices a glTF reader gets from a mesh with face-varying UVs (SPEC §5, §6): one per
distinct (vertex, uv index) pair of the face corners, with unit normals and tangents along the
strands (xyz unit root -> tip, w the UV chart's handedness as MikkTSpace defines it; the
convention is `exporters.gltf`'s docstring). The GLB is written from them and a baked
tangent-space map (SPEC §10) is relative to them, so both take them from here.
"""

from __future__ import annotations

import numpy as np

from hairgen.mesh import Mesh, vertex_normals


def vertex_attributes(mesh: Mesh):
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
    """The tangent frames a glTF reader gets from `exporters.gltf`'s GLB of `mesh` (which has
    UVs), as the float32 values written (`vertex_attributes`), in float64: {"corners" (F, 3) GLB
    vertex per face corner, "uv" (S, 2) (hairgen's convention, V up), "points", "normals"
    (S, 3), "tangents" (S, 4)} (S GLB vertices; tangents' w the handedness). What a baked
    tangent-space map is relative to.
    """
    points, normals, tangents, src_uv, corners = vertex_attributes(mesh)

    def written(a):
        return np.ascontiguousarray(a.T.astype(np.float32).astype(np.float64))

    return {"corners": corners, "uv": written(mesh.uv[src_uv].T), "points": written(points),
            "normals": written(normals), "tangents": written(tangents)}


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
