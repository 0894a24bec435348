"""hairgen.closest: the local closest-point search finds what a brute-force search finds."""

import numpy as np

from hairgen.closest import Surface, closest
from tests.helpers.meshes import WAVY, small_config, surface_samples, welded


def test_the_closest_point_search_finds_what_brute_force_finds():
    """The compiled local search against trimesh's point-triangle closest point over every
    face: points near the wavy shell (on it, a little off it either way, and on the crown's
    thin triangles), started from a vertex of a face near each."""
    from trimesh.triangles import closest_point

    full = welded(small_config(sampling={"segments": 64, "cap_rings": 16, "back_rings": 32},
                               displacement=WAVY, seam={"blend": 0.05}))[0]
    X, F = full.vertices, full.faces
    rng = np.random.default_rng(5)
    on = surface_samples(full, 300, rng)
    normal = rng.normal(size=on.shape)
    queries = on + 0.002 * rng.uniform(-1, 1, (len(on), 1)) * normal / np.linalg.norm(
        normal, axis=1, keepdims=True)
    start = np.argmin(((X[None, :, :] - queries[:, None, :]) ** 2).sum(axis=2), axis=1)
    proj = closest(Surface(X, F), queries, start)
    tri = X[F]
    brute = np.array([np.linalg.norm(closest_point(tri, np.repeat(q[None], len(F), 0)) - q,
                                     axis=1).min() for q in queries])
    assert np.allclose(proj.dist, brute, rtol=0, atol=1e-12)
    # The face and barycentric coordinates found give that point.
    at = np.einsum("ij,ijk->ik", proj.bary, tri[proj.face])
    assert np.allclose(np.linalg.norm(at - queries, axis=1), proj.dist, rtol=0, atol=1e-12)
    assert np.all(proj.bary >= 0) and np.allclose(proj.bary.sum(axis=1), 1.0)


def test_a_query_finds_the_same_whatever_the_others():
    """The search runs its queries on every core, CHUNK to a thread, in order of their start
    vertex: each query's face, coordinates and distance are bitwise those it gets searched
    alone, over more queries than two chunks, started in no order from vertices a few rings
    away."""
    from hairgen.closest import CHUNK

    full = welded(small_config(sampling={"segments": 64, "cap_rings": 16, "back_rings": 32},
                               displacement=WAVY, seam={"blend": 0.05}))[0]
    surface = Surface(full.vertices, full.faces)
    rng = np.random.default_rng(11)
    on = surface_samples(full, 2 * CHUNK + 77, rng)
    queries = on + 0.003 * rng.normal(size=on.shape)
    start = full.faces[rng.integers(0, len(full.faces), len(queries)), 0]
    together = closest(surface, queries, start, rounds=16)
    alone = [closest(surface, queries[i:i + 1], start[i:i + 1], rounds=16)
             for i in range(len(queries))]
    assert np.array_equal(together.face, [a.face[0] for a in alone])
    assert np.array_equal(together.bary, np.concatenate([a.bary for a in alone]))
    assert np.array_equal(together.dist, [a.dist[0] for a in alone])
