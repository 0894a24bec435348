"""The library passes, (Prepared, target faces) -> Decimated, both quadric edge collapse that
keeps every boundary vertex where it is.

- `fast_simplification_pass` (Fast-Quadric-Mesh-Simplification), run with `preserve_border`,
  which refuses every collapse touching a boundary vertex. Its core has blind spots worked
  around rather than papered over:
  * it checks no link condition and tests flips against the normals triangles had before any
    collapse, so it can fold two triangles onto each other or turn one over. Its collapse
    record says which original vertices merged into each output vertex, so `undo_folds` undoes
    the collapses that made them -- what the missing checks would have refused -- and places the
    split clusters at their quadric optimum.
  * its error thresholds are absolute, so the mesh is scaled to a unit target edge length first
    (at metre scale every collapse is under the threshold and the order is arbitrary).
  * its angle limit freezes the crown's needles: see crown.py.
- `pymeshlab_pass` (MeshLab's meshing_decimation_quadric_edge_collapse) with preserveboundary
  (which MeshLab turns into "never collapse a boundary vertex"), preservetopology (link
  condition), preservenormal (no flips) and optimal placement; not planarquadric. Slow at a
  million faces; what it gets wrong is refused (BuildError), there being no record to mend from.
"""

from __future__ import annotations

import numpy as np

from hairgen.decimate.meshes import Decimated, Prepared, sampled_area2
from hairgen.decimate.orientation import fold_vertices, inverted
from hairgen.errors import BuildError
from hairgen.mesh import face_normals


def fast_simplification_pass(prep: Prepared, target: int) -> Decimated:
    """`prep` decimated to about `target` faces by fast-simplification, its boundary kept, the
    folds and turned-over faces it made undone. Raises BuildError where it fails or they
    cannot be mended."""
    import fast_simplification

    scale = edge_length_scale(prep.X, prep.faces, target)
    try:
        points, faces, collapses = fast_simplification.simplify(
            np.ascontiguousarray(prep.X * scale), prep.faces.astype(np.int32),
            target_count=target, agg=7.0, preserve_border=True, return_collapses=True)
    except (ValueError, RuntimeError) as exc:
        raise BuildError(f"decimate: fast-simplification could not simplify the hair's "
                         f"surface ({exc})") from exc
    points = np.asarray(points, np.float64) / scale
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    collapses = np.asarray(collapses, np.int64).reshape(-1, 2)
    clusters = _Clusters(prep, collapses)
    if not clusters.explains(faces):
        raise BuildError("decimate: fast-simplification lost track of which vertices it merged "
                         "on this hair's surface, so its folds cannot be mended"
                         + _unexpected_version())
    # A vertex no collapse moved is where it was; undo the scaling's rounding there exactly.
    moved = np.zeros(len(prep.X), bool)
    moved[collapses[:, 0]] = True
    still = ~moved[clusters.survivors]
    points[still] = prep.X[clusters.survivors[still]]
    output_of = clusters.output_of()
    dec = Decimated(points, faces, prep.keep[clusters.survivors], output_of[prep.to_prep])
    bad = _defects(points, faces, output_of, prep)
    if bad.size:
        dec = undo_folds(prep, clusters, dec, bad)
    return dec


def _defects(points: np.ndarray, faces: np.ndarray, output_of: np.ndarray,
             prep: Prepared) -> np.ndarray:
    """The vertices of folds (`fold_vertices`) and of faces turned inward (`inverted`)."""
    flipped = faces[inverted(points, faces, output_of, prep.reference_normals)].ravel()
    return np.union1d(fold_vertices(faces, len(points)), flipped)


# The fast-simplification releases whose collapse record hairgen reads (pyproject.toml)
TESTED_FAST_SIMPLIFICATION = ((0, 1, 7), (0, 3))


def _unexpected_version() -> str:
    """' (fast-simplification X is not a tested version)' where it is not, else ''."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        text = version("fast-simplification")
    except PackageNotFoundError:
        return ""
    parts = tuple(int(p) for p in text.split(".")[:3] if p.isdigit())
    low, high = TESTED_FAST_SIMPLIFICATION
    if low <= parts and parts[:2] < high:
        return ""
    return f" (fast-simplification {text} is not a version hairgen was tested with)"


def edge_length_scale(X: np.ndarray, F: np.ndarray, target: int) -> float:
    """1 / (the edge length of `target` equilateral triangles covering the surface)."""
    area = 0.5 * sampled_area2(X, F)
    return 1.0 / np.sqrt(4.0 * area / (np.sqrt(3.0) * target))


class _Clusters:
    """fast-simplification's collapse record as a forest over the prepared vertices: each
    collapse [i0, i1] makes i0 the parent of i1; an output vertex is a root with faces left."""

    def __init__(self, prep: Prepared, collapses: np.ndarray):
        self.prep = prep
        self.collapses = collapses
        n = len(prep.X)
        self.parent = np.arange(n)
        self.parent[collapses[:, 1]] = collapses[:, 0]
        self.active = np.ones(len(collapses), bool)
        self._update()

    def _update(self):
        root = self.parent.copy()
        while True:  # pointer jumping: depth halves each pass
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt
        self.root = root
        a, b, c = (root[self.prep.faces[:, k]] for k in range(3))
        alive = (a != b) & (b != c) & (c != a)
        used = np.zeros(len(root), bool)
        self.mapped = np.stack([a[alive], b[alive], c[alive]], axis=1)
        used[self.mapped.ravel()] = True
        self.survivors = np.flatnonzero(used)
        self.index = np.cumsum(used) - 1  # output index of a survivor

    @property
    def faces(self) -> np.ndarray:
        """The surviving faces in output numbering."""
        return self.index[self.mapped]

    def explains(self, faces: np.ndarray) -> bool:
        """The library keeps vertex and face order: its faces are the surviving ones renumbered."""
        return (len(self.mapped) == len(faces)
                and np.bincount(self.collapses[:, 1], minlength=1).max() <= 1
                and np.array_equal(self.faces, faces))

    def output_of(self) -> np.ndarray:
        """(n_prepared,) output index of each prepared vertex's cluster."""
        return self.index[self.root]

    def undo_last_into(self, roots: np.ndarray) -> np.ndarray:
        """Undo the latest active collapse into each of `roots`; returns the roots whose
        clusters changed (the old roots and the split-off vertices)."""
        c = self.collapses
        last = np.full(len(self.parent), -1, np.int64)
        idx = np.flatnonzero(self.active)
        np.maximum.at(last, c[idx, 0], idx)
        chosen = last[roots]
        chosen = np.unique(chosen[chosen >= 0])
        self.active[chosen] = False
        self.parent[c[chosen, 1]] = c[chosen, 1]
        old = self.root[c[chosen, 0]]
        self._update()
        return np.unique(np.concatenate([old, c[chosen, 1]]))


def undo_folds(prep: Prepared, clusters: _Clusters, dec: Decimated, bad: np.ndarray,
                rounds: int = 64) -> Decimated:
    """Split the clusters around each fold or turned-over face until none is left (SPEC §3),
    the split clusters placed at the minimum of their summed face-plane quadrics -- where the
    library placed that cluster when it made it. bad: dec's `_defects`."""
    placed = np.zeros((len(prep.X), 3))  # position of each cluster, by root
    placed[clusters.survivors] = dec.points
    faces = dec.faces

    def defects():
        return _defects(placed[clusters.survivors], faces, clusters.output_of(), prep)

    for _ in range(rounds):
        # Both sides of the fold: every vertex of a face that touches it.
        near = faces[np.isin(faces, bad).any(axis=1)].ravel()
        changed = clusters.undo_last_into(clusters.survivors[near])
        if not len(changed):
            break
        placed[changed] = _quadric_optimum(prep, clusters, changed)
        faces = clusters.faces
        bad = defects()
        if not bad.size:
            break
    undone = int(np.count_nonzero(~clusters.active))
    if bad.size:
        raise BuildError(f"decimate: fast-simplification folded the hair's surface over itself "
                         f"or turned it inward ({bad.size} vertices) and undoing {undone} of its "
                         f"collapses did not unfold it")
    return Decimated(placed[clusters.survivors], faces, prep.keep[clusters.survivors],
                     clusters.output_of()[prep.to_prep], undone)


def _quadric_optimum(prep: Prepared, clusters: _Clusters, roots: np.ndarray) -> np.ndarray:
    """(len(roots), 3) the point minimizing the summed squared distances to the planes of the
    faces around each cluster's members (Garland-Heckbert), pulled slightly to the members'
    centroid where the quadric is flat in some direction."""
    member = np.isin(clusters.root, roots)
    F = prep.faces
    touch = member[F[:, 0]] | member[F[:, 1]] | member[F[:, 2]]
    f = F[touch]
    n = face_normals(prep.X, f)
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    d = -np.einsum("ij,ij->i", n, prep.X[f[:, 0]])
    corner = f.ravel()
    ok = member[corner]
    which = np.searchsorted(roots, clusters.root[corner[ok]])
    nn = np.repeat(n, 3, axis=0)[ok]
    dd = np.repeat(d, 3)[ok]
    A = np.zeros((len(roots), 3, 3))
    b = np.zeros((len(roots), 3))
    np.add.at(A, which, nn[:, :, None] * nn[:, None, :])
    np.add.at(b, which, dd[:, None] * nn)
    idx = np.flatnonzero(member)
    mw = np.searchsorted(roots, clusters.root[idx])
    centroid = np.zeros((len(roots), 3))
    np.add.at(centroid, mw, prep.X[idx])
    centroid /= np.bincount(mw, minlength=len(roots))[:, None]
    lam = 1e-3 * np.maximum(np.trace(A, axis1=1, axis2=2), 1e-30)[:, None, None]
    return np.linalg.solve(A + lam * np.eye(3), (lam[:, :, 0] * centroid - b)[..., None])[..., 0]


def pymeshlab_pass(prep: Prepared, target: int) -> Decimated:
    """`prep` decimated to about `target` faces by pymeshlab, its boundary kept. Raises
    BuildError where it fails or leaves folded or turned-over faces (there is no record of its
    collapses to mend them from)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    # The vertex quality travels with the vertex that survives a collapse: it names the survivor.
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=prep.X, face_matrix=prep.faces.astype(np.int32),
                               v_scalar_array=np.arange(len(prep.X), dtype=np.float64)))
    try:
        # Every parameter spelled out: pymeshlab keeps a filter's last values for the next call
        # in the process (after qualitythr=0 a later default call stops at a tenth of its way).
        # preserveboundary: MeshLab then never collapses a boundary vertex, and boundaryweight
        # (for its boundary quadrics) has no effect. planarquadric off: it doubles the RMS
        # deviation of the wavy shell. autoclean off: it deletes zero-area faces silently;
        # here such a face fails the disk check instead.
        ms.meshing_decimation_quadric_edge_collapse(
            targetfacenum=int(target), targetperc=0.0, qualitythr=0.3, preserveboundary=True,
            boundaryweight=1.0, preservenormal=True, preservetopology=True,
            optimalplacement=True, planarquadric=False, planarweight=0.001, qualityweight=False,
            autoclean=False, selected=False)
    except pymeshlab.PyMeshLabException as exc:
        raise BuildError(f"decimate: pymeshlab could not simplify the hair's surface "
                         f"({exc})") from exc
    out = ms.current_mesh()
    survivor = np.rint(out.vertex_scalar_array()).astype(np.int64)
    faces = np.asarray(out.face_matrix(), np.int64)
    points = np.asarray(out.vertex_matrix(), np.float64)
    used = np.zeros(len(points), bool)
    used[faces.ravel()] = True
    if not used.all():  # vertices the collapses left without faces: dropped, renumbered
        index = np.cumsum(used) - 1
        points, survivor, faces = points[used], survivor[used], index[faces]
    owner = _kdtree_nearest(points, prep.X)[prep.to_prep]
    reference = None if prep.reference_normals is None else prep.normals[prep.to_prep]
    if fold_vertices(faces, len(points)).size or inverted(points, faces, owner,
                                                          reference).any():
        raise BuildError("decimate: pymeshlab folded the hair's surface over itself or "
                         "turned it inward")
    return Decimated(points, faces, prep.keep[survivor], owner)


def _kdtree_nearest(X: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Nearest vertex of X to each query (for methods that do not say which vertices merged)."""
    from scipy.spatial import cKDTree

    return cKDTree(X).query(Q)[1].astype(np.int64)
