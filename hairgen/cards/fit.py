"""The welded shell the cards are fitted in (SPEC §13: every card point stays in the hair, §12's
test), and the frames of a card's rows.

    Shell      signed distances and closest points on the welded full-resolution shell, each
               search started at a member strand's grid vertex (near an open edge, or for an
               edge turned up off the shell, at the nearest vertex)
    frames     across = T × N (T the centre line's tangent by its rows, N the shell's normal),
               the card's normal across × T
    chorded    rows fitted to the chord under their edges: as wide as it, at its depth, turned
               toward it (a wide flat card on the curved hair keeps both edges just under the
               shell)
    fit_rows   rows lowered along their normals until no vertex pokes out of the shell by
               more than the tolerance, narrowed where lowering is not enough; on a fitted
               head, narrowed where a vertex is inside it
    turned     a card turned about its centre line (`per_clump: 3`, `crossed`), narrowed until
               its edges are in the hair
"""

from __future__ import annotations

import numpy as np

from hairgen.jit import threads
from hairgen.mesh import BACK
from hairgen.shell import constants_of
from hairgen.strands.checks import OUTSIDE, grid_vertex

# Searches within this many grid intervals of an open edge start at the nearest vertex there,
# among every EDGE_STRIDE-th of them (the search walks the rest of the way)
EDGE_RINGS, EDGE_STRIDE = 48, 4
# Rounds of the in-the-hair fit; a row is lowered at most LOWEST of the thickness, then
# narrowed by NARROW a round
FITS, LOWEST, NARROW = 16, 0.5, 0.9
# A row is turned toward the chord under its edges by at most this, radians: the card still
# faces out along the shell's normal
TILT = 0.15
# A row lifted out of a fitted head clears it by this much, metres
HEAD_CLEARANCE = 0.001


def unit(a: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return a / np.where(n > 0, n, 1.0)


def along_tangents(centre: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(R, 3) unit tangents of polylines (rows centre (R, 3), card c's from start[c]):
    central differences, one-sided at the ends."""
    r = len(centre)
    nxt = np.minimum(np.arange(r) + 1, r - 1)
    prv = np.maximum(np.arange(r) - 1, 0)
    last = np.repeat(start[1:] - 1, np.diff(start))
    first = np.repeat(start[:-1], np.diff(start))
    nxt = np.minimum(nxt, last)
    prv = np.maximum(prv, first)
    return unit(centre[nxt] - centre[prv])


def near_open_edge(mesh, sampling, n: float = EDGE_RINGS) -> np.ndarray:
    """(V,) bool: the welded grid's vertices within n intervals of an open edge: the
    cap's front rim (u in [1/2, 1], v = 1, with the joint's ends), the back's sides (u = 0,
    1/2) and tips (v = 1)."""
    s, c, b = sampling.segments, sampling.cap_rings, sampling.back_rings
    back = mesh.part == BACK
    front = (~back) & (mesh.v > 1.0 - n / c) & ((mesh.u > 0.5 - n / s) | (mesh.u < n / s))
    sides = back & ((mesh.u < n / s) | (mesh.u > 0.5 - n / s) | (mesh.v > 1.0 - n / b))
    return front | sides


class Shell:
    """The welded full-resolution shell (design frame, with normals) cards are fitted in."""

    def __init__(self, mesh, grown, sampling, shape):
        from scipy.spatial import cKDTree

        from hairgen.closest import Surface

        self.mesh = mesh
        self.surface = Surface(mesh.vertices, mesh.faces)
        # near the open edges (the front rim, the back's sides and tips) two sheets may come
        # near a point: its search starts at the nearest vertex there, not at a member's
        edge = np.flatnonzero(near_open_edge(mesh, sampling))
        self.near_edge = np.zeros(len(mesh.vertices), bool)
        self.near_edge[edge] = True
        self.edge = edge[::EDGE_STRIDE]
        self.edge_tree = cKDTree(mesh.vertices[self.edge]) if len(self.edge) else None
        self.tree = None
        # the back's side edges, beyond which no hair grows (strands end under the front rim
        # and the tips, but never run past the back's sides)
        half = 0.5 / sampling.segments
        self.sides = (mesh.part == BACK) & ((mesh.u < half) | (mesh.u > 0.5 - half))
        self.start = grid_vertex(grown.part, grown.u, grown.v, sampling)  # (P,)
        self.part, self.u, self.v = grown.part, grown.u, grown.v
        self.sampling, self.points = sampling, int(grown.strands.counts[0])
        self.constants = constants_of(shape)
        # the cap's least radius of curvature, roughly: its smallest semi-axis
        self.radius = float(np.min(self.constants[1:4]))
        x, n = mesh.vertices[self.start], mesh.normals[self.start]
        # each strand point's depth under the shell at its grid vertex
        self.depth = np.einsum("pd,pd->p", x - grown.strands.points, n)

    def along(self, strand: np.ndarray, index: np.ndarray) -> np.ndarray:
        """(n,) the grid vertex at fractional point indices index (n,) of strands (n,): their
        (u, v) interpolated between the points either side (the nearer one's where they lie
        on different parts)."""
        k = self.points
        i = np.clip(np.floor(index).astype(np.int64), 0, k - 2)
        t = np.clip(index - i, 0.0, 1.0)
        a = strand * k + i
        b = a + 1
        same = self.part[a] == self.part[b]
        near = np.where(t < 0.5, a, b)
        u = np.where(same, (1 - t) * self.u[a] + t * self.u[b], self.u[near])
        v = np.where(same, (1 - t) * self.v[a] + t * self.v[b], self.v[near])
        return grid_vertex(self.part[near], u, v, self.sampling)

    def nearest(self, points: np.ndarray) -> np.ndarray:
        """(n,) the vertex nearest each of points (n, 3) (its tree made on first use)."""
        from scipy.spatial import cKDTree

        if self.tree is None:
            # split at the middle, not the median: quicker to build on the whole shell's
            # vertices, the same nearest ones
            self.tree = cKDTree(self.mesh.vertices, balanced_tree=False)
        return self.tree.query(points, workers=threads())[1]

    def starts(self, points: np.ndarray, start: np.ndarray) -> np.ndarray:
        """(n,) the vertices to search from for points (n, 3): start (n,), or near an open
        edge the nearest vertex there."""
        start = np.asarray(start, np.int64)
        there = self.near_edge[start]
        if there.any():
            start = start.copy()
            start[there] = self.edge[self.edge_tree.query(points[there], workers=threads())[1]]
        return start

    def project(self, points: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(closest points (n, 3), unit normals (n, 3)) on the shell of points (n, 3), searched
        from vertices start (n,)."""
        from hairgen.closest import closest

        found = closest(self.surface, points, self.starts(points, start), rounds=64)
        corners = self.mesh.faces[found.face]
        b = found.bary[:, :, None]
        x = np.sum(self.mesh.vertices[corners] * b, axis=1)
        return x, unit(np.sum(self.mesh.normals[corners] * b, axis=1))

    def side(self, points: np.ndarray, start: np.ndarray, resolved: bool = False,
             vertex: bool = False):
        """(n,) metres: the distance of points (n, 3) to the shell, positive on the outward
        side of the closest face (the side `strands.checks.signed_distance` takes) or past
        the back's side edges, searched from vertices start (n,): near a member strand's
        point, so that the search stays on the sheet the hair is under where two come near
        (the front rim over the back's side). resolved: start is already on that sheet (a
        vertex an earlier search returned), not moved near an open edge; vertex: also return
        (n,) the closest face's corner nearest each closest point, to start a later search of
        a nearby point from."""
        from hairgen.closest import closest

        found = closest(self.surface, points, start if resolved else self.starts(points, start),
                        rounds=64)
        corners = self.mesh.faces[found.face]
        x = self.mesh.vertices[corners]
        on = np.sum(x * found.bary[:, :, None], axis=1)
        outward = unit(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]))
        # the distance itself, signed by the side; a point whose closest point is on a side
        # edge of the back and which lies more beyond the edge than under it is out of the hair
        gap = points - on
        far = np.linalg.norm(gap, axis=1)
        edge = np.all((found.bary == 0.0) | self.sides[corners], axis=1)
        beyond = np.einsum("nd,nd->n", gap, unit(on - x.mean(axis=1))) > 0.5 * far
        signed = np.where(edge & beyond, 1.0, np.sign(np.einsum("nd,nd->n", gap, outward))) * far
        if vertex:
            return signed, corners[np.arange(len(corners)), np.argmax(found.bary, axis=1)]
        return signed


def frames(centre, normal, row_start):
    """(across, card normal) (R, 3) of rows: across = T × N, the card's normal across × T."""
    tangent = along_tangents(centre, row_start)
    across = unit(np.cross(tangent, normal))
    return across, unit(np.cross(across, tangent))


def chorded(shell, centre, normal, half, row_start, depth, start, thickness):
    """(centre, normal, half) (R, 3), (R, 3), (R,) of rows fitted to the chord between the
    points `depth` (R,) metres under the shell below their two edges: as wide as it, moved
    along their normals to its depth and turned toward it (by at most TILT, smoothed along the
    card), so that a wide flat card on the curved hair keeps both edges just under the shell
    (its silhouette reaching the shell's) instead of one out and the other sunk. Root rows, and
    rows whose chord would sag more than `thickness` (metres, the hair's) under their edges,
    are only turned. start: the edges' search vertices (left, right) (R,) each."""
    across = frames(centre, normal, row_start)[0]
    ends = []
    for e, at in zip((-1.0, 1.0), start[:2]):
        on, n = shell.project(centre + e * half[:, None] * across, at)
        ends.append(on - depth[:, None] * n)
    # (a root row stays on the scalp; a chord sagging that far would leave the hair)
    keep = half ** 2 / (2.0 * shell.radius) > thickness
    keep[row_start[:-1]] = True
    # along the normal only: moved across, the centre line would kink between rows
    drop = np.einsum("rd,rd->r", 0.5 * (ends[0] + ends[1]) - centre, normal)
    mid = centre + np.where(keep, 0.0, drop)[:, None] * normal
    tangent = along_tangents(mid, row_start)
    chord = ends[1] - ends[0]
    chord -= np.einsum("rd,rd->r", chord, tangent)[:, None] * tangent
    flat, out = frames(mid, normal, row_start)
    turn = np.clip(np.arctan2(np.einsum("rd,rd->r", chord, out),
                              np.einsum("rd,rd->r", chord, flat)), -TILT, TILT)
    # smoothed with the card's neighbouring rows, so that the turn adds little twist
    rows = np.diff(row_start)
    nxt = np.minimum(np.arange(len(turn)) + 1, np.repeat(row_start[1:] - 1, rows))
    prv = np.maximum(np.arange(len(turn)) - 1, np.repeat(row_start[:-1], rows))
    for _ in range(2):
        turn = 0.25 * turn[prv] + 0.5 * turn + 0.25 * turn[nxt]
    turned_across = np.cos(turn)[:, None] * flat + np.sin(turn)[:, None] * out
    return (mid, unit(np.cross(turned_across, tangent)),
            np.where(keep, half, 0.5 * np.linalg.norm(chord, axis=1)))


def fit_rows(shell, centre, normal_in, half, row_start, tol, head, start):
    """The rows lowered along their normals (at most LOWEST of the thickness, `tol` / OUTSIDE)
    until no vertex lies beyond the shell by more than `tol`, and narrowed where that is not
    deep enough (and, on a head, where a vertex is inside it). start: the searches' start
    vertices (left edge, right edge, centre) (R,) each."""
    centre, half = centre.copy(), half.copy()
    # a row goes down at most LOWEST of the thickness and half its distance to the next row
    # (deeper, the centre line would kink and turn the card over); a root row stays on the
    # scalp: narrowed, never lowered
    step = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    step[row_start[1:-1] - 1] = np.inf
    gap = np.minimum(np.append(step, np.inf), np.insert(step, 0, np.inf))
    room = np.minimum(LOWEST * tol / OUTSIDE, 0.5 * gap)
    room[row_start[:-1]] = 0.0
    if head is not None:
        room[:] = 0.0  # on a head a row keeps its strands' depth, which keeps off the head
    rows = np.arange(len(centre))  # the rows to measure: all, then those moved
    # each search after the first starts where the last one of its point ended
    at = [np.array(start[0], np.int64), np.array(start[2], np.int64),
          np.array(start[1], np.int64)]
    # the centre too (over a groove across the card its edges are deeper than it), which only
    # lowering helps and which only lowering moves: measured again where it was out
    centre_side = np.full(len(centre), np.inf)
    for fit in range(FITS):
        across, normal = frames(centre, normal_in, row_start)
        c, a, h = centre[rows], across[rows], half[rows, None]
        edges = []
        for e, where in zip((-1.0, 1.0), at[::2]):
            side, where[rows] = shell.side(c + e * h * a, where[rows], fit > 0, True)
            edges.append(side)
        edges = np.maximum(*edges)
        again = rows[centre_side[rows] > -tol]
        centre_side[again], at[1][again] = shell.side(centre[again], at[1][again], fit > 0,
                                                      True)
        middle = centre_side[rows]
        keep = np.maximum(edges, middle) > -tol
        out, edges, middle = rows[keep], edges[keep], middle[keep]
        want = np.maximum(edges, middle) + 2.0 * tol
        down = np.minimum(want, room[out])
        narrow = edges + 2.0 * tol > down
        centre[out] -= down[:, None] * normal[out]
        room[out] -= down
        half[out] = np.where(narrow, NARROW * half[out], half[out])
        # a row neither lowered nor narrowed measures the same again
        out = out[(down > 0.0) | narrow]
        if not len(out):
            break
        # a row moved turns its neighbours' tangents: measure them again too
        card_of = np.searchsorted(row_start, out, side="right") - 1
        rows = np.unique(np.concatenate([out, np.maximum(out - 1, row_start[card_of]),
                                         np.minimum(out + 1, row_start[card_of + 1] - 1)]))
    if head is not None:
        centre, half = narrowed(head, centre, normal, across, half)
    across, normal = frames(centre, normal_in, row_start)
    return centre, across, normal, half


def narrowed(head, centre, normal, across, half):
    """(centre, half) (R, 3), (R,) of rows on a fitted head (vertices, faces): a row whose
    centre is inside the head lifted out along its normal past the head's surface, then its
    half width halved (up to FITS times) where an edge is inside."""
    import igl

    hv, hf = (np.ascontiguousarray(a, dtype=t) for a, t in zip(head, (np.float64, np.int64)))
    centre = centre.copy()
    for _ in range(FITS):
        inside = igl.fast_winding_number(hv, hf, np.ascontiguousarray(centre)) >= 0.5
        if not inside.any():
            break
        gap = np.sqrt(igl.point_mesh_squared_distance(
            np.ascontiguousarray(centre[inside]), hv, hf)[0])
        centre[inside] += (gap + HEAD_CLEARANCE)[:, None] * normal[inside]
    for _ in range(FITS):
        edges = np.concatenate([centre - half[:, None] * across, centre + half[:, None] * across])
        inside = (igl.fast_winding_number(hv, hf, np.ascontiguousarray(edges)) >= 0.5)
        inside = inside[:len(centre)] | inside[len(centre):]
        if not inside.any():
            break
        half = np.where(inside, 0.5 * half, half)
    return centre, half


def turned(shell, centre, across, normal, half, angle, tol, head=None):
    """(across, normal, half) of the card turned by `angle` about the centre line, narrowed
    until both its edges are in the hair."""
    c, s = np.cos(angle), np.sin(angle)
    a, n = c * across + s * normal, -s * across + c * normal
    if s == 0.0:
        return a, n, half
    half = half.copy()
    rows = np.arange(len(centre))
    # an edge turned up off the shell is searched from its nearest vertex: from the flat
    # card's, the walk over the grooves can stop short, under the shell
    start = [shell.nearest(centre + e * half[:, None] * a) for e in (-1.0, 1.0)]
    for _ in range(2 * FITS):
        c, e = centre[rows], half[rows, None] * a[rows]
        side = np.maximum(shell.side(c - e, start[0][rows]), shell.side(c + e, start[1][rows]))
        rows = rows[side > -tol]
        if not len(rows):
            break
        half[rows] *= 0.5
    if head is not None:
        half = narrowed(head, centre, n, a, half)[1]
    return a, n, half
