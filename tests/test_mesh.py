"""hairgen.mesh: the Mesh value type and the compiled topology / normal kernels."""

import numpy as np
import pytest

from hairgen.mesh import Mesh, faces_round, is_disk, to_export_frame, topology, vertex_normals


def _grid(n=4, m=3):
    """A flat n×m-quad sheet in z = 0, counter-clockwise seen from +z: a disk."""
    x, y = np.meshgrid(np.arange(n + 1), np.arange(m + 1), indexing="ij")
    verts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1).astype(float)
    idx = np.arange((n + 1) * (m + 1)).reshape(n + 1, m + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                            np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces


def test_a_sheet_is_a_disk():
    v, f = _grid()
    stats = topology(Mesh(v, f))
    assert is_disk(stats)
    assert (stats["vertices"], stats["faces"], stats["edges"]) == (20, 24, 43)
    assert stats["euler"] == 20 - 43 + 24 == 1


def test_two_sheets_are_two_components():
    v, f = _grid()
    stats = topology(Mesh(np.concatenate([v, v + [10, 0, 0]]), np.concatenate([f, f + len(v)])))
    assert (stats["components"], stats["boundary_loops"], stats["euler"]) == (2, 2, 2)


def test_a_hole_is_a_second_boundary_loop():
    v, f = _grid(3, 3)
    middle = [4, 13]  # the two triangles of the middle quad
    stats = topology(Mesh(v, np.delete(f, middle, axis=0)))
    assert stats["boundary_loops"] == 2 and stats["euler"] == 0


def test_flipped_face_breaks_the_winding():
    v, f = _grid()
    f = f.copy()
    f[3] = f[3, ::-1]
    stats = topology(Mesh(v, f))
    assert not stats["consistent_winding"] and not is_disk(stats)


def test_non_manifold_edge():
    v, f = _grid(1, 1)
    v = np.concatenate([v, [[0.5, 0.5, 1.0]]])
    f = np.concatenate([f, [[0, 3, 4]]])  # a third face on the diagonal edge 0-3
    stats = topology(Mesh(v, f))
    assert not stats["manifold"]


def test_duplicates_degenerates_unused_and_non_finite():
    v, f = _grid()
    stats = topology(Mesh(np.concatenate([v, v[:1], [[np.nan, 0, 0]]]), f))
    assert stats["duplicate_vertices"] == 1 and stats["unused_vertices"] == 2
    assert not stats["finite"]
    v2 = v.copy()
    v2[6] = (v2[5] + v2[7]) / 2  # three collinear points: zero area
    stats = topology(Mesh(v2, np.concatenate([f, [[5, 6, 7]]])))
    assert stats["degenerate_faces"] >= 1


def test_duplicate_vertices_count_every_repeat_whatever_the_order():
    """k vertices at one point count k - 1, however the points sharing an x (or -0.0 and 0.0)
    are shuffled among each other: the count equals the rows' distinct count's shortfall."""
    rng = np.random.default_rng(3)
    x = rng.choice([-0.0, 0.0, 1.0, 2.0], 4000)  # long runs of equal x
    points = np.stack([x, rng.integers(0, 9, 4000) * 0.5, rng.integers(0, 3, 4000) * 1.0], 1)
    points = np.concatenate([points, rng.random((500, 3))])[rng.permutation(4500)]
    faces = np.array([[0, 1, 2]])
    distinct = len(np.unique(points + 0.0, axis=0))  # + 0.0: -0.0 and 0.0 the same point
    assert topology(Mesh(points, faces))["duplicate_vertices"] == len(points) - distinct
    assert 4000 - 4 * 9 * 3 <= len(points) - distinct < 4000


def test_vertex_normals_are_area_weighted_unit():
    v, f = _grid()
    np.testing.assert_allclose(vertex_normals(v, f), np.tile([0, 0, 1.0], (len(v), 1)))
    # a tent: two faces of different area meeting at an edge
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -2, 2.0]])
    f = np.array([[0, 1, 2], [1, 0, 3]])
    n = vertex_normals(v, f)
    a = np.cross(v[1] - v[0], v[2] - v[0])
    b = np.cross(v[0] - v[1], v[3] - v[1])
    np.testing.assert_allclose(n[0], (a + b) / np.linalg.norm(a + b))
    np.testing.assert_allclose(n[2], a / np.linalg.norm(a))


def test_mesh_is_read_only_and_checks_shapes():
    v, f = _grid()
    m = Mesh(v, f)
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 1.0
    with pytest.raises(ValueError, match="normals"):
        Mesh(v, f, normals=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="uv"):
        Mesh(v, f, uv=np.zeros((3, 2)))


def test_export_frame_is_a_rotation():
    v, f = _grid()
    m = to_export_frame(Mesh(v + [0, 0, 0], f, normals=vertex_normals(v, f)))
    np.testing.assert_allclose(m.vertices, np.stack([v[:, 0], v[:, 2], -v[:, 1]], 1))
    np.testing.assert_allclose(m.normals, np.tile([0, 1.0, 0], (len(v), 1)))  # z up -> Y up
    # winding kept: face normals of the rotated mesh are the rotated normals
    a, b, c = (m.vertices[m.faces[:, k]] for k in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 1] > 0)


def _reference(v, f):
    """Edges, components and boundary loops the slow, obvious way (numpy + scipy)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)

    def labels(pairs):
        g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(v),) * 2)
        return connected_components(g, directed=False)[1]

    used = np.unique(f)
    boundary = edges[counts == 1]
    return (len(edges), len(np.unique(labels(edges)[used])),
            len(np.unique(labels(boundary)[np.unique(boundary)])) if len(boundary) else 0)


@pytest.mark.parametrize("seed", range(6))
def test_topology_matches_a_reference_on_punched_meshes(seed):
    from tests.helpers.meshes import WAVY, small_config, welded

    mesh, *_ = welded(small_config(displacement=WAVY))
    rng = np.random.default_rng(seed)
    keep = rng.random(len(mesh.faces)) > 0.1 * seed  # punch holes, split pieces off
    f = mesh.faces[keep]
    stats = topology(Mesh(mesh.vertices, f))
    edges, components, loops = _reference(mesh.vertices, f)
    assert (stats["edges"], stats["components"], stats["boundary_loops"]) == \
        (edges, components, loops)


def test_faces_round_lists_each_vertexs_faces_in_order():
    rng = np.random.default_rng(3)
    faces = rng.integers(0, 40, size=(200, 3))
    faces[7] = (5, 5, 9)  # a degenerate face is listed once per corner
    start, face = faces_round(faces, 45)  # vertices 40..44 have no face
    assert start[0] == 0 and start[-1] == face.size == 600
    for v in range(45):
        expected = [f for f in range(len(faces)) for c in faces[f] if c == v]
        assert face[start[v]:start[v + 1]].tolist() == expected
