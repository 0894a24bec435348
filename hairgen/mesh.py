"""The one value type that flows between the stages, and the functions derived from it.

Every stage takes a Mesh and returns a new one; nothing mutates. Arrays are made read-only.
Through the pipeline the mesh lives in the design frame of SPEC §1 (z up, the cap centred at the
origin); `to_export_frame` maps it to the files' frame of SPEC §6 (Y up, +Z forward) just before
export.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hairgen.jit import Kernel, read_only

CAP, BACK = 0, 1  # values of Mesh.part


def _frozen(a, dtype, shape, name):
    """`a` as a read-only C-contiguous array of `dtype`: the caller's array itself where it
    already is one, else a converted copy. Not a defensive copy: every stage would pay for
    copying every array of the full-resolution mesh."""
    if a is None:
        return None
    arr = np.asarray(a, dtype=dtype, order="C")
    if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape)):
        raise ValueError(f"Mesh.{name}: expected shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh with the per-vertex data the later stages need.

    vertices  (V, 3) float64, metres
    faces     (F, 3) int64, counter-clockwise seen from outside (normals face outward)
    normals   (V, 3) float64 unit, smooth vertex normals, or None
    tangents  (V, 3) float64 unit, along the strands (root -> tip), or None
    part      (V,) int8, CAP or BACK (joint vertices are CAP with v = 1), or None
    u, v      (V,) float64 surface parameters of SPEC §1 (u in [0, 1) on the cap, [0, 1/2] on
              the back), or None
    uv        (T, 2) float64 texture coordinates in [0, 1]^2, or None
    uv_faces  (F, 3) int64 indices into uv, one per face corner (UV seams split here, never in
              the vertices), or None

    A Mesh takes the arrays it is given (copying only to convert dtype or layout) and makes them
    read-only: hand them over and do not write to them, or to what they view, afterwards.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    tangents: np.ndarray | None = None
    part: np.ndarray | None = None
    u: np.ndarray | None = None
    v: np.ndarray | None = None
    uv: np.ndarray | None = None
    uv_faces: np.ndarray | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "vertices", _frozen(self.vertices, np.float64, (None, 3), "vertices"))
        n = len(self.vertices)
        set_(self, "faces", _frozen(self.faces, np.int64, (None, 3), "faces"))
        for name, dtype, shape in (
            ("normals", np.float64, (n, 3)),
            ("tangents", np.float64, (n, 3)),
            ("part", np.int8, (n,)),
            ("u", np.float64, (n,)),
            ("v", np.float64, (n,)),
            ("uv", np.float64, (None, 2)),
            ("uv_faces", np.int64, (len(self.faces), 3)),
        ):
            set_(self, name, _frozen(getattr(self, name), dtype, shape, name))
        if (self.uv is None) != (self.uv_faces is None):
            raise ValueError("Mesh.uv and Mesh.uv_faces come together")

    def replace(self, **changes) -> "Mesh":
        """A copy with some fields replaced (arrays are re-checked)."""
        return dataclasses.replace(self, **changes)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) non-normalized face normals; their length is twice the face area."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def _face_normal(vertices, a, b, c):
    """(b − a) × (c − a) of three vertex indices, as three floats."""
    e1x = vertices[b, 0] - vertices[a, 0]
    e1y = vertices[b, 1] - vertices[a, 1]
    e1z = vertices[b, 2] - vertices[a, 2]
    e2x = vertices[c, 0] - vertices[a, 0]
    e2y = vertices[c, 1] - vertices[a, 1]
    e2z = vertices[c, 2] - vertices[a, 2]
    return e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x


def _vertex_normals_kernel(vertices, faces, out):
    """out[v] = unit sum of the (area-weighted) normals of v's faces; +z where that is zero."""
    out[:] = 0.0
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        nx, ny, nz = _face_normal(vertices, a, b, c)
        for k in range(3):
            v = faces[f, k]
            out[v, 0] += nx
            out[v, 1] += ny
            out[v, 2] += nz
    for v in range(out.shape[0]):
        length = np.sqrt(out[v, 0] ** 2 + out[v, 1] ** 2 + out[v, 2] ** 2)
        if length > 0.0:
            out[v, 0] /= length
            out[v, 1] /= length
            out[v, 2] /= length
        else:
            out[v, 2] = 1.0


_normals = Kernel(_vertex_normals_kernel, helpers=(_face_normal,))


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) smooth unit vertex normals, area-weighted; zero-area neighbourhoods give +z.

    A compiled serial loop over the faces, so the sums run in face order: deterministic.
    """
    out = np.empty((len(vertices), 3))
    _normals(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int64),
             out)
    return out


def to_export_frame(mesh: Mesh) -> Mesh:
    """Map the design frame (z up) to the files' frame (Y up, +Z forward): (x, y, z) -> (x, z, -y).

    A proper rotation about x, so winding and handedness are kept (SPEC §6).
    """

    def rot(a):
        return None if a is None else np.stack([a[:, 0], a[:, 2], -a[:, 1]], axis=1)

    return mesh.replace(vertices=rot(mesh.vertices), normals=rot(mesh.normals),
                        tangents=rot(mesh.tangents))


# The design frame (SPEC §1) -> the files' frame (SPEC §6) as a 4x4 for column vectors: what
# `to_export_frame` does, for the manifest and for maps composed with a head file's frame.
EXPORT_FRAME = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0],
                         [0.0, 0.0, 0.0, 1.0]])


def transformed(mesh: Mesh, matrix: np.ndarray) -> Mesh:
    """`mesh` mapped by the (4, 4) similarity `matrix` (a rotation times a positive scale, then
    a translation; column vectors, p' = matrix @ [p, 1]): vertices moved and scaled, normals and
    tangents turned only, so they stay unit. A proper rotation keeps winding and handedness."""
    linear = np.asarray(matrix, dtype=np.float64)[:3, :3]
    scale = float(np.cbrt(np.linalg.det(linear)))
    if not scale > 0:
        raise ValueError("transformed: expected a proper similarity (positive determinant)")
    turn = linear / scale

    def rot(a):
        return None if a is None else a @ turn.T

    return mesh.replace(vertices=mesh.vertices @ linear.T + np.asarray(matrix)[:3, 3],
                        normals=rot(mesh.normals), tangents=rot(mesh.tangents))


def _faces_round_kernel(F, start, faces_of):
    """The faces round every vertex as CSR, by a counting sort: start (V + 1,) zeros in, the
    runs' starts out; faces_of (3F,) the face ids, ascending within each vertex's run."""
    for i in range(F.shape[0]):
        for k in range(3):
            start[F[i, k] + 1] += 1
    for v in range(start.shape[0] - 1):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    for i in range(F.shape[0]):
        for k in range(3):
            v = F[i, k]
            faces_of[fill[v]] = i
            fill[v] += 1


_faces_round = Kernel(_faces_round_kernel)


def faces_round(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The faces round each of n vertices as CSR: (start (n + 1,), face (3F,)), the faces round
    vertex i being face[start[i]:start[i + 1]], ascending (a face listed once per corner)."""
    start = np.zeros(n + 1, np.int64)
    face = np.empty(3 * len(faces), np.int64)
    _faces_round(read_only(np.ascontiguousarray(faces, np.int64)), start, face)
    return start, face


def scatter_sum(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """(n, k): row i the sum of the rows of values (m, k) whose index (m,) is i, in order."""
    return np.stack([np.bincount(index, weights=values[:, k], minlength=n)
                     for k in range(values.shape[1])], axis=1)


def edges_with_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) (sorted pairs) and how many faces use each (E,)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    n = int(faces.max()) + 1 if len(faces) else 1
    key = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    return np.stack([key[0] // n, key[0] % n], axis=1), key[1]


def find_root(parent, i):
    """The root of i in the union-find forest parent (n,) int64, compressing i's path to it."""
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:  # path compression
        parent[i], i = root, parent[i]
    return root


def _topology_kernel(vertices, faces, out):
    """The counts behind `topology`, in one pass over the half-edges.

    Half-edges are bucketed by their smaller vertex (a counting sort), so each undirected edge
    is a run within one small bucket: its length is the number of faces using the edge, and two
    half-edges of the same direction in a run mean inconsistent winding. Union-find over all
    edges gives the components, over boundary edges (used once) the boundary loops.
    out: [edges, boundary edges, non-manifold edges, misoriented edges, components,
    boundary loops, boundary vertices of degree != 2, unused vertices, degenerate faces].
    """
    n = vertices.shape[0]
    f = faces.shape[0]
    start = np.zeros(n + 1, np.int64)
    for i in range(f):
        for k in range(3):
            a, b = faces[i, k], faces[i, (k + 1) % 3]
            start[min(a, b) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    other = np.empty(3 * f, np.int64)  # the larger vertex, times 2, plus 1 if a > b
    for i in range(f):
        for k in range(3):
            a, b = faces[i, k], faces[i, (k + 1) % 3]
            lo = min(a, b)
            other[fill[lo]] = 2 * max(a, b) + (1 if a > b else 0)
            fill[lo] += 1
    parent = np.arange(n)
    bparent = np.arange(n)
    bdegree = np.zeros(n, np.int64)
    used = np.zeros(n, np.bool_)
    edges = boundary = nonmanifold = misoriented = 0
    for lo in range(n):
        bucket = other[start[lo]:start[lo + 1]]
        for j in range(1, bucket.shape[0]):  # insertion sort: buckets hold a few half-edges
            x = bucket[j]
            i = j - 1
            while i >= 0 and bucket[i] > x:
                bucket[i + 1] = bucket[i]
                i -= 1
            bucket[i + 1] = x
        j = 0
        while j < bucket.shape[0]:
            hi = bucket[j] // 2
            run = j
            forward = 0
            while run < bucket.shape[0] and bucket[run] // 2 == hi:
                forward += 1 - bucket[run] % 2
                run += 1
            count = run - j
            edges += 1
            used[lo] = True
            used[hi] = True
            if count > 2:
                nonmanifold += 1
            if forward > 1 or count - forward > 1:
                misoriented += 1
            ra, rb = find_root(parent, lo), find_root(parent, hi)
            if ra != rb:
                parent[ra] = rb
            if count == 1:
                boundary += 1
                bdegree[lo] += 1
                bdegree[hi] += 1
                ra, rb = find_root(bparent, lo), find_root(bparent, hi)
                if ra != rb:
                    bparent[ra] = rb
            j = run
    components = loops = bad_boundary = unused = 0
    for v in range(n):
        if not used[v]:
            unused += 1
            continue
        if find_root(parent, v) == v:
            components += 1
        if bdegree[v] > 0:
            if find_root(bparent, v) == v:
                loops += 1
            if bdegree[v] != 2:
                bad_boundary += 1
    degenerate = 0
    for i in range(f):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        nx, ny, nz = _face_normal(vertices, a, b, c)
        if a == b or b == c or c == a or nx * nx + ny * ny + nz * nz <= 1e-40:
            degenerate += 1
    out[0], out[1], out[2], out[3] = edges, boundary, nonmanifold, misoriented
    out[4], out[5], out[6], out[7], out[8] = components, loops, bad_boundary, unused, degenerate


_topology = Kernel(_topology_kernel, helpers=(find_root, _face_normal))


def _duplicates_kernel(vertices, order):
    """How many vertices repeat another's exact coordinates; order sorts them by x."""
    duplicates = 0
    i = 0
    n = order.shape[0]
    while i < n:
        j = i + 1
        while j < n and vertices[order[j], 0] == vertices[order[i], 0]:
            j += 1
        for a in range(i + 1, j):  # a run of equal x: compare y and z within it
            for b in range(i, a):
                pa, pb = order[a], order[b]
                if vertices[pa, 1] == vertices[pb, 1] and vertices[pa, 2] == vertices[pb, 2]:
                    duplicates += 1
                    break
        i = j
    return duplicates


_duplicates = Kernel(_duplicates_kernel)


def _duplicate_vertices(vertices: np.ndarray) -> int:
    """How many vertices repeat an earlier one's exact coordinates (k vertices at one point count
    k - 1, so the order within a run of equal x does not matter: numpy's quicksort, half the
    time of its stable sort)."""
    return int(_duplicates(vertices, np.argsort(vertices[:, 0])))


def topology(mesh: Mesh) -> dict:
    """The SPEC §3 invariants of a mesh, as plain numbers and flags.

    A disk has components 1, boundary_loops 1, euler 1, manifold True, and no duplicate vertices,
    degenerate faces or non-finite coordinates.
    """
    verts = np.ascontiguousarray(mesh.vertices)
    faces = np.ascontiguousarray(mesh.faces)
    c = np.zeros(9, np.int64)
    _topology(verts, faces, c)
    edges, _, nonmanifold, misoriented, components, loops, bad_boundary, unused, degenerate = \
        (int(x) for x in c)
    return {
        "vertices": int(len(verts)),
        "faces": int(len(faces)),
        "edges": edges,
        "components": components,
        "boundary_loops": loops,
        "euler": int(len(verts) - unused - edges + len(faces)),
        "manifold": nonmanifold == 0 and bad_boundary == 0,
        "consistent_winding": misoriented == 0,
        "unused_vertices": unused,
        "duplicate_vertices": _duplicate_vertices(verts),
        "degenerate_faces": degenerate,
        "finite": bool(np.all(np.isfinite(verts))),
    }


def is_disk(stats: dict) -> bool:
    """True where `topology` describes the SPEC's disk."""
    return (stats["components"] == 1 and stats["boundary_loops"] == 1 and stats["euler"] == 1
            and stats["manifold"] and stats["consistent_winding"] and stats["unused_vertices"] == 0
            and stats["duplicate_vertices"] == 0 and stats["degenerate_faces"] == 0
            and stats["finite"])


def disk_words(stats: dict) -> str:
    """What keeps `topology`'s stats from the SPEC's disk, in words about the hair's surface."""
    words = []
    if stats["components"] != 1:
        words.append(f"it came apart into {stats['components']} pieces")
    if stats["boundary_loops"] != 1 or stats["euler"] != 1:
        words.append(f"it has {stats['boundary_loops']} edges round it, not one (Euler "
                     f"characteristic {stats['euler']})")
    if not stats["manifold"] or not stats["consistent_winding"]:
        words.append("some faces fold onto others")
    if stats["degenerate_faces"] or stats["duplicate_vertices"] or stats["unused_vertices"]:
        words.append(f"{stats['degenerate_faces']} faces collapsed to nothing and "
                     f"{stats['duplicate_vertices']} vertices lie on others")
    if not stats["finite"]:
        words.append("some points are not finite numbers")
    return "; ".join(words) or "it is not one disk"
