"""The crown and the pole (SPEC §1): the crown's rings thinned before the library, the pole
vertex kept after it.

On the uniform (u, v) grid the rings near the pole are far finer around than between rings, and
fast-simplification refuses every collapse that leaves a triangle with an angle under ~2.6°
(|cos| > 0.999): it would leave those needles at full resolution. `thin_crown` thins them
beforehand, keeping original vertices. The pole is one vertex, where the flow UVs (SPEC §5) cut
their chart: `keep_pole` gives the decimated mesh a vertex exactly there (`crown_vertex`), to
which the transfer gives the pole's parameters (`transfer.unfold`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.closest import Surface, closest
from hairgen.decimate.meshes import Decimated, Full, rows_where
from hairgen.decimate.orientation import normals_fine, turns_fine
from hairgen.errors import BuildError
from hairgen.mesh import CAP, face_normals


@dataclass
class Crown:
    """The crown thinned (see thin_crown), described rather than applied: the faces of the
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


def thin_crown(full: Full, budget: int) -> Crown | None:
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
    if int(touch.sum()) != s + 2 * s * k or not allowed[rows_where(F, touch)].all():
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
    crown = Crown(touch, new, drop, stand_in)
    return crown if crown.faces > budget else None


def _crown_rings(full: Full):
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


def crown_estimate(full: Full) -> int:
    """About how many faces thin_crown will remove, from the grid's counts alone: ring i of S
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


def keep_pole(dec: Decimated, full: Full) -> str:
    """Give the decimated mesh a vertex exactly at the pole, in place. Returns how: "kept"
    (a vertex is there), "moved" (the vertex standing for the pole was put back on it),
    "inserted" (the face or edge the pole lies on was split at it), or "none" (the full mesh
    has no pole). Raises BuildError where it can do none of them.

    SPEC §1: the pole is one vertex; the flow UVs (SPEC §5) cut their chart at it, and a face
    around a pole the decimation moved can enclose the crown. Moving the vertex standing for
    the pole (its cluster took the pole in) is refused where a face around it would turn by
    more than 60° or inward; then the pole is inserted into the face it lies on (or, near an
    edge of it, into that edge) -- two or three faces more, each corner a point of the full
    surface.
    """
    pole = _full_pole(full)
    if pole is None:
        return "none"
    at = full.X[pole]
    P, G = dec.points, dec.faces
    k = int(dec.owner[pole])
    if np.array_equal(P[k], at):
        return "kept"
    moved = P.copy()
    moved[k] = at
    if turns_fine(P, moved, G[np.any(G == k, axis=1)]):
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
            raise BuildError("decimate: the pole lies on the mesh boundary, it cannot be put "
                             "back (SPEC §1: the pole is one vertex, inside the shell)")
        g = G[int(other[0])]
        d = int(g[~np.isin(g, (a, b))][0])
        new_faces = np.array([[a, n, tri[j]], [n, b, tri[j]], [b, n, d], [n, a, d]])
        old = np.array([f, int(other[0])])
    grown = np.concatenate([P, at[None]])
    before = np.repeat(face_normals(P, G[old]), len(new_faces) // len(old), axis=0)
    if not normals_fine(before, face_normals(grown, new_faces), grown[new_faces].mean(axis=1)):
        raise BuildError("decimate: no vertex is left at the pole and inserting one would turn "
                         "its faces (SPEC §1: the pole is one vertex)")
    keep = np.ones(len(G), bool)
    keep[old] = False
    dec.points = grown
    dec.faces = np.concatenate([G[keep], new_faces])
    dec.orig = np.append(dec.orig, pole)
    dec.owner = dec.owner.copy()
    dec.owner[pole] = n
    return "inserted"


def crown_vertex(dec: Decimated, full: Full) -> int | None:
    """The decimated vertex standing for the pole (after `keep_pole`: exactly at it), None
    where the full mesh has no pole."""
    pole = _full_pole(full)
    return None if pole is None else int(dec.owner[pole])


def _full_pole(full: Full) -> int | None:
    """The full mesh's pole (SPEC §1: its one cap vertex at v = 0), None where it has none."""
    if full.part is None:
        return None
    pole = np.flatnonzero((full.part == CAP) & (full.v == 0))
    return int(pole[0]) if len(pole) == 1 else None
