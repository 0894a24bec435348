"""Decimate the welded full-resolution disk to a face budget (SPEC §4).

The boundary loop keeps its place and the mesh stays a disk; the report gives the deviation from
the full-resolution surface. Two methods, both quadric edge collapse:

- `fast-simplification` (Fast-Quadric-Mesh-Simplification). Run with `preserve_border`, which
  refuses every collapse touching a boundary vertex, so the boundary is kept exactly. Its core
  has blind spots this module works around rather than papers over:
  * it refuses any collapse that leaves a triangle with an angle under ~2.6° (|cos| > 0.999),
    so the crown of the uniform (u, v) grid -- rings whose spacing around is a small fraction of
    the spacing between rings -- stays frozen at full resolution (a seventh of a 50k budget
    spent on slivers). `_thin_crown` thins those rings beforehand, keeping original vertices.
  * it checks no link condition and tests flips against the normals triangles had before any
    collapse, so it can fold two triangles onto each other or turn one over. Its collapse
    record says which original vertices merged into each output vertex, so `_undo_folds` undoes
    the collapses that made them -- what the missing checks would have refused -- and places the
    split clusters at their quadric optimum.
  * its error thresholds are absolute, so the mesh is scaled to a unit target edge length first
    (at metre scale every collapse is under the threshold and the order is arbitrary).
- `pymeshlab` (MeshLab's meshing_decimation_quadric_edge_collapse) with preserveboundary (which
  MeshLab turns into "never collapse a boundary vertex"), preservetopology (link condition),
  preservenormal (no flips) and optimal placement; not planarquadric. Slow at a million faces;
  what it gets wrong is refused (BuildError), there being no record to mend from.

Both keep every full-resolution boundary vertex, so `_coarsen_boundary` then thins the boundary
loop itself with half-edge collapses onto neighbouring boundary vertices: the boundary vertices
that remain are original ones, on the original polyline. Where that falls short of the budget,
another library pass takes the rest from the interior. The pole stays a vertex (`_keep_pole`).

Both libraries are single-threaded: from `_TWO_CORES_FACES` on, the cap and the back are
decimated at once, one in a forked process (`_on_two_cores`), which then also samples the
deviation while this process carries (part, u, v) over by closest-point projection onto the
full-resolution surface (`hairgen.closest`, a local search from a nearby original vertex).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from hairgen.closest import Projection, Surface, closest
from hairgen.errors import BuildError
from hairgen.mesh import (BACK, CAP, Mesh, face_normals, is_disk, scatter_sum, topology,
                          vertex_normals)

# Removing a boundary vertex may cut the loop by at most this fraction of the new edge's length
# (a 0.1 m rim is cut by 0.3 % at 50k faces; 0.05 is an arc turning 23° per edge). Where that
# keeps the boundary from giving up its share, another library pass takes it from the interior.
_CHORD_TOLERANCE = 0.05
# A boundary collapse must not turn any triangle by more than this, nor make one worse than
# _MIN_QUALITY (1 is equilateral) unless it already was.
_MAX_TURN_COS = np.cos(np.radians(40.0))
_MIN_QUALITY = 0.1
# A face of the shell is turned inward when it leans past this from SPEC §1's outward normal
# (-0.1: 96°; strong displacement stands full-resolution faces up to about 86°).
_INWARD_COS = -0.1
_DEVIATION_SAMPLES = 8192  # per direction, plus every decimated vertex
# Boundary vertices whose original polyline turns more than this are corners and stay.
_CORNER_COS = np.cos(np.radians(50.0))
# Above target by more than this after the boundary pass: a second library pass.
_FACE_TOLERANCE = 0.01
_MAX_PASSES = 4
# From this many faces the library runs on two parts at once, one in a forked process; each
# part gets this much of its share of the faces, so that the last pass has the cut's full-
# resolution strip to decimate (two faces per cut edge a side, about 2 % at 1M -> 50k).
_TWO_CORES_FACES = 300_000
_PART_SHARE = 1.03
# The crown's part also thins and stitches the crown before its library run (~0.08 s at 1M
# faces), so it gives this fraction of all faces to the other part and both finish together
# (at 0 this process waited a median 0.014-0.022 s for the helper, at 0.015 0.003-0.006 s).
_CROWN_PART_HANDICAP = 0.015


def decimate(mesh: Mesh, cfg, rng: np.random.Generator,
             ready: Callable[[Mesh], None] | None = None) -> tuple[Mesh, dict]:
    """Decimate `mesh` (the welded disk, design frame) to `cfg.faces_for(len(mesh.faces))` faces.

    cfg is `config.Decimate` (method "fast-simplification" or "pymeshlab"); rng breaks ties in
    the boundary pass and draws the deviation samples. ready, if given, is called with a Mesh of
    the result's vertices, faces and normals as soon as those are final, before the transfer of
    (part, u, v) and the deviation report (the pipeline starts the preview there); not where
    the mesh is already within the budget.
    Returns the decimated Mesh -- vertices
    (V', 3) m, faces (F', 3), smooth normals, part/u/v transferred from the full mesh (None
    where the input has none) -- and the report: method, target_faces, faces, vertices, the
    deviation from the full-resolution surface (deviation_max_m / _rms_m / _max_fraction /
    _rms_fraction: max and RMS of distances sampled both ways, metres and fraction of the
    bounding-box diagonal, and each direction apart), boundary_drift_m (farthest decimated
    boundary vertex from the original boundary polyline), boundary_chord_m (farthest original
    boundary vertex from the decimated boundary polyline) and what the work-arounds did
    (library_passes, crown_vertices_removed, boundary_vertices_removed, collapses_undone).
    Raises BuildError if the method cannot keep the disk.
    """
    if cfg.method not in ("fast-simplification", "pymeshlab"):
        raise BuildError(f"decimate: unknown method {cfg.method!r}")
    full = _Full.of(mesh)
    target = cfg.faces_for(len(mesh.faces))
    report = {"method": cfg.method, "target_faces": int(target)}
    if target >= len(mesh.faces):
        # Nothing to remove: the full mesh already fits the budget.
        out = mesh.replace(normals=vertex_normals(mesh.vertices, mesh.faces))
        report.update(faces=len(mesh.faces), vertices=len(mesh.vertices), library_passes=0,
                      pole="kept" if full.part is not None else "none",
                      crown_vertices_removed=0,
                      boundary_vertices_removed=0, collapses_undone=0,
                      boundary_vertices=len(full.loop), boundary_vertices_full=len(full.loop),
                      boundary_drift_m=0.0, boundary_chord_m=0.0, **_zero_deviation(full))
        return out, report

    # Boundary vertices to remove afterwards: as many as a uniform density at the target would
    # drop (the boundary keeps the same share of vertices); each such collapse removes one face.
    n_loop = len(full.loop)
    keep_boundary = max(min(n_loop, 8), round(n_loop * np.sqrt(target / len(mesh.faces))))
    boundary_budget = n_loop - keep_boundary

    run = _fast_simplification if cfg.method == "fast-simplification" else _pymeshlab
    if cfg.method == "fast-simplification":
        import fast_simplification  # noqa: F401 -- here, not in a forked helper (see _Helper)
    else:
        import pymeshlab  # noqa: F401
    helper = None
    if len(mesh.faces) >= _TWO_CORES_FACES:
        dec, helper, dropped = _on_two_cores(full, target + boundary_budget,
                                             target + boundary_budget, run)
    else:
        crown = _thin_crown(full, target + boundary_budget)
        dropped = 0 if crown is None else crown.removed
        n_faces = len(mesh.faces) if crown is None else crown.faces
        boundary_budget = min(boundary_budget, max(0, n_faces - target))
        if target + boundary_budget >= n_faces:
            dec = _Decimated.identity(_prepare(full, crown))
        else:
            dec = run(_prepare(full, crown), target + boundary_budget)
    try:
        return _finish(full, dec, dropped, target, boundary_budget, run, cfg.method, helper,
                       report, rng, ready)
    finally:
        if helper is not None:
            helper.close()


def _finish(full, dec, dropped, target, boundary_budget, run, method, helper, report, rng,
            ready):
    """The rest of `decimate` after the first library pass: the boundary pass, more library
    passes if short of the budget, `ready`, the transfer, the checks and the report."""
    _require_boundary_kept(dec, full.X, full.loop, method)
    removed = _coarsen_boundary(dec, full, boundary_budget, rng)
    dec = dec.compact()
    passes = 1
    while len(dec.faces) > target * (1.0 + _FACE_TOLERANCE) and passes < _MAX_PASSES:
        # The boundary could not give up all it was meant to (a sliver or a corner in the
        # way), or mending folds put faces back: take the rest from the interior with another
        # pass over the decimated mesh, its boundary kept.
        again = run(dec.prepared(full.normals, full.part is not None), target)
        _require_boundary_kept(again, dec.points, _boundary_loop(dec.faces, len(dec.points)),
                               method)
        passes += 1
        if len(again.faces) >= len(dec.faces):
            break
        dec = dec.then(again)

    pole = _keep_pole(dec, full)
    P, G = dec.points, dec.faces
    normals = vertex_normals(P, G)
    if ready is not None:
        ready(Mesh(vertices=P, faces=G, normals=normals))
    # The sampled deviation runs on the helper's core while this one does the transfer.
    seed = int(rng.integers(2**63))
    if helper is None:
        helper = _Helper(_sampled_deviation, (full, P, G, dec.owner, seed), None,
                         parallel=False)
    else:
        helper.submit(_sampled_deviation, P, G, dec.owner, seed)
    proj = closest(full.surface, P, dec.nearest_original(full.X))
    part, u, v = _transfer(full, proj)
    inverted = int(np.count_nonzero(_inverted(P, G, dec.owner, full.reference_normals)))
    out = Mesh(vertices=P, faces=G, normals=normals, part=part, u=u, v=v)
    stats = topology(out)
    if not is_disk(stats) or inverted:
        bad = {k: stats[k] for k in ("components", "boundary_loops", "euler", "manifold",
                                     "consistent_winding", "unused_vertices",
                                     "duplicate_vertices", "degenerate_faces")}
        raise BuildError(f"decimate: {method} could not keep the disk (SPEC §4): {bad}, "
                         f"{inverted} faces turned inward")

    report.update(faces=len(G), vertices=len(P), library_passes=passes, pole=pole,
                  crown_vertices_removed=int(dropped),
                  boundary_vertices_removed=removed, collapses_undone=dec.undone,
                  boundary_vertices_full=len(full.loop))
    report.update(_boundary_report(full, dec))
    report.update(_deviation(full, proj, helper.result()))
    return out, report


def _keep_pole(dec: "_Decimated", full: "_Full") -> str:
    """Give the decimated mesh a vertex exactly at the pole, in place. Returns how: "kept"
    (a vertex is there), "moved" (the vertex standing for the pole was put back on it),
    "inserted" (the face or edge the pole lies on was split at it), or "none".

    SPEC §1: the pole is one vertex; the flow UVs (SPEC §5) cut their chart at it, and a face
    around a pole the decimation moved can enclose the crown. Moving the vertex standing for
    the pole (its cluster took the pole in) is refused where a face around it would turn by
    more than 60° or inward; then the pole is inserted into the face it lies on (or, near an
    edge of it, into that edge) -- two or three faces more, each corner a point of the full
    surface.
    """
    if full.part is None:
        return "none"
    pole = np.flatnonzero((full.part == CAP) & (full.v == 0))
    if len(pole) != 1:
        return "none"
    pole = int(pole[0])
    at = full.X[pole]
    P, G = dec.points, dec.faces
    k = int(dec.owner[pole])
    if np.array_equal(P[k], at):
        return "kept"
    moved = P.copy()
    moved[k] = at
    if _turns_fine(P, moved, G[np.any(G == k, axis=1)]):
        dec.points[k] = at
        dec.orig[k] = pole
        return "moved"
    # Insert: the pole's closest point on the decimated surface says which face (or edge).
    proj = closest(Surface(P, G), at[None], np.array([k]))
    f, w = int(proj.face[0]), proj.bary[0]
    tri = G[f]
    n = len(P)
    if w.min() > 0.15:
        new_faces = np.array([[tri[0], tri[1], n], [tri[1], tri[2], n], [tri[2], tri[0], n]])
        old = np.array([f])
    else:
        j = int(np.argmin(w))  # the pole is on (or near) the edge opposite corner j
        a, b = tri[(j + 1) % 3], tri[(j + 2) % 3]
        other = np.flatnonzero(np.any(G == a, axis=1) & np.any(G == b, axis=1))
        other = other[other != f]
        if len(other) != 1:
            return "none"
        g = G[int(other[0])]
        d = int(g[~np.isin(g, (a, b))][0])
        new_faces = np.array([[a, n, tri[j]], [n, b, tri[j]], [b, n, d], [n, a, d]])
        old = np.array([f, int(other[0])])
    grown = np.concatenate([P, at[None]])
    before = np.repeat(face_normals(P, G[old]), len(new_faces) // len(old), axis=0)
    if not _normals_fine(before, face_normals(grown, new_faces), grown[new_faces].mean(axis=1)):
        return "none"
    keep = np.ones(len(G), bool)
    keep[old] = False
    dec.points = grown
    dec.faces = np.concatenate([G[keep], new_faces])
    dec.orig = np.append(dec.orig, pole)
    dec.owner = dec.owner.copy()
    dec.owner[pole] = n
    return "inserted"


def _turns_fine(before_points: np.ndarray, after_points: np.ndarray, faces: np.ndarray) -> bool:
    """No face turns by more than 60° or (SPEC §1's outward) inward between the two positions."""
    return _normals_fine(face_normals(before_points, faces), face_normals(after_points, faces),
                         after_points[faces].mean(axis=1))


def _normals_fine(before: np.ndarray, after: np.ndarray, centres: np.ndarray) -> bool:
    """Faces with normals before -> after (k, 3) and centres (k, 3) m: none turned by more than
    60°, none leaning inward past _INWARD_COS."""
    return bool(np.all(_cos(before, after) > 0.5)
                and not np.any(_cos(after, _outward(centres)) < _INWARD_COS))


def _rows(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """a[mask] for a 2-D a, several times faster on a million rows than boolean indexing."""
    return np.compress(mask, a, axis=0)


def _extent(X: np.ndarray) -> np.ndarray:
    """(3,) size of the bounding box of X (n, 3), column by column (an axis-0 reduction over
    a million rows is an order of magnitude slower)."""
    return np.array([X[:, k].max() - X[:, k].min() for k in range(X.shape[1])])


# --------------------------------------------------------------------------------------------
# The full-resolution mesh and its boundary


@dataclass
class _Full:
    """The full-resolution reference: X (V, 3) m, F (F, 3), normals (V, 3), part/u/v or None,
    loop (L,) its boundary vertices in order, loop_pos (V,) each vertex's place in loop (-1 off
    the boundary), surface for closest points, cols F's three columns, contiguous
    (per-corner lookups over a million faces are faster on them)."""

    X: np.ndarray
    F: np.ndarray
    normals: np.ndarray
    part: np.ndarray | None
    u: np.ndarray | None
    v: np.ndarray | None
    loop: np.ndarray
    loop_pos: np.ndarray
    surface: Surface
    cols: list[np.ndarray]

    @staticmethod
    def of(mesh: Mesh) -> "_Full":
        X, F = mesh.vertices, mesh.faces
        normals = mesh.normals if mesh.normals is not None else vertex_normals(X, F)
        has_uv = mesh.part is not None and mesh.u is not None and mesh.v is not None
        loop = _boundary_loop(F, len(X))
        pos = np.full(len(X), -1, np.int64)
        pos[loop] = np.arange(len(loop))
        surface = Surface(X, F)
        cols = [np.ascontiguousarray(surface.F[:, k]) for k in range(3)]
        return _Full(X, F, normals, mesh.part if has_uv else None, mesh.u if has_uv else None,
                     mesh.v if has_uv else None, loop, pos, surface, cols)

    @property
    def reference_normals(self) -> np.ndarray | None:
        """What `_inverted` checks winding against: None (SPEC §1's N) for the shell."""
        return None if self.part is not None else self.normals

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(_extent(self.X)))


def _boundary_loop(F: np.ndarray, n: int) -> np.ndarray:
    """The boundary vertices of a consistently wound manifold disk, in loop order (L,).

    Around an interior vertex every neighbour follows it in one face and precedes it in another;
    around a boundary vertex one neighbour only follows and another only precedes. So the sum
    of (next - previous) over a vertex's corners is zero exactly on the interior -- one pass of
    bincount, where counting edges would sort 3F keys.
    """
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    s = np.bincount(a, weights=(b - c).astype(float), minlength=n)
    s += np.bincount(b, weights=(c - a).astype(float), minlength=n)
    s += np.bincount(c, weights=(a - b).astype(float), minlength=n)
    on = s != 0
    if not on.any():
        raise BuildError("decimate: the mesh has no boundary (SPEC §1: a disk has one loop)")
    near = _rows(F, on[a] | on[b] | on[c])
    d = np.concatenate([near[:, [0, 1]], near[:, [1, 2]], near[:, [2, 0]]])
    d = d[on[d[:, 0]] & on[d[:, 1]]]
    fwd = d[:, 0] * n + d[:, 1]
    boundary = d[~np.isin(fwd, d[:, 1] * n + d[:, 0])]  # directed edges with no twin
    succ = np.full(n, -1, np.int64)
    succ[boundary[:, 0]] = boundary[:, 1]
    if len(boundary) != int(on.sum()) or np.any(succ[boundary[:, 1]] < 0):
        raise BuildError("decimate: the boundary is not one simple loop (SPEC §1)")
    loop = np.empty(len(boundary), np.int64)
    x = int(boundary[0, 0])
    for i in range(len(loop)):
        loop[i] = x
        x = int(succ[x])
    if x != loop[0] or len(np.unique(loop)) != len(loop):
        raise BuildError("decimate: the mesh has more than one boundary loop (SPEC §1)")
    return loop


# --------------------------------------------------------------------------------------------
# Before the library: thin the crown


@dataclass
class _Prepared:
    """The mesh handed to a library: X (V0, 3) and normals (V0, 3) of its vertices, faces
    (F0, 3) in its own numbering, keep (V0,) the ids its vertices have in the mesh it was made
    from, to_prep for every vertex of that mesh the prepared vertex that stands for it (a
    part's: its own vertices), shell: the hair shell (outward is SPEC §1's N)."""

    X: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    keep: np.ndarray
    to_prep: np.ndarray
    shell: bool

    @property
    def reference_normals(self) -> np.ndarray | None:
        return None if self.shell else self.normals


@dataclass
class _Crown:
    """The crown thinned (see _thin_crown), described rather than applied: the faces of the
    full mesh it replaces, touch (F,) bool; the faces replacing them, new (k, 3) original ids;
    the ring vertices dropped, drop (V,) bool; for every original vertex the one standing in
    for it, stand_in (V,)."""

    touch: np.ndarray
    new: np.ndarray
    drop: np.ndarray
    stand_in: np.ndarray

    @property
    def removed(self) -> int:
        return int(self.drop.sum())

    @property
    def faces(self) -> int:
        return len(self.touch) - int(self.touch.sum()) + len(self.new)


def _thin_crown(full: "_Full", budget: int) -> _Crown | None:
    """Thin the rings around the pole where the grid is anisotropic.

    On the uniform grid ring i of the cap is about i times (2π/segments)/(π/2/cap_rings) as
    long around as its distance to the next ring: near the pole the triangles are needles
    fast-simplification will not touch. Each such ring keeps every 2^k-th vertex, the largest
    2^k that leaves it no coarser around than between rings (k shrinking outward, so kept sets
    nest), and consecutive rings are re-stitched in u order. Only original vertices remain, so
    the surface moves by a chord's sagitta. None (the mesh passed on as it is) where the mesh
    is not that grid, or the thinning alone would undercut `budget` faces.
    """
    X, F = full.X, full.F
    crown = _crown_rings(full)
    if crown is None:
        return None
    pole, rings, step, increasing = crown
    k = int(np.count_nonzero(step > 1))
    s = rings.shape[1]
    inner = np.zeros(len(X), bool)
    inner[pole] = True
    inner[rings[:k].ravel()] = True
    a, b, c = full.cols
    touch = inner[a] | inner[b] | inner[c]
    allowed = inner.copy()
    allowed[rings[k]] = True
    # The faces around the pole must be exactly the grid's fan and ring strips.
    if int(touch.sum()) != s + 2 * s * k or not allowed[_rows(F, touch)].all():
        return None
    kept = [rings[i, :: step[i]] for i in range(k + 1)]
    new = [np.stack([np.full(len(kept[0]), pole), kept[0], np.roll(kept[0], -1)], axis=1)]
    new += [_stitch(kept[i], kept[i + 1], full.u) for i in range(k)]
    new = np.concatenate(new)
    if not increasing:
        new = new[:, [0, 2, 1]]
    drop = np.zeros(len(X), bool)
    stand_in = np.arange(len(X))
    j = np.arange(s)
    for i in range(k):
        drop[rings[i]] = True
        drop[kept[i]] = False
        # A dropped ring vertex stands in for the kept one before it in u.
        stand_in[rings[i]] = rings[i, j - j % step[i]]
    crown = _Crown(touch, new, drop, stand_in)
    return crown if crown.faces > budget else None


def _prepare(full: "_Full", crown: _Crown | None, rest: np.ndarray | None = None,
             whole: bool = True) -> _Prepared:
    """The library's input: the full mesh's faces selected by `rest` (F,) (all if None) that
    the crown does not replace, and the crown's new faces, over the vertices they use. whole: the whole mesh (to_prep maps every original vertex, through the crown's
    stand-ins); else a part (to_prep is the identity of its own vertices)."""
    F = full.F
    if crown is None and rest is None:
        ids = np.arange(len(full.X))
        return _Prepared(full.X, full.normals, F, ids, ids, full.part is not None)
    keep_rows = np.ones(len(F), bool) if rest is None else rest.copy()
    added = np.zeros((0, 3), np.int64)
    if crown is not None:
        keep_rows &= ~crown.touch
        added = crown.new
    f = np.concatenate([_rows(F, keep_rows), added])
    used = np.zeros(len(full.X), bool)
    used[f.ravel()] = True
    keep = np.flatnonzero(used)
    index = np.cumsum(used) - 1
    if whole:
        stand_in = crown.stand_in if crown is not None else np.arange(len(full.X))
        to_prep = index[stand_in]
    else:
        to_prep = np.arange(len(keep))
    return _Prepared(full.X[keep], full.normals[keep], index[f], keep, to_prep,
                     full.part is not None)


def _crown_rings(full: "_Full"):
    """(pole, rings (K + 1, S) vertex ids sorted by u, step (K + 1,), increasing) for the K rings
    that need thinning plus the whole ring beyond, or None if the mesh is not the §1 grid."""
    part, u, v = full.part, full.u, full.v
    if part is None or u is None or v is None:
        return None
    cap = part == CAP
    pole = np.flatnonzero(cap & (v == 0))
    if len(pole) != 1:
        return None
    pole = int(pole[0])
    ring_v = np.where(cap & (v > 0), v, np.inf)
    v1 = ring_v.min()
    if not np.isfinite(v1):
        return None
    X, F = full.X, full.F
    limit = 4.0 * v1
    while True:
        # Rings near the pole, found without sorting the whole cap; widen until the thinning
        # stops inside the window (or it reaches the rim, which is never thinned).
        sel = np.flatnonzero(ring_v <= limit)
        values, ring_of, counts = np.unique(v[sel], return_inverse=True, return_counts=True)
        s = int(counts[0])
        if s < 8 or np.any(counts != s) or values[-1] >= 1.0 and len(values) < 3:
            return None
        order = np.lexsort((u[sel], ring_of))
        rings = sel[order].reshape(len(values), s)
        P = X[rings]
        around = np.linalg.norm(P - np.roll(P, -1, axis=1), axis=2).mean(axis=1)
        between = np.linalg.norm(P[1:] - P[:-1], axis=2).mean(axis=1)
        ratio = between / np.maximum(around[:-1], 1e-300)
        # The largest power of two that leaves the spacing around no wider than between rings.
        power = np.floor(np.log2(np.maximum(ratio, 1.0))).astype(np.int64)
        step = np.ones(len(values), np.int64)
        step[:-1] = np.minimum(2 ** np.minimum(power, 62), s & -s)  # divides S: kept sets nest
        step = np.minimum.accumulate(step)
        at_rim = values[-1] >= 1.0
        if at_rim:
            step[-2:] = 1  # the rim (joint and open front) and the ring inside it stay whole
        if step[-2] == 1:  # the first whole ring is inside the window
            break
        # Near the pole the ratio falls like 1/ring: aim straight for ring ratio[0] / 2.
        limit = max(2.0 * limit, v1 * (0.6 * ratio[0] + 4.0))
    k = int(np.count_nonzero(step > 1))
    if k == 0:
        return None
    # Orientation of the grid's pole fan: does (pole, a, b) run with increasing u?
    at, col = next((k, c) for k, c in enumerate(full.cols) if np.any(c == pole))
    fan = F[int(np.argmax(col == pole))]
    a, b = fan[(at + 1) % 3], fan[(at + 2) % 3]
    increasing = bool((u[b] - u[a]) % 1.0 < 0.5)
    return pole, rings[: k + 1], step[: k + 1], increasing


def _stitch(inner: np.ndarray, outer: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Triangles (n_inner + n_outer, 3) joining two closed rings sorted by u, both starting at
    u = 0, wound like the grid's (inner_j, outer_j, inner_j+1) quads: walk both rings in u,
    advancing whichever comes next."""
    ni, no = len(inner), len(outer)
    events = np.concatenate([np.append(u[inner][1:], 1.0), np.append(u[outer][1:], 1.0)])
    on_inner = np.concatenate([np.ones(ni, bool), np.zeros(no, bool)])
    order = np.lexsort((on_inner, events))
    on_inner = on_inner[order]
    i = np.cumsum(on_inner) - on_inner
    o = np.cumsum(~on_inner) - ~on_inner
    return np.where(on_inner[:, None],
                    np.stack([inner[i % ni], outer[o % no], inner[(i + 1) % ni]], axis=1),
                    np.stack([outer[o % no], outer[(o + 1) % no], inner[i % ni]], axis=1))


# --------------------------------------------------------------------------------------------
# The two methods


@dataclass
class _Decimated:
    """A decimated mesh in the making: points (n, 3) m, faces (m, 3), orig (n,) the original
    vertex each point was (its survivor; exact for boundary vertices), owner (V,) for every
    original vertex the point it merged into (pymeshlab does not say: there the nearest point),
    undone collapses."""

    points: np.ndarray
    faces: np.ndarray
    orig: np.ndarray
    owner: np.ndarray
    undone: int = 0

    @staticmethod
    def identity(prep: _Prepared) -> "_Decimated":
        """The prepared mesh itself, undecimated."""
        return _Decimated(prep.X.copy(), prep.faces.copy(), prep.keep.copy(), prep.to_prep.copy())

    def compact(self) -> "_Decimated":
        """Drop unused points (boundary vertices merged away), renumbering faces and owners."""
        used = np.zeros(len(self.points), bool)
        used[self.faces.ravel()] = True
        index = np.cumsum(used) - 1
        return _Decimated(self.points[used], index[self.faces], self.orig[used],
                          index[self.owner], self.undone)

    def prepared(self, normals: np.ndarray, shell: bool) -> "_Prepared":
        """This mesh as the input of another library pass (its own numbering); normals (V, 3)
        of the vertices `owner` maps."""
        n = len(self.points)
        normals = scatter_sum(self.owner, normals, n)
        normals /= np.maximum(np.linalg.norm(normals, axis=1), 1e-300)[:, None]
        ids = np.arange(n)
        return _Prepared(self.points, normals, self.faces, ids, ids, shell)

    def then(self, later: "_Decimated") -> "_Decimated":
        """`later`, a decimation of this mesh, in terms of the original vertices."""
        return _Decimated(later.points, later.faces, self.orig[later.orig],
                          later.owner[self.owner], self.undone + later.undone)

    def _members(self, X: np.ndarray):
        """The original vertices grouped by the point they merged into: (order (V,), their
        positions in that order (V, 3), start (n + 1,) of each point's run). Candidate runs are
        then contiguous: a random gather from a million vertices is the slow part."""
        n = len(self.points)
        order = np.argsort(self.owner.astype(np.uint16 if n < 65536 else np.int64), kind="stable")
        start = np.concatenate([[0], np.cumsum(np.bincount(self.owner, minlength=n))])
        return order, X[order], start

    def nearest_original(self, X: np.ndarray) -> np.ndarray:
        """(n,) for each point the nearest original vertex (of X) among those merged into it."""
        order, grouped, start = self._members(X)
        n = len(self.points)
        diff = grouped - np.repeat(self.points, np.diff(start), axis=0)
        d = np.einsum("ij,ij->i", diff, diff)
        best = np.minimum.reduceat(d, start[:-1])  # every point has a member: itself
        hit = np.flatnonzero(d == np.repeat(best, np.diff(start)))
        guess = np.empty(n, np.int64)
        guess[np.searchsorted(start, hit, side="right") - 1] = order[hit]
        return guess

    def nearest_member(self, X: np.ndarray, pts: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(q,) for each of pts (q, 3) the nearest original vertex (of X) among those merged
        into any of its decimated points (q, k)."""
        order, grouped, start = self._members(X)
        count = (start[points + 1] - start[points]).ravel()
        q = np.repeat(np.repeat(np.arange(len(pts)), points.shape[1]), count)
        at = np.arange(int(count.sum())) + np.repeat(start[points].ravel() - np.cumsum(count)
                                                      + count, count)
        diff = grouped[at] - pts[q]
        d = np.einsum("ij,ij->i", diff, diff)
        best = np.full(len(pts), np.inf)
        np.minimum.at(best, q, d)
        guess = np.empty(len(pts), np.int64)
        hit = d == best[q]
        guess[q[hit]] = order[at[hit]]
        return guess


def _edge_length_scale(X: np.ndarray, F: np.ndarray, target: int) -> float:
    """1 / (the edge length of `target` equilateral triangles covering the surface)."""
    area = 0.5 * _sampled_area2(X, F)
    return 1.0 / np.sqrt(4.0 * area / (np.sqrt(3.0) * target))


def _sampled_area2(X: np.ndarray, F: np.ndarray, rows: np.ndarray | None = None) -> float:
    """Twice the area (m²) of the faces F (F, 3) selected by `rows` (F,) bool (all if None),
    estimated from every k-th face, about 20,000 of them."""
    k = max(1, len(F) // 20000)
    f = F[::k] if rows is None else F[::k][rows[::k]]
    return float(np.linalg.norm(face_normals(X, f), axis=1).sum()) * len(F) / len(F[::k])


def _on_two_cores(full: "_Full", budget: int, target: int, run,
                  parallel: bool = True) -> tuple[_Decimated, "_Helper", int]:
    """`run` (a method) on two parts of the mesh at once, then on the strip where they meet.

    The libraries are single-threaded and hold global state, so the second core takes one part
    in a forked process. The shell is cut across the strands into a part with the crown,
    thinned there (for `budget`, see _thin_crown), and the rest, so that both have about as
    many faces; another mesh at the median of its faces' centroids along the longest side of
    its bounding box. Each part keeps its whole border, the
    cut too, as the libraries keep every border; its target is its share of `target` by area,
    a little more, so that a last pass over the joined mesh brings it to `target`, decimating
    the strip along the cut -- now interior, and the cheapest collapses left. The same result
    with parallel False (one part after the other): no process can be forked from a daemonic
    pool worker. Returns the decimated mesh, the helper (still open, for the deviation report;
    the caller closes it) and the number of crown vertices dropped.
    """
    X = full.X
    a, b, c = full.cols
    if full.part is not None:
        # Along the strands, root to tip (v on the cap, 1 + v on the back), the part with the
        # crown taking what its thinning will remove on top of half the faces, less its
        # handicap.
        along = np.where(full.part == CAP, full.v, 1.0 + full.v)
        key = along[a] + along[b] + along[c]
        split = (len(key) + _crown_estimate(full)) // 2 - round(_CROWN_PART_HANDICAP * len(key))
        first = key <= np.partition(key, split)[split]
    else:
        axis = int(np.argmax(_extent(X)))
        centre = X[a, axis] + X[b, axis] + X[c, axis]
        first = centre > np.median(centre)
    shares = [_sampled_area2(full.X, full.F, first), _sampled_area2(full.X, full.F, ~first)]
    targets = [max(1, round(_PART_SHARE * target * s / sum(shares))) for s in shares]
    helper = _Helper(_decimate_part, (run, full, first, budget, targets[0]), full, parallel)
    try:
        results = [None, _decimate_part(run, full, ~first, None, targets[1])]
        results[0] = helper.result()
    except BaseException:
        helper.close()
        raise

    # Join: the cut's vertices are in both parts, unmoved.
    index = np.full(len(X), -1, np.int64)
    points, orig = [], []
    count = 0
    for r, _, _ in results:
        fresh = index[r.orig] < 0
        index[r.orig[fresh]] = count + np.arange(int(fresh.sum()))
        count += int(fresh.sum())
        points.append(r.points[fresh])
        orig.append(r.orig[fresh])
    points, orig = np.concatenate(points), np.concatenate(orig)
    owner = np.full(len(X), -1, np.int64)
    for r, keep, _ in results:
        if not np.array_equal(points[index[r.orig]], r.points):
            raise BuildError("decimate: the parts disagree where they meet (a moved border)")
        owner[keep] = index[r.orig][r.owner]
    dropped, stand_in = results[0][2]
    owner[dropped] = owner[stand_in]
    faces = np.concatenate([index[r.orig][r.faces] for r, _, _ in results])
    joined = _Decimated(points, faces, orig, owner, sum(r.undone for r, _, _ in results))
    if target < len(faces):
        try:
            again = run(joined.prepared(full.normals, full.part is not None), target)
        except BaseException:
            helper.close()
            raise
        joined = joined.then(again)
    return joined, helper, len(dropped)


def _crown_estimate(full: "_Full") -> int:
    """About how many faces _thin_crown will remove, from the grid's counts alone: ring i of S
    vertices, C rings, is S / (4 C sin(π i / 2C)) times finer around than between rings on the
    undisplaced cap, and a ring thinned by `step` loses 2 S (1 - 1/step) faces."""
    cap = full.part == CAP
    ring_v = np.where(cap & (full.v > 0), full.v, np.inf)
    v1 = ring_v.min()
    if not np.isfinite(v1):
        return 0
    s = int(np.count_nonzero(ring_v == v1))
    c = max(2, round(1.0 / v1))
    i = np.arange(1, c - 1)
    ratio = s / (4.0 * c * np.sin(np.pi * i / (2 * c)))
    step = np.minimum.accumulate(np.minimum(2.0 ** np.floor(np.log2(np.maximum(ratio, 1.0))),
                                            max(1, s & -s)))
    return int(2 * s * np.sum(1.0 - 1.0 / step))


def _decimate_part(run, full: "_Full", rows: np.ndarray, crown_budget: int | None,
                   target: int):
    """`run` on the full mesh's faces selected by `rows`, first thinning the crown there if
    crown_budget is given (and the crown lies wholly in the part). Returns (the decimated part,
    with orig in full-mesh ids and owner over the part's vertices; the part's vertices, full-mesh
    ids; (crown vertices dropped, the kept ones standing in for them))."""
    crown = None if crown_budget is None else _thin_crown(full, crown_budget)
    if crown is not None and np.any(crown.touch & ~rows):
        crown = None
    part = _prepare(full, crown, rows, whole=False)
    dropped = np.zeros(0, np.int64) if crown is None else np.flatnonzero(crown.drop)
    stand_in = dropped if crown is None else crown.stand_in[dropped]
    result = run(part, target) if target < len(part.faces) else _Decimated.identity(part)
    return result, part.keep, (dropped, stand_in)


class _Helper:
    """The second core: a forked process that runs a first task given at its start, then the
    tasks sent to it, one at a time -- or, where no process should be forked, the same calls
    made here when their result is asked for. Tasks are plain functions; the later ones get
    `context` (shared by the fork, not sent) as first argument. Results are the same either
    way, so outputs do not depend on where a build ran.

    Forked only from a process with no other Python thread (a fork keeps the locks other
    threads hold but not the threads, e.g. in a threaded Dask worker) that is not daemonic (a
    pool worker may not have children), where fork exists. numba's threads, made fork-safe by
    hairgen.jit, and the libraries are imported before the fork.
    """

    def __init__(self, fn, args, context, parallel: bool = True):
        import multiprocessing
        import threading

        self.context = context
        self.pending = (fn, args)
        self.child = None
        if parallel and "fork" in multiprocessing.get_all_start_methods() \
                and not multiprocessing.current_process().daemon \
                and threading.active_count() == 1:
            ctx = multiprocessing.get_context("fork")
            self.conn, theirs = ctx.Pipe()
            self.child = ctx.Process(target=_helper_main, args=(theirs, fn, args, context),
                                     name="hairgen-decimate", daemon=True)
            self.child.start()
            theirs.close()

    def submit(self, fn, *args):
        """Start fn(context, *args) (after the task before it has been collected)."""
        if self.child is None:
            self.pending = (fn, (self.context,) + args)
        else:
            self.conn.send((fn, args))

    def result(self):
        """The last task's result; its error raised as a BuildError."""
        if self.child is None:
            fn, args = self.pending
            ok, value = _outcome(fn, args)
            if not ok:
                raise BuildError(value)
            return value
        try:
            ok, value = self.conn.recv()
        except EOFError:
            self.child.join()
            raise BuildError("decimate: the helper process died (exit code "
                             f"{self.child.exitcode})") from None
        if not ok:
            raise BuildError(value)
        return value

    def close(self):
        if self.child is None:
            return
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.conn.close()
        self.child.join(timeout=5)
        if self.child.is_alive():
            self.child.terminate()
            self.child.join()


def _outcome(fn, args) -> tuple[bool, object]:
    """(True, fn(*args)) or (False, the message of the error it raised)."""
    try:
        return True, fn(*args)
    except Exception as exc:  # noqa: BLE001 -- the caller raises it as a BuildError
        return False, (str(exc) if isinstance(exc, BuildError)
                       else f"decimate: {type(exc).__name__}: {exc}")


def _helper_main(conn, fn, args, context):
    """Body of the helper process: the first task, then tasks from the pipe until None."""
    try:
        task = (fn, args)
        while task is not None:
            conn.send(_outcome(*task))
            task = conn.recv()
            if task is not None:
                task = (task[0], (context,) + tuple(task[1]))
    except (EOFError, OSError, KeyboardInterrupt):
        pass
    finally:
        conn.close()


def _fast_simplification(prep: _Prepared, target: int) -> _Decimated:
    import fast_simplification

    scale = _edge_length_scale(prep.X, prep.faces, target)
    try:
        points, faces, collapses = fast_simplification.simplify(
            np.ascontiguousarray(prep.X * scale), prep.faces.astype(np.int32),
            target_count=target, agg=7.0, preserve_border=True, return_collapses=True)
    except (ValueError, RuntimeError) as exc:
        raise BuildError(f"decimate: fast-simplification failed: {exc}") from exc
    points = np.asarray(points, np.float64) / scale
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    collapses = np.asarray(collapses, np.int64).reshape(-1, 2)
    clusters = _Clusters(prep, collapses)
    if not clusters.explains(faces):
        raise BuildError("decimate: fast-simplification's collapse record does not match its "
                         "output (unexpected library version?)")
    # A vertex no collapse moved is where it was; undo the scaling's rounding there exactly.
    moved = np.zeros(len(prep.X), bool)
    moved[collapses[:, 0]] = True
    still = ~moved[clusters.survivors]
    points[still] = prep.X[clusters.survivors[still]]
    output_of = clusters.output_of()
    dec = _Decimated(points, faces, prep.keep[clusters.survivors], output_of[prep.to_prep])
    if (_fold_vertices(faces, len(points)).size
            or _inverted(points, faces, output_of, prep.reference_normals).any()):
        dec = _undo_folds(prep, clusters, dec)
    return dec


class _Clusters:
    """fast-simplification's collapse record as a forest over the prepared vertices: each
    collapse [i0, i1] makes i0 the parent of i1; an output vertex is a root with faces left."""

    def __init__(self, prep: _Prepared, collapses: np.ndarray):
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


def _fold_vertices(faces: np.ndarray, n: int) -> np.ndarray:
    """Vertices of directed edges used twice: a fold, a non-manifold edge or a winding flip."""
    d = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(d[:, 0] * n + d[:, 1])
    dup = key[1:][key[1:] == key[:-1]]
    return np.unique(np.concatenate([dup // n, dup % n]))


def _cos(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) cosine of the angle between rows of a and b."""
    return np.einsum("ij,ij->i", a, b) / np.maximum(
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)


def _outward(c: np.ndarray) -> np.ndarray:
    """(n, 3) SPEC §1's outward direction (not unit) at points c (n, 3) near the shell."""
    return np.where((c[:, 2] > 0)[:, None], c, c * np.array([1.0, 1.0, 0.0]))


def _inverted(points: np.ndarray, faces: np.ndarray, owner: np.ndarray,
              normals: np.ndarray | None) -> np.ndarray:
    """(m,) faces turned inward (SPEC §3: normals face outward).

    For the shell (normals None) outward is SPEC §1's N, away from the cap's centre above the
    joint plane z = 0 and from the back's axis below it -- the full mesh is a height field over
    it, though strong displacement stands some of its faces nearly on edge; a face is inward
    past _INWARD_COS. (The full surface's own normals are no reference where the lock grooves
    pleat it finer than the decimated mesh resolves, as near the crown.) For any other mesh:
    against the summed full-resolution normals of the vertices merged into the face's corners.
    """
    fn = face_normals(points, faces)
    if normals is None:
        return _cos(fn, _outward(points[faces].mean(axis=1))) < _INWARD_COS
    ref = scatter_sum(owner, normals, len(points))
    return np.einsum("ij,ij->i", fn, ref[faces].sum(axis=1)) <= 0


def _undo_folds(prep: _Prepared, clusters: _Clusters, dec: _Decimated,
                rounds: int = 64) -> _Decimated:
    """Split the clusters around each fold or turned-over face until none is left (SPEC §3),
    the split clusters placed at the minimum of their summed face-plane quadrics -- where the
    library placed that cluster when it made it."""
    placed = np.zeros((len(prep.X), 3))  # position of each cluster, by root
    placed[clusters.survivors] = dec.points
    faces = dec.faces

    def defects():
        points = placed[clusters.survivors]
        flipped = faces[_inverted(points, faces, clusters.output_of(),
                                  prep.reference_normals)].ravel()
        return np.union1d(_fold_vertices(faces, len(points)), flipped)

    bad = defects()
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
        raise BuildError("decimate: fast-simplification folded or turned over faces and "
                         f"undoing {undone} of its collapses did not mend them")
    return _Decimated(placed[clusters.survivors], faces, prep.keep[clusters.survivors],
                      clusters.output_of()[prep.to_prep], undone)


def _quadric_optimum(prep: _Prepared, clusters: _Clusters, roots: np.ndarray) -> np.ndarray:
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


def _pymeshlab(prep: _Prepared, target: int) -> _Decimated:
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
        raise BuildError(f"decimate: pymeshlab failed: {exc}") from exc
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
    if _fold_vertices(faces, len(points)).size or _inverted(points, faces, owner,
                                                             reference).any():
        raise BuildError("decimate: pymeshlab left folded or inverted faces")
    return _Decimated(points, faces, prep.keep[survivor], owner)


def _require_boundary_kept(dec: _Decimated, X: np.ndarray, loop: np.ndarray, method: str):
    """Both methods are run so as never to move or drop a boundary vertex; check that they did
    not: dec's boundary loop is `loop` (vertex ids of the input, X (V, 3)) in the same order,
    at the same places."""
    mine = _boundary_loop(dec.faces, len(dec.points))
    was = dec.orig[mine]
    at = np.flatnonzero(loop == was[0])
    if (len(mine) != len(loop) or len(at) != 1
            or not np.array_equal(np.roll(loop, -int(at[0])), was)
            or not np.array_equal(dec.points[mine], X[was])):
        raise BuildError(f"decimate: {method} moved the boundary (SPEC §4: it keeps its place)")


# --------------------------------------------------------------------------------------------
# After the library: thin the boundary loop


def _coarsen_boundary(dec: _Decimated, full: _Full, budget: int,
                      rng: np.random.Generator) -> int:
    """Remove up to `budget` boundary vertices by half-edge collapses onto a boundary neighbour,
    in place (dec.faces rows rewritten, merged points left unused). Returns how many.

    Each collapse removes the boundary triangle on the collapsed edge, so one face. Shortest new
    boundary edge first; refused at corners (the original polyline turning by over 50°), where
    the new edge would cut the original polyline by more than _CHORD_TOLERANCE of its length,
    where the two vertices share a neighbour besides the triangle's apex (link condition), or
    where a re-attached triangle would turn over or become a sliver. Rounds of independent
    collapses: no removed vertex is in the closed neighbourhood of another collapse's two
    vertices, so the checks made before a round hold after it.
    """
    if budget <= 0:
        return 0
    P, G = dec.points, dec.faces
    n = len(P)
    loop = _boundary_loop(G, n)
    on = np.zeros(n, bool)
    on[loop] = True
    nxt = np.full(n, -1, np.int64)
    prv = np.full(n, -1, np.int64)
    nxt[loop] = np.roll(loop, -1)
    prv[loop] = np.roll(loop, 1)
    t = full.loop_pos[dec.orig]  # place along the original loop of each boundary point
    L = len(full.loop)
    O = full.X[full.loop]
    e_in, e_out = O - np.roll(O, 1, axis=0), np.roll(O, -1, axis=0) - O
    corner = np.einsum("ij,ij->i", e_in, e_out) < _CORNER_COS * np.maximum(
        np.linalg.norm(e_in, axis=1) * np.linalg.norm(e_out, axis=1), 1e-300)
    sub = np.flatnonzero(on[G[:, 0]] | on[G[:, 1]] | on[G[:, 2]])  # all faces that can change
    dead = np.zeros(len(G), bool)
    removed = 0
    merged = np.arange(n)
    while removed < budget:
        live = sub[~dead[sub]]
        f = G[live]
        cand = loop[on[loop]]
        p, q = prv[cand], nxt[cand]
        ok = (p != q) & (nxt[q] != p) & ~corner[t[cand]]  # corners stay; so does a triangle
        cand, p, q = cand[ok], p[ok], q[ok]
        err = _chord_error(full, t[p], t[q], P[p], P[q], L)
        length = np.linalg.norm(P[q] - P[p], axis=1)
        ok = err <= _CHORD_TOLERANCE * length
        cand, p, q, length = cand[ok], p[ok], q[ok], length[ok]
        if not len(cand):
            break
        keep_p = _collapse_checks(P, f, cand, p, full.part is not None)
        keep_q = _collapse_checks(P, f, cand, q, full.part is not None)
        # Prefer the direction whose worst re-attached triangle is better.
        into = np.where(keep_p >= keep_q, p, q)
        ok = np.maximum(keep_p, keep_q) > -np.inf
        cand, into, length = cand[ok], into[ok], length[ok]
        if not len(cand):
            break
        order = np.lexsort((rng.random(len(cand)), length))
        key = np.empty(len(cand), np.int64)
        key[order] = np.arange(len(cand))
        win = _independent(f, n, cand, into, key)
        win = win[np.argsort(key[win])][: budget - removed]
        b, a = cand[win], into[win]
        if not len(b):
            break
        # Apply: the face on edge (a, b) goes, b's other faces take a instead.
        rows = live[np.isin(f, b).any(axis=1)]
        gb = G[rows]
        target = np.full(n, -1, np.int64)
        target[b] = a
        has_a = (gb[:, :, None] == a[None, None, :]).any(axis=1)  # (rows, winners)
        has_b = (gb[:, :, None] == b[None, None, :]).any(axis=1)
        dead[rows[(has_a & has_b).any(axis=1)]] = True
        hit = target[gb]
        G[rows] = np.where(hit >= 0, hit, gb)
        pb, nb = prv[b], nxt[b]
        nxt[pb] = nb
        prv[nb] = pb
        on[b] = False
        merged[b] = a
        removed += len(b)
    dec.faces = G[~dead]
    # An original vertex owned by a removed point now belongs to the point it merged into.
    while True:
        nxt_m = merged[merged]
        if np.array_equal(nxt_m, merged):
            break
        merged = nxt_m
    dec.owner = merged[dec.owner]
    return removed


def _chord_error(full: _Full, tp, tq, Pp, Pq, L) -> np.ndarray:
    """(c,) largest distance of the original boundary vertices from place tp to place tq (along
    the original loop) to the segment Pp-Pq."""
    span = (tq - tp) % L  # points strictly inside: tp+1 .. tq-1
    count = np.maximum(span - 1, 0)
    err = np.zeros(len(tp))
    total = int(count.sum())
    if total == 0:
        return err
    owner = np.repeat(np.arange(len(tp)), count)
    offset = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    pts = full.X[full.loop[(tp[owner] + 1 + offset) % L]]
    np.maximum.at(err, owner, _point_segment(pts, Pp[owner], Pq[owner]))
    return err


def _quality(P: np.ndarray, faces: np.ndarray, fn: np.ndarray) -> np.ndarray:
    """(m,) shape 4√3·area / Σ edge² of faces (m, 3) over points P (n, 3), 1 for equilateral,
    0 for degenerate; fn (m, 3) their face_normals (already at hand: not computed again)."""
    A, B, C = P[faces[:, 0]], P[faces[:, 1]], P[faces[:, 2]]
    n = np.linalg.norm(fn, axis=-1)
    e = (np.einsum("...i,...i->...", B - C, B - C) + np.einsum("...i,...i->...", C - A, C - A)
         + np.einsum("...i,...i->...", A - B, A - B))
    return 2.0 * np.sqrt(3.0) * n / np.maximum(e, 1e-300)


def _collapse_checks(P, f, b, a, shell: bool) -> np.ndarray:
    """For half-edge collapses b -> a (boundary edge), the worst quality of the re-attached
    triangles, or -inf where the collapse is refused (link condition, a triangle turning more
    than 40° or, on the shell, inward, a new sliver, or not exactly one triangle on the edge)."""
    c = len(b)
    score = np.full(c, np.inf)
    ci, fi = _incident_pairs(f, b)
    rows = f[fi]
    has_a = (rows == a[ci, None]).any(axis=1)
    on_edge = np.bincount(ci[has_a], minlength=c)
    score[on_edge != 1] = -np.inf
    moved = ~has_a
    ci_m, r = ci[moved], rows[moved]
    new = np.where(r == b[ci_m, None], a[ci_m, None], r)
    n_old = face_normals(P, r)
    n_new = face_normals(P, new)
    cos = _cos(n_old, n_new)
    q_old = _quality(P, r, n_old)
    q_new = _quality(P, new, n_new)
    bad = (cos < _MAX_TURN_COS) | (q_new < np.minimum(_MIN_QUALITY, q_old))
    if shell:
        bad |= _cos(n_new, _outward(P[new].mean(axis=1))) < _INWARD_COS
    score[np.unique(ci_m[bad])] = -np.inf
    np.minimum.at(score, ci_m, q_new)
    # Link condition: the neighbours b and a share are exactly the apex of their triangle.
    nb = _neighbour_keys(f, ci, fi, b)
    ai, af = _incident_pairs(f, a)
    na = _neighbour_keys(f, ai, af, a)
    common = np.intersect1d(nb, na, assume_unique=True) // (int(f.max()) + 1)
    score[np.bincount(common, minlength=c) != 1] = -np.inf
    return score


def _incident_pairs(f: np.ndarray, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(candidate index, face row) pairs for the faces of `f` that contain verts[candidate]."""
    order = np.argsort(verts, kind="stable")
    sv = verts[order]
    corner = f.ravel()
    lo = np.searchsorted(sv, corner, side="left")
    hi = np.searchsorted(sv, corner, side="right")
    count = hi - lo
    rows = np.repeat(np.arange(len(corner)) // 3, count)
    start = np.repeat(lo, count)
    offs = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    return order[start + offs], rows


def _neighbour_keys(f, ci, fi, centre) -> np.ndarray:
    """Unique keys cand * N + w for each neighbour w != centre[cand] through faces (ci, fi)."""
    big = int(f.max()) + 1
    w = f[fi]
    keys = ci[:, None] * big + w
    keys = keys[w != centre[ci, None]]
    return np.unique(keys)


def _independent(f: np.ndarray, n: int, b: np.ndarray, a: np.ndarray,
                 key: np.ndarray) -> np.ndarray:
    """Indices of collapses b -> a (priority `key`, lower first) no two of which interfere: no
    removed vertex lies in the closed neighbourhood of another collapse's a or b. Luby-style:
    take the local winners, drop what they block, repeat."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])

    def spread(m):  # min over the closed neighbourhood
        out = m.copy()
        np.minimum.at(out, e[:, 0], m[e[:, 1]])
        return out

    def dilate(mask):
        out = mask.copy()
        out[e[mask[e[:, 1]], 0]] = True
        return out

    big = np.iinfo(np.int64).max
    chosen = []
    alive = np.ones(len(b), bool)
    for _ in range(4):
        idx = np.flatnonzero(alive)
        if not len(idx):
            break
        rem = np.full(n, big, np.int64)
        keep = np.full(n, big, np.int64)
        np.minimum.at(rem, b[idx], key[idx])
        np.minimum.at(keep, a[idx], key[idx])
        m_rem, m_any = spread(rem), spread(np.minimum(rem, keep))
        k = key[idx]
        win = idx[(k <= m_rem[a[idx]]) & (k <= m_rem[b[idx]]) & (k <= m_any[b[idx]])]
        chosen.append(win)
        alive[win] = False
        touched = np.zeros(n, bool)
        touched[a[win]] = True
        touched[b[win]] = True
        gone = np.zeros(n, bool)
        gone[b[win]] = True
        blocked_here, blocked_by = dilate(touched), dilate(gone)
        alive &= ~blocked_here[b] & ~blocked_by[a] & ~blocked_by[b]
    return np.concatenate(chosen) if chosen else np.zeros(0, np.int64)


def _boundary_report(full: _Full, dec: _Decimated) -> dict:
    """boundary_drift_m: farthest decimated boundary vertex from the original boundary polyline;
    boundary_chord_m: farthest original boundary vertex from the decimated boundary polyline.

    Each is measured against the stretch of the other polyline the vertex belongs to (the two
    original segments at the original vertex a decimated one was, the decimated edge spanning
    an original vertex), so it is an upper bound of the distance to the whole polyline.
    """
    loop = _boundary_loop(dec.faces, len(dec.points))
    L = len(full.loop)
    t = full.loop_pos[dec.orig[loop]]
    Q = dec.points[loop]
    O = full.X[full.loop]
    drift = np.minimum(_point_segment(Q, O[(t - 1) % L], O[t]),
                       _point_segment(Q, O[t], O[(t + 1) % L]))
    order = np.argsort(t)
    ts, Qs = t[order], Q[order]
    k = np.searchsorted(ts, np.arange(L), side="right") - 1  # kept place at or before each
    chord = _point_segment(O, Qs[k % len(ts)], Qs[(k + 1) % len(ts)])
    return {"boundary_vertices": len(loop), "boundary_drift_m": float(drift.max()),
            "boundary_chord_m": float(chord.max())}


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distance from points p to segments a-b, all (n, 3)."""
    ab = b - a
    s = np.clip(np.einsum("ij,ij->i", p - a, ab)
                / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def _kdtree_nearest(X: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Nearest vertex of X to each query (for methods that do not say which vertices merged)."""
    from scipy.spatial import cKDTree

    return cKDTree(X).query(Q)[1].astype(np.int64)


def _transfer(full: _Full, proj: Projection):
    """part (n,) int8, u (n,), v (n,) at each closest point (None where the mesh has none).

    Conventions of mesh.py: joint vertices are CAP with v = 1, the pole's u is 0. u is
    interpolated unwrapped across the cap's u = 0/1 meridian, and a triangle at the pole takes
    u from its other corners (the pole has none)."""
    if full.part is None:
        return None, None, None
    tri = full.F[proj.face]
    w = proj.bary
    cp = full.part[tri]
    cu, cv = full.u[tri].copy(), full.v[tri].copy()
    back = (cp == BACK).any(axis=1)
    pole = (cp == CAP) & (cv == 0) & ~back[:, None]
    # On a back triangle the joint corners (CAP, v = 1) are the back's v = 0.
    cv[back[:, None] & (cp == CAP)] = 0.0
    spread = np.where(pole, -np.inf, cu).max(axis=1) - np.where(pole, np.inf, cu).min(axis=1)
    wrap = ~back & (spread > 0.5)
    cu[wrap[:, None] & (cu < 0.5)] += 1.0
    wu = np.where(pole, 0.0, w)
    total = wu.sum(axis=1)
    u = np.where(total > 0, (wu * cu).sum(axis=1) / np.where(total > 0, total, 1.0), 0.0)
    v = np.clip((w * cv).sum(axis=1), 0.0, 1.0)
    part = np.where(back, BACK, CAP).astype(np.int8)
    joint = back & (v <= 0.0)
    part[joint] = CAP
    v[joint] = 1.0
    cap = part == CAP
    u[cap] = np.mod(u[cap], 1.0)
    u[~cap] = np.clip(u[~cap], 0.0, 0.5)
    u[cap & (v <= 0.0)] = 0.0
    return part, u, v


# --------------------------------------------------------------------------------------------
# The deviation report


def _zero_deviation(full: _Full) -> dict:
    """The deviation report of a mesh left as it was."""
    zero = np.zeros(1)
    return _deviation(full, Projection(np.zeros(1, np.int64), np.zeros((1, 3)), zero),
                      {"d_dec": zero, "area_d": np.ones(1), "d_full": zero,
                       "area_f": np.ones(1)}) | {"deviation_samples": 0}


def _sample_faces(X, F, count, rng):
    """`count` uniform points on uniformly drawn faces: (faces (c,), bary (c, 3), points (c, 3),
    area (c,) of each drawn face, for area-weighting)."""
    f = rng.integers(0, len(F), count)
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    bary = np.stack([1.0 - s, s * (1.0 - r2), s * r2], axis=1)
    tri = X[F[f]]
    area = 0.5 * np.linalg.norm(face_normals(X, F[f]), axis=1)
    return f, bary, np.einsum("ij,ijk->ik", bary, tri), area


def _sampled_deviation(full: _Full, P: np.ndarray, G: np.ndarray, owner: np.ndarray,
                       seed: int) -> dict:
    """Distances sampled between the decimated mesh (P (n, 3), G (m, 3), owner (V,)) and the
    full surface: decimated -> full at points on decimated faces, full -> decimated at points
    on full faces, with the drawn faces' areas. Faces are drawn uniformly (weighting by area
    afterwards gives the RMS over the surface)."""
    rng = np.random.default_rng(seed)
    dec = _Decimated(P, G, np.zeros(len(P), np.int64), owner)
    n = _DEVIATION_SAMPLES
    # decimated -> full, started from the nearest original vertex merged into the face's corners
    # (the corners' own closest points can be many needle-thin crown triangles away).
    f, bary, pts, area_d = _sample_faces(P, G, n, rng)
    d_dec = closest(full.surface, pts, dec.nearest_member(full.X, pts, G[f])).dist
    # full -> decimated, started from the decimated vertex the original one merged into.
    f, bary, pts, area_f = _sample_faces(full.X, full.F, n, rng)
    start = owner[full.F[f, np.argmax(bary, axis=1)]]
    d_full = closest(Surface(P, G), pts, start, rounds=16).dist
    return {"d_dec": d_dec, "area_d": area_d, "d_full": d_full, "area_f": area_f}


def _deviation(full: _Full, proj: Projection, sampled: dict) -> dict:
    """The report of SPEC §4: max and RMS of the sampled distances in both directions (plus
    every decimated vertex's distance, proj) in metres and as a fraction of the full mesh's
    bounding-box diagonal."""
    d_dec, area_d, d_full, area_f = (sampled[k] for k in ("d_dec", "area_d", "d_full", "area_f"))
    diag = full.diagonal

    def rms(d, w):
        return float(np.sqrt(np.sum(w * d * d) / np.sum(w)))

    dmax = float(max(d_dec.max(), d_full.max(), proj.dist.max()))
    drms = float(np.sqrt(0.5 * (rms(d_dec, area_d) ** 2 + rms(d_full, area_f) ** 2)))
    return {
        "deviation_max_m": dmax,
        "deviation_rms_m": drms,
        "deviation_max_fraction": dmax / diag,
        "deviation_rms_fraction": drms / diag,
        "bbox_diagonal_m": diag,
        "deviation_samples": int(len(d_dec) + len(d_full) + len(proj.dist)),
        "deviation_decimated_to_full_max_m": float(max(d_dec.max(), proj.dist.max())),
        "deviation_decimated_to_full_rms_m": rms(d_dec, area_d),
        "deviation_full_to_decimated_max_m": float(d_full.max()),
        "deviation_full_to_decimated_rms_m": rms(d_full, area_f),
    }
