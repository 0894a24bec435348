"""A head's search structures (SPEC §11), built once for a build and shared by the conform and
the guarantees' measure: libigl's AABB tree (closest points) and its fast winding number's
hierarchy (inside: the generalized winding number >= 0.5, defined for a head open at the neck
or in several pieces).

A `HeadDistance` pickles as its head's arrays alone (a batch's worker gets the Character that
holds it): the structures are built where they are first asked for, in the process that asks.
"""

from __future__ import annotations

import numpy as np

# The cosine between the way to a point and its closest face's normal from which that face's
# side is taken as the point's
CLEAR_SIDE = 0.3
# A closest point nearer a face's edge than this share of its barycentric range is on the edge
EDGE = 1e-6


class HeadDistance:
    """Signed distances (m, negative inside) from points to a head (vertices (V, 3), faces
    (F, 3), metres), and its winding numbers. Where the closest point lies inside its face,
    a point is on that face's side (the way to it is along the face's normal); where it lies on
    an edge or a corner (an open neck's rim among them) the fast winding number decides."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.ascontiguousarray(vertices, np.float64)
        self.faces = np.ascontiguousarray(faces, np.int64)
        self._tree = self._winding = self._edges = None

    def __getstate__(self):
        return {"vertices": self.vertices, "faces": self.faces}

    def __setstate__(self, state):
        self.__init__(state["vertices"], state["faces"])

    @property
    def tree(self):
        """libigl's AABB tree of the head."""
        if self._tree is None:
            import igl

            self._tree = igl.AABB()
            self._tree.init(self.vertices, self.faces)
        return self._tree

    def normals(self, face: np.ndarray) -> np.ndarray:
        """(n, 3) the unit normals of the faces `face` (n,) (nan for a degenerate face)."""
        t = self.vertices[self.faces[face]]
        normals = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        with np.errstate(invalid="ignore", divide="ignore"):
            return normals / np.linalg.norm(normals, axis=1, keepdims=True)

    @property
    def edges(self) -> np.ndarray:
        """(E, 2) int64 the head's unique undirected edges, smaller vertex first, sorted."""
        if self._edges is None:
            self._edges = unique_edges(self.faces)
        return self._edges

    def winding_number(self, points: np.ndarray) -> np.ndarray:
        """(n,) the fast generalized winding numbers of the head at points (n, 3) (libigl's
        `fast_winding_number`, its hierarchy built once)."""
        if not len(points):
            return np.zeros(0)
        if self._winding is None:
            import igl

            self._winding = igl.FastWindingNumberBVH()
            self._winding.init(self.vertices, self.faces)
        return self._winding.winding_number(np.ascontiguousarray(points, np.float64))

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: the winding number at points (n, 3) is >= 0.5."""
        return self.winding_number(points) >= 0.5

    def unsigned(self, points: np.ndarray):
        """(distances (n,), closest faces (n,), closest points (n, 3)) of points (n, 3)."""
        sq, face, closest = self.tree.squared_distance(self.vertices, self.faces,
                                                       np.ascontiguousarray(points, np.float64))
        return np.sqrt(sq), face, closest

    def signed(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the signed distances (n,), the closest points (n, 3)) of points (n, 3), the side by
        the winding number."""
        d, _, closest = self.unsigned(points)
        return np.where(self.inside(points), -d, d), closest

    def lifted(self, points: np.ndarray, before: np.ndarray, push: np.ndarray) -> np.ndarray:
        """The signed distances of points (n, 3) pushed by push (n,) from points whose signed
        distances were before (n,). A push that crossed the head's surface at X has
        |before| + after <= |P − X| + |X − P'| = push: where the two add up to more, the side is
        the one before; elsewhere the closest face's where its closest point lies inside it,
        else the winding number's. A point not pushed keeps its distance."""
        after = before.copy()
        moved = np.flatnonzero(push != 0.0)
        d, face, closest = self.unsigned(points[moved])
        inside = before[moved] < 0.0
        crossed = np.flatnonzero(np.abs(before[moved]) + d <= push[moved])
        p, c, f = points[moved[crossed]], closest[crossed], face[crossed]
        with np.errstate(invalid="ignore", divide="ignore"):
            side = np.einsum("ij,ij->i", p - c, self.normals(f)) / d[crossed]
        # nan (on the head, a degenerate face) is asked too
        ask = ~((np.abs(side) >= CLEAR_SIDE) & self.within_face(f, c))
        flags = side < 0.0
        flags[ask] = self.inside(p[ask])
        inside[crossed] = flags
        after[moved] = np.where(inside, -d, d)
        return after

    def within_face(self, face: np.ndarray, closest: np.ndarray) -> np.ndarray:
        """Whether each closest point (n, 3) lies inside its face (n,), off its edges."""
        t = self.vertices[self.faces[face]]
        e0, e1, q = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0], closest - t[:, 0]
        d00, d01, d11 = (np.einsum("ij,ij->i", a, b) for a, b in ((e0, e0), (e0, e1), (e1, e1)))
        d20, d21 = np.einsum("ij,ij->i", q, e0), np.einsum("ij,ij->i", q, e1)
        with np.errstate(invalid="ignore", divide="ignore"):
            den = d00 * d11 - d01 * d01
            b1 = (d11 * d20 - d01 * d21) / den
            b2 = (d00 * d21 - d01 * d20) / den
        return (b1 > EDGE) & (b2 > EDGE) & (1.0 - b1 - b2 > EDGE)


def unique_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) int64 unique undirected edges of `faces` (F, 3), smaller vertex first, sorted."""
    pairs = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]),
                    axis=1).astype(np.int64)
    if len(pairs) == 0:
        return pairs.reshape(0, 2)
    base = int(pairs.max()) + 1
    # a sort and a comparison with the neighbour, not np.unique, which hashes integers first:
    # slow on the millions of edges of a large head
    keys = np.sort(pairs[:, 0] * base + pairs[:, 1])
    keys = keys[np.concatenate(([True], keys[1:] != keys[:-1]))]
    return np.stack([keys // base, keys % base], axis=1)
