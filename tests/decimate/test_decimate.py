"""SPEC §4: decimation keeps the disk and the boundary's place, lands on the face budget,
reports an honest deviation and carries part/u/v to the decimated vertices."""

from functools import lru_cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hairgen import decimate as dec
from hairgen import surfaces, uv
from hairgen.config import Decimate, load_config
from hairgen.decimate import crown, libraries, passes, transfer, two_cores
from hairgen.decimate.boundary import require_boundary_kept
from hairgen.decimate.crown import thin_crown
from hairgen.decimate.meshes import Decimated, Full, boundary_loop, prepare
from hairgen.errors import BuildError
from hairgen.mesh import BACK, CAP, Mesh, edges_with_counts, face_normals, is_disk, topology
from hairgen.pipeline import stage_rng
from hairgen.uv import flow_extent
from tests.helpers import CONFIGS
from tests.helpers.charts import (ELLIPTIC, assert_one_clean_chart, bad_transfer, chart_plane,
                                  corners_off_the_layout, folded_in_parameters,
                                  folds_in_the_chart_plane, max_coverage, outline_vertices,
                                  ring_of, signed_areas, winding_faces)
from tests.helpers.charts import build as uv_test_mesh
from tests.helpers.meshes import WAVY, small_config, surface_samples, welded

METHODS = ["fast-simplification", "pymeshlab"]
FLAT = {"alpha": 0.0}
SHAPES = {
    # name: (sampling, displacement)
    "wavy": ({"segments": 64, "cap_rings": 16, "back_rings": 32}, WAVY),
    "crown-heavy": ({"segments": 128, "cap_rings": 12, "back_rings": 8}, WAVY),
    "coarse-around": ({"segments": 16, "cap_rings": 30, "back_rings": 30}, WAVY),
    "undisplaced": ({"segments": 64, "cap_rings": 16, "back_rings": 32}, FLAT),
}


SEAM = {"blend": 0.05}  # pinned: the meshes below do not follow changes of the defaults
SHAPE = small_config().shape  # the shape of every mesh below (R 0.1 m, H 0.3 m)


@lru_cache(maxsize=None)
def full_mesh(shape: str) -> Mesh:
    sampling, displacement = SHAPES[shape]
    return welded(small_config(sampling=sampling, displacement=displacement, seam=SEAM))[0]


@lru_cache(maxsize=None)
def decimated(shape: str, method: str, target: int | None = None, ratio: float | None = None,
              seed: int = 0):
    cfg = Decimate(method=method, target_faces=target, ratio=ratio)
    return dec.decimate(full_mesh(shape), cfg, SHAPE, np.random.default_rng(seed))


def boundary_vertices(mesh: Mesh) -> np.ndarray:
    """Independently of hairgen.decimate: the vertices of edges used by one face."""
    edges, counts = edges_with_counts(mesh.faces)
    return np.unique(edges[counts == 1])


def boundary_loop_points(mesh: Mesh) -> np.ndarray:
    """(L, 3) the boundary polyline in order, from the directed edges with no twin."""
    f = mesh.faces
    d = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    twins = set(map(tuple, d.tolist()))
    succ = {a: b for a, b in d.tolist() if (b, a) not in twins}
    start = next(iter(succ))
    loop, x = [start], succ[start]
    while x != start:
        loop.append(x)
        x = succ[x]
    assert len(loop) == len(succ), "one loop"
    return mesh.vertices[loop]


def outward(points: np.ndarray) -> np.ndarray:
    """SPEC §1's outward direction near the shell: from the centre above z = 0, the axis below."""
    return np.where(points[:, 2:] > 0, points, points * [1.0, 1.0, 0.0])


# --- topology, boundary, budget ------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape, target", [("wavy", 1500), ("wavy", 400), ("crown-heavy", 1200),
                                           ("coarse-around", 600), ("undisplaced", 800)])
def test_result_is_a_disk_on_budget_with_the_boundary_in_place(method, shape, target):
    full = full_mesh(shape)
    out, report = decimated(shape, method, target)
    stats = topology(out)
    assert is_disk(stats), stats
    assert (stats["components"], stats["boundary_loops"], stats["euler"]) == (1, 1, 1)
    assert report["faces"] == len(out.faces) == stats["faces"]
    assert report["vertices"] == len(out.vertices)
    assert abs(len(out.faces) - target) <= 0.02 * target
    # Every boundary vertex of the result is a boundary vertex of the full mesh, exactly.
    full_boundary = {tuple(p) for p in full.vertices[boundary_vertices(full)]}
    assert all(tuple(p) in full_boundary for p in out.vertices[boundary_vertices(out)])
    assert report["boundary_drift_m"] == 0.0
    assert report["boundary_vertices"] == len(boundary_vertices(out))
    assert report["boundary_vertices_full"] == len(full_boundary)
    # Corners of the loop (the tips' and the joint's ends) are kept.
    corners = (full.v == 1) & np.isin(full.u, (0.0, 0.5))
    assert corners.sum() == 4
    for corner in full.vertices[corners]:
        assert np.any(np.all(out.vertices == corner, axis=1))


@pytest.mark.parametrize("method", METHODS)
def test_the_boundary_loop_does_not_creep(method):
    """Original boundary vertices lie close to the decimated loop (it is a chord of the
    original), and the decimated loop is no shorter than a few per cent."""
    full = full_mesh("wavy")
    out, report = decimated("wavy", method, 400)
    loop_full, loop_out = boundary_loop_points(full), boundary_loop_points(out)

    def length(loop):
        return np.linalg.norm(loop - np.roll(loop, -1, axis=0), axis=1).sum()

    assert len(loop_out) < len(loop_full)  # it was thinned ...
    assert length(loop_out) > 0.97 * length(loop_full)  # ... not pulled in
    a, b = loop_out, np.roll(loop_out, -1, axis=0)
    ab = b - a
    s = np.clip(np.einsum("pij,ij->pi", loop_full[:, None] - a, ab)
                / np.einsum("ij,ij->i", ab, ab), 0, 1)
    d = np.linalg.norm(loop_full[:, None] - (a + s[..., None] * ab), axis=2).min(axis=1)
    assert d.max() == pytest.approx(report["boundary_chord_m"], rel=1e-9, abs=1e-15)
    edge = np.linalg.norm(ab, axis=1).max()
    assert d.max() <= 0.05 * edge  # the loop is cut by at most 5 % of a decimated edge


@pytest.mark.parametrize("method", METHODS)
def test_faces_face_outward(method):
    out, _ = decimated("wavy", method, 400)
    n = face_normals(out.vertices, out.faces)
    c = out.vertices[out.faces].mean(axis=1)
    cos = np.einsum("ij,ij->i", n, outward(c)) / np.linalg.norm(n, axis=1) / np.linalg.norm(
        outward(c), axis=1)
    assert np.all(cos > 0)  # SPEC §3: normals face outward (measured: cos >= 0.45 here)
    assert np.median(cos) > 0.9
    np.testing.assert_allclose(np.linalg.norm(out.normals, axis=1), 1, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", out.normals, outward(out.vertices)) > 0)


def test_ratio_is_a_fraction_of_the_welded_faces():
    full = full_mesh("wavy")
    out, report = decimated("wavy", "fast-simplification", ratio=0.1)
    assert report["target_faces"] == round(0.1 * len(full.faces))
    assert abs(len(out.faces) - report["target_faces"]) <= 0.02 * report["target_faces"]


def test_a_budget_above_the_full_mesh_returns_it_unchanged():
    full = full_mesh("wavy")
    out, report = dec.decimate(full, Decimate(target_faces=len(full.faces) + 10), SHAPE,
                               np.random.default_rng(0))
    assert np.array_equal(out.vertices, full.vertices) and np.array_equal(out.faces, full.faces)
    assert np.array_equal(out.u, full.u) and report["deviation_max_m"] == 0.0
    assert report["faces"] == len(full.faces)


def test_same_input_and_seed_give_the_same_mesh():
    a, ra = dec.decimate(full_mesh("wavy"), Decimate(target_faces=700), SHAPE,
                         np.random.default_rng(5))
    b, rb = dec.decimate(full_mesh("wavy"), Decimate(target_faces=700), SHAPE,
                         np.random.default_rng(5))
    for field in ("vertices", "faces", "normals", "part", "u", "v"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert ra == rb


@pytest.mark.parametrize("two_cores_from", [10**9, 1000])
def test_simplify_gives_the_final_geometry_and_finish_the_rest(monkeypatch, two_cores_from):
    """The pipeline renders the preview from simplify's geometry while finish runs: it is the
    decimated mesh's own vertices, faces and normals, and the two calls make what decimate
    makes (also with the helper process open between them)."""
    monkeypatch.setattr(two_cores, "FROM_FACES", two_cores_from)
    full, cfg = full_mesh("wavy"), Decimate(target_faces=700)
    rng = np.random.default_rng(5)
    geometry, simplified = dec.simplify(full, cfg, rng)
    assert (simplified.helper is not None and simplified.helper.child is not None) == (
        two_cores_from == 1000)
    out, report = dec.finish(simplified, SHAPE, rng)
    for field in ("vertices", "faces", "normals"):
        assert np.array_equal(getattr(geometry, field), getattr(out, field)), field
    assert geometry.part is None and out.part is not None
    if simplified.helper is not None:
        simplified.helper.child.join(timeout=10)  # finish closed it: it ends on its own
        assert simplified.helper.child.exitcode == 0
    same, same_report = dec.decimate(full, cfg, SHAPE, np.random.default_rng(5))
    for field in ("vertices", "faces", "normals", "part", "u", "v"):
        assert np.array_equal(getattr(out, field), getattr(same, field)), field
    assert report == same_report


# Displacement up to the shipped looks' strongest (tight-curls: alpha 0.025). At alpha 0.05
# (2.5 times the default) and budgets of about a tenth of these coarse grids, pymeshlab's result
# is refused (BuildError: folded or inverted faces) and fast-simplification ends up to 22 % over
# its budget (measured over 1,900 draws of this space); within the shipped range every draw of
# 700 landed within 2 % and none was refused.
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(segments=st.sampled_from([8, 16, 24, 48]), cap_rings=st.integers(2, 24),
       back_rings=st.integers(1, 24), fraction=st.sampled_from([0.5, 0.25, 0.1]),
       alpha=st.sampled_from([0.0, 0.02, 0.025]), method=st.sampled_from(METHODS))
def test_any_small_grid_stays_a_disk(segments, cap_rings, back_rings, fraction, alpha, method):
    cfg = small_config(sampling={"segments": segments, "cap_rings": cap_rings,
                                 "back_rings": back_rings},
                       displacement={**WAVY, "alpha": alpha}, seam=SEAM)
    full = welded(cfg)[0]
    target = max(100, round(fraction * len(full.faces)))
    out, report = dec.decimate(full, Decimate(method=method, target_faces=target), SHAPE,
                               np.random.default_rng(1))
    assert is_disk(topology(out))
    assert report["boundary_drift_m"] == 0.0
    if target >= len(full.faces):
        assert np.array_equal(out.faces, full.faces)  # within the budget already: untouched
    else:
        assert abs(len(out.faces) - target) <= max(2, 0.02 * target), (len(out.faces), target)
    assert np.all(np.isin(out.part, (CAP, BACK)))


# --- the deviation report ------------------------------------------------------------------


def independent_distances(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Brute force (every point against every triangle) with trimesh's point-triangle closest
    point, an implementation independent of hairgen.closest."""
    from trimesh.triangles import closest_point

    tri = mesh.vertices[mesh.faces]
    out = np.empty(len(points))
    for i, p in enumerate(points):
        q = closest_point(tri, np.repeat(p[None], len(tri), axis=0))
        out[i] = np.linalg.norm(q - p, axis=1).min()
    return out


@pytest.mark.parametrize("method", METHODS)
def test_deviation_agrees_with_an_independent_measurement(method):
    full = full_mesh("wavy")
    out, report = decimated("wavy", method, 400)
    rng = np.random.default_rng(2)
    there = independent_distances(surface_samples(out, 150, rng), full)
    back = independent_distances(surface_samples(full, 150, rng), out)
    both = np.concatenate([there, back])
    rms = np.sqrt(np.mean(both ** 2))
    assert report["deviation_rms_m"] == pytest.approx(rms, rel=0.35)
    assert both.max() <= report["deviation_max_m"] * 1.05
    assert report["deviation_max_m"] <= 4 * both.max()
    diag = np.linalg.norm(np.ptp(full.vertices, axis=0))
    assert report["bbox_diagonal_m"] == pytest.approx(diag, rel=1e-12)
    assert report["deviation_max_fraction"] == pytest.approx(report["deviation_max_m"] / diag)
    assert report["deviation_rms_fraction"] == pytest.approx(report["deviation_rms_m"] / diag)
    assert report["deviation_samples"] > 10_000  # thousands of samples each way


@pytest.mark.parametrize("method", METHODS)
def test_decimating_less_deviates_less(method):
    coarse, fine = decimated("wavy", method, 400)[1], decimated("wavy", method, 1500)[1]
    assert fine["deviation_rms_m"] < coarse["deviation_rms_m"]
    assert fine["deviation_max_m"] < coarse["deviation_max_m"]


def plane(n: int = 40) -> Mesh:
    """A flat n x n grid in z = 0.1, wound upward: decimation must stay in its plane."""
    x, y = np.meshgrid(np.linspace(-0.1, 0.1, n + 1), np.linspace(-0.1, 0.1, n + 1))
    vertices = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.1)], axis=1)
    i = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    faces = np.concatenate([np.stack([i, i + 1, i + n + 2], 1),
                            np.stack([i, i + n + 2, i + n + 1], 1)])
    return Mesh(vertices=vertices, faces=faces)


@pytest.mark.parametrize("method", METHODS)
def test_a_plane_decimates_with_no_deviation(method):
    full = plane()
    out, report = dec.decimate(full, Decimate(method=method, target_faces=300), SHAPE,
                               np.random.default_rng(0))
    assert is_disk(topology(out))
    assert abs(len(out.faces) - 300) <= 6
    np.testing.assert_allclose(out.vertices[:, 2], 0.1, atol=1e-15)
    assert report["deviation_max_m"] < 1e-12
    assert out.part is None and out.u is None and out.v is None
    assert np.all(face_normals(out.vertices, out.faces)[:, 2] > 0)


# --- part, u, v ------------------------------------------------------------------------------


def on_base(mesh: Mesh, radius: float = 0.1, height: float = 0.3) -> np.ndarray:
    cap = surfaces.cap(mesh.u, mesh.v, radius).P
    back = surfaces.back(mesh.u, mesh.v, radius, height).P
    return np.where((mesh.part == CAP)[:, None], cap, back)


@pytest.mark.parametrize("method", METHODS)
def test_uv_of_each_vertex_maps_back_to_it_on_the_undisplaced_shell(method):
    """With displacement off the full mesh is the base shell sampled; each decimated vertex's
    (part, u, v) put through SPEC §1's cap/back lands where the vertex is, up to the
    decimation's own distance from the surface (a wrong meridian side would be 0.2 m off)."""
    full = full_mesh("undisplaced")
    out, report = decimated("undisplaced", method, 800)
    err = np.linalg.norm(on_base(out) - out.vertices, axis=1)
    # The full mesh is itself a chordal approximation of the shell, this far inside it:
    c = full.vertices[full.faces].mean(axis=1)
    chord = np.max(0.1 - np.where((full.part[full.faces] == CAP).all(axis=1),
                                  np.linalg.norm(c, axis=1), np.linalg.norm(c[:, :2], axis=1)))
    assert err.max() <= report["deviation_max_m"] + chord
    some = np.random.default_rng(4).choice(len(out.vertices), 120, replace=False)
    to_full = independent_distances(out.vertices[some], full)
    assert np.all(err[some] <= to_full + chord + 1e-9)
    cap, back = out.part == CAP, out.part == BACK
    assert np.all((out.u[cap] >= 0) & (out.u[cap] < 1)) and np.all(out.v[cap] >= 0)
    assert np.all((out.u[back] >= 0) & (out.u[back] <= 0.5)) and np.all(out.v[back] > 0)
    assert np.all(out.v <= 1)
    # u is the azimuth, also on faces across the meridian u = 0 = 1 (interpolated unwrapped).
    x, y = out.vertices[:, 0], out.vertices[:, 1]
    away = np.hypot(x, y) > 0.02
    du = np.abs(out.u - np.mod(np.arctan2(y, x) / (2 * np.pi), 1.0))[away]
    assert np.all(np.minimum(du, 1 - du) < 0.005)
    near_meridian = away & (np.abs(y) < 0.003) & (x > 0)
    assert near_meridian.sum() >= 3


def test_uv_follows_the_displaced_surface_as_well():
    """On the displaced shell: a vertex's (u, v) is that of its closest full-mesh point, so the
    base point it names is the vertex pushed back along the displacement -- within the largest
    displacement of the full mesh from its own base points."""
    full = full_mesh("wavy")
    out, _ = decimated("wavy", "fast-simplification", 700)
    reach = np.linalg.norm(on_base(full) - full.vertices, axis=1).max()
    assert np.linalg.norm(on_base(out) - out.vertices, axis=1).max() <= 1.5 * reach


@pytest.mark.parametrize("method", METHODS)
def test_kept_original_vertices_keep_their_parameters_and_conventions(method):
    full = full_mesh("wavy")
    out, _ = decimated("wavy", method, 400)
    index = {tuple(p): i for i, p in enumerate(full.vertices)}
    same = [(i, index[tuple(p)]) for i, p in enumerate(out.vertices) if tuple(p) in index]
    assert len(same) >= len(boundary_vertices(out))
    mine, theirs = np.array(same).T
    assert np.array_equal(out.part[mine], full.part[theirs])
    np.testing.assert_allclose(out.v[mine], full.v[theirs], atol=1e-12)
    # u: the same point on the circle (u = 0 and u = 1 name one meridian).
    du = np.abs(out.u[mine] - full.u[theirs])
    assert np.all(np.minimum(du, 1 - du) < 1e-12)
    # The joint's ends (on the boundary) are CAP with v = 1, the SPEC's joint convention.
    joint_ends = (out.part[mine] == CAP) & (full.v[theirs] == 1) & np.isin(
        full.u[theirs], (0.0, 0.5))
    assert joint_ends.sum() == 2


def test_part_comes_from_the_triangle_and_the_pole_has_u_zero():
    out, _ = decimated("crown-heavy", "fast-simplification", 1200)
    z = out.vertices[:, 2]
    assert np.all(out.part[z > 0.01] == CAP) and np.all(out.part[z < -0.01] == BACK)
    top = np.argmax(z)
    assert out.part[top] == CAP and out.v[top] < 0.1
    pole = out.v == 0
    assert np.all(out.u[pole] == 0)


# --- the work-arounds and their failure -------------------------------------------------------


def test_the_crown_is_thinned_with_original_vertices_only():
    full = full_mesh("crown-heavy")
    crown = thin_crown(Full.of(full), 0)
    prep = prepare(Full.of(full), crown)
    assert crown.removed > 0 and len(prep.faces) == crown.faces < len(full.faces)
    thinned = Mesh(vertices=prep.X, faces=prep.faces)
    assert is_disk(topology(thinned))
    np.testing.assert_array_equal(prep.X, full.vertices[prep.keep])
    # The boundary is untouched and every dropped vertex stands in for a kept one.
    assert set(boundary_vertices(full)) <= set(prep.keep.tolist())
    assert np.all(prep.to_prep >= 0)
    # Rings near the pole keep fewer vertices than rings farther out.
    cap = full.part[prep.keep] == CAP
    v = full.v[prep.keep][cap]
    rings = np.unique(v[v > 0])
    counts = [np.count_nonzero(v == r) for r in rings[:6]]
    assert counts == sorted(counts) and counts[0] < counts[-1]
    # It is skipped where it would undercut the budget.
    assert thin_crown(Full.of(full), len(full.faces)) is None


FOLDING = small_config(sampling={"segments": 8, "cap_rings": 20, "back_rings": 20},
                       displacement=WAVY, seam=SEAM)


def prepared(full: Mesh, budget: int):
    """The library's input as decimate makes it (the crown thinned)."""
    structure = Full.of(full)
    return prepare(structure, thin_crown(structure, budget))


def test_folds_fast_simplification_makes_are_undone():
    """fast-simplification checks no link condition: on this coarse grid, called as decimate
    calls it, it folds triangles onto each other. The collapses that made the folds are undone
    and the result is a disk."""
    import fast_simplification

    full = welded(FOLDING)[0]
    prep = prepared(full, 100)
    scale = libraries.edge_length_scale(prep.X, prep.faces, 100)
    points, faces = fast_simplification.simplify(
        np.ascontiguousarray(prep.X * scale), prep.faces.astype(np.int32), target_count=100,
        preserve_border=True)
    assert not is_disk(topology(Mesh(vertices=points, faces=np.asarray(faces, np.int64))))
    mended = libraries.fast_simplification_pass(prep, 100)
    assert mended.undone > 0
    assert is_disk(topology(Mesh(vertices=mended.points, faces=mended.faces)))
    out, report = dec.decimate(full, Decimate(target_faces=100), SHAPE, np.random.default_rng(0))
    assert is_disk(topology(out))


def test_when_folds_cannot_be_mended_the_build_fails(monkeypatch):
    full = welded(FOLDING)[0]
    prep = prepared(full, 100)
    original = libraries.undo_folds
    # The same mending, allowed no rounds.
    monkeypatch.setattr(libraries, "undo_folds", lambda *args: original(*args, rounds=0))
    with pytest.raises(BuildError, match="fast-simplification folded"):
        libraries.fast_simplification_pass(prep, 100)


def test_where_fast_simplification_cannot_keep_the_disk_pymeshlab_takes_over(monkeypatch):
    """The stage never fails where one library cannot keep the disk: the other one takes the
    same budget, and the report says which did and why the first could not."""
    def folds(prep, target):
        raise BuildError("decimate: fast-simplification folded the hair's surface (forced)")
    monkeypatch.setattr(passes, "fast_simplification_pass", folds)
    out, report = dec.decimate(full_mesh("wavy"), Decimate(target_faces=1000), SHAPE,
                               np.random.default_rng(0))
    assert is_disk(topology(out))
    assert report["method"] == "fast-simplification" and report["target_faces"] == 1000
    assert report["fallback"] == {"method": "pymeshlab", "target_faces": 1000, "reason":
                                  "decimate: fast-simplification folded the hair's surface "
                                  "(forced)"}
    assert len(out.faces) <= 1.01 * 1000


def test_where_no_library_keeps_the_disk_the_stage_takes_smaller_steps(monkeypatch):
    """Both libraries failing at the budget (here: forced, below 800 faces), the stage asks
    for twice the faces, four times, ..., and falls back to the welded mesh itself only when
    nothing smaller keeps the disk."""
    full = full_mesh("wavy")
    for name in ("fast_simplification_pass", "pymeshlab_pass"):
        real = getattr(passes, name)

        def failing(prep, target, real=real):
            if target < 800:
                raise BuildError("decimate: forced to fail")
            return real(prep, target)
        monkeypatch.setattr(passes, name, failing)
    out, report = dec.decimate(full, Decimate(target_faces=300), SHAPE, np.random.default_rng(0))
    assert report["fallback"] == {"method": "fast-simplification", "target_faces": 1200,
                                  "reason": "decimate: forced to fail"}
    assert is_disk(topology(out)) and len(out.faces) <= 1.01 * 1200
    # and where every step fails, the full-resolution mesh, as welded
    monkeypatch.setattr(passes, "fast_simplification_pass", lambda prep, target: (_ for _ in ()).throw(
        BuildError("decimate: forced to fail")))
    monkeypatch.setattr(passes, "pymeshlab_pass", passes.fast_simplification_pass)
    out, report = dec.decimate(full, Decimate(target_faces=300), SHAPE, np.random.default_rng(0))
    assert report["fallback"]["method"] == "none"
    assert report["fallback"]["target_faces"] == len(full.faces)
    np.testing.assert_array_equal(out.faces, full.faces)
    np.testing.assert_array_equal(out.vertices, full.vertices)


def test_no_fallback_is_reported_where_the_method_kept_the_disk():
    _, report = decimated("wavy", "fast-simplification", 1500)
    assert "fallback" not in report


def test_a_boundary_the_method_moved_is_a_build_error():
    full = full_mesh("wavy")
    moved = full.vertices.copy()
    loop = boundary_loop(full.faces, len(moved))
    moved[loop[3]] += 1e-9
    result = Decimated(moved, full.faces.copy(), np.arange(len(moved)),
                            np.arange(len(moved)))
    with pytest.raises(BuildError, match="moved the boundary"):
        require_boundary_kept(result, full.vertices, loop, "pymeshlab")
    require_boundary_kept(result.__class__(full.vertices.copy(), full.faces.copy(),
                                                np.arange(len(moved)), np.arange(len(moved))),
                               full.vertices, loop, "pymeshlab")


def test_a_mesh_that_is_not_a_disk_is_refused():
    full = full_mesh("wavy")
    # Punch a hole: drop the faces around one interior vertex.
    hole = full.faces[~np.any(full.faces == 100, axis=1)]
    used = np.unique(hole)
    remap = np.full(len(full.vertices), -1)
    remap[used] = np.arange(len(used))
    holed = Mesh(vertices=full.vertices[used], faces=remap[hole])
    with pytest.raises(BuildError, match="boundary"):
        dec.decimate(holed, Decimate(target_faces=500), SHAPE, np.random.default_rng(0))


# --- two cores ---------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_parts_on_two_cores_join_into_the_same_disk_as_one_after_the_other(method):
    full = full_mesh("crown-heavy")
    structure = Full.of(full)
    run = (libraries.fast_simplification_pass if method == "fast-simplification"
           else libraries.pymeshlab_pass)
    results = []
    for parallel in (True, False):
        joined, helper, dropped = two_cores.decimate_in_parts(structure, 1300, 1300, run, parallel)
        assert (helper.child is not None) == parallel  # a forked process, or none
        helper.close()
        results.append((joined, dropped))
    (a, dropped_a), (b, dropped_b) = results
    assert dropped_a == dropped_b > 0
    for field in ("points", "faces", "orig", "owner"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    out = Mesh(vertices=a.points, faces=a.faces)
    assert is_disk(topology(out))
    assert len(a.faces) == pytest.approx(1300, abs=2)
    require_boundary_kept(a, structure.X, structure.loop, method)
    # Every original vertex belongs to a decimated point.
    assert a.owner.min() >= 0 and a.owner.max() < len(a.points)


def test_decimate_uses_two_cores_for_big_meshes(monkeypatch):
    # Count the calls of the real decimate_in_parts: the threshold decides the path.
    calls = []
    in_parts = two_cores.decimate_in_parts
    monkeypatch.setattr(two_cores, "decimate_in_parts", lambda *a: calls.append(1) or in_parts(*a))
    monkeypatch.setattr(two_cores, "FROM_FACES", 1000)
    full = full_mesh("wavy")
    out, report = dec.decimate(full, Decimate(target_faces=600), SHAPE, np.random.default_rng(0))
    assert len(calls) == 1
    assert is_disk(topology(out)) and abs(len(out.faces) - 600) <= 12
    assert report["boundary_drift_m"] == 0.0
    monkeypatch.setattr(two_cores, "FROM_FACES", 10**9)
    alone, _ = dec.decimate(full, Decimate(target_faces=600), SHAPE, np.random.default_rng(0))
    assert len(calls) == 1
    assert abs(len(alone.faces) - len(out.faces)) <= 12


def failing_task(*args):
    raise ValueError("boom")


@pytest.mark.parametrize("parallel", [True, False])
def test_a_failure_on_the_second_core_is_a_build_error(parallel):
    helper = two_cores.Helper(failing_task, (), None, parallel)
    try:
        with pytest.raises(BuildError, match="ValueError: boom"):
            helper.result()
    finally:
        helper.close()


@pytest.mark.parametrize("target", [2000, 200])  # a fine level; a coarse one
def test_the_nearest_members_compiled_are_the_references(target):
    """`Decimated.nearest_original` and `nearest_member`, compiled, answer what their numpy
    references do (the nearest original vertex merged into a point, or into a face's corners;
    the last in run order among equals)."""
    full = full_mesh("wavy")
    _, work = dec.simplify(full, Decimate(target_faces=target), np.random.default_rng(0),
                           parallel=False)
    d, X = work.dec, work.full.X
    assert np.array_equal(d.nearest_original(X), d.nearest_original_reference(X))
    rng = np.random.default_rng(1)
    faces = d.faces[rng.integers(0, len(d.faces), 500)]
    pts = d.points[faces].mean(axis=1) + rng.normal(0, 1e-3, (500, 3))
    assert np.array_equal(d.nearest_member(X, pts, faces),
                          d.nearest_member_reference(X, pts, faces))


def remember(context, value):
    context.append(value)
    return "dropped"


def recall(context):
    return list(context)


@pytest.mark.parametrize("parallel", [True, False])
def test_a_task_ahead_leaves_its_effect_and_the_next_result_is_the_next_tasks(parallel):
    """`Helper.ahead` runs a task for what it leaves in the helper's context (the LOD chain's
    nearest-vertex grid), its result dropped: the task after it returns its own result, on the
    helper's core or, where nothing was forked, without the task ahead."""
    helper = two_cores.Helper(recall, ([],), [], parallel)
    try:
        assert (helper.child is not None) == parallel
        assert helper.result() == []
        helper.ahead(remember, 1)
        helper.ahead(remember, 2)
        helper.submit(recall)
        assert helper.result() == ([1, 2] if parallel else [])
        helper.submit(recall)
        assert helper.result() == ([1, 2] if parallel else [])
    finally:
        helper.close()


def test_pymeshlab_is_immune_to_parameters_left_by_an_earlier_call():
    """pymeshlab keeps a filter's last parameter values for the next call in the process: after
    qualitythr=0 a call on defaults stops far short of its target. decimate spells out every
    parameter."""
    import pymeshlab

    full = full_mesh("wavy")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.array(full.vertices),
                               face_matrix=full.faces.astype(np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=400, qualitythr=0.0)
    out, _ = dec.decimate(full, Decimate(method="pymeshlab", target_faces=400), SHAPE,
                          np.random.default_rng(0))
    assert abs(len(out.faces) - 400) <= 8


# --- the pole ------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape", ["wavy", "crown-heavy", "undisplaced"])
def test_the_pole_stays_a_vertex(method, shape):
    """SPEC §1: the pole is one vertex -- the flow UVs cut their chart there."""
    full = full_mesh(shape)
    out, report = decimated(shape, method, 400 if shape != "crown-heavy" else 1200)
    at_pole = (out.part == CAP) & (out.v == 0)
    assert at_pole.sum() == 1 and out.u[at_pole][0] == 0
    pole = full.vertices[(full.part == CAP) & (full.v == 0)][0]
    assert np.array_equal(out.vertices[at_pole][0], pole)
    assert report["pole"] in ("kept", "moved", "inserted")


# A shell whose pole's cluster ends 11 mm from the pole, decimated to 2000 faces.
POLE_AWAY = small_config(seed=5, sampling={"segments": 64, "cap_rings": 16, "back_rings": 32},
                         seam={"blend": 0.15},
                         displacement={"alpha": 0.02, "waves": [{"freq": 4.5, "amp": 0.2}],
                                       "locks": [{"freq": 12, "amp": 0.1},
                                                 {"freq": 40, "amp": 0.02}],
                                       "sway": [{"freq": 1.5, "amp": 0.03}],
                                       "noise": {"amp": 0.1, "freq": 5.0, "octaves": 3}},
                         uv={"method": "flow", "resolution": 512, "padding": 4})


def test_a_pole_decimation_moved_away_is_put_back_and_flow_uvs_unwrap():
    """Here the pole's cluster ends 11 mm from the pole and moving it back would turn its faces:
    the pole is inserted into the edge it lies on, and the flow chart (cut at the pole) works."""
    cfg = POLE_AWAY
    full = welded(cfg)[0]
    out, report = dec.decimate(full, Decimate(target_faces=2000), SHAPE, np.random.default_rng(0))
    assert report["pole"] in ("moved", "inserted")
    assert is_disk(topology(out)) and abs(len(out.faces) - 2000) <= 40
    assert ((out.part == CAP) & (out.v == 0)).sum() == 1
    uv.unwrap(out, cfg.uv, cfg.shape)


def test_a_pole_that_cannot_be_put_back_falls_back_to_a_mesh_with_its_pole(monkeypatch):
    """Where the pole's cluster ends off the pole and neither moving it back nor inserting the
    pole will do (here both refused outright), that attempt fails: decimation never hands on a
    mesh with no vertex at the crown, and falls back (here to the welded mesh, which has it),
    saying why in the report."""
    full = welded(POLE_AWAY)[0]
    monkeypatch.setattr(crown, "turns_fine", lambda *args: False)
    monkeypatch.setattr(crown, "normals_fine", lambda *args: False)
    out, report = dec.decimate(full, Decimate(target_faces=2000), SHAPE,
                               np.random.default_rng(0))
    assert "no vertex is left at the pole" in report["fallback"]["reason"]
    assert ((out.part == CAP) & (out.v == 0)).sum() == 1
    assert is_disk(topology(out))


def test_a_point_no_original_vertex_merged_into_still_gets_its_surface_parameters():
    """pymeshlab reports no collapse record: each original vertex is owned by its nearest
    decimated point, and here one decimated point is nobody's nearest (48 x 12 x 20, strong
    displacement, 206 faces). Its (part, u, v) transfer must still start from a vertex of the
    full mesh (it once read an uninitialised index and crashed the interpreter)."""
    cfg = small_config(sampling={"segments": 48, "cap_rings": 12, "back_rings": 20},
                       displacement={**WAVY, "alpha": 0.05}, seam=SEAM)
    full = welded(cfg)[0]
    out, report = dec.decimate(full, Decimate(method="pymeshlab", target_faces=206), SHAPE,
                               np.random.default_rng(1))
    assert is_disk(topology(out)) and abs(len(out.faces) - 206) <= 4
    assert np.all(np.isin(out.part, (CAP, BACK))) and np.all((out.v >= 0) & (out.v <= 1))
    # Each vertex's (part, u, v) names a base point within the largest displacement of the
    # full mesh from its own base points (as on the other shells).
    reach = np.linalg.norm(on_base(full) - full.vertices, axis=1).max()
    assert np.linalg.norm(on_base(out) - out.vertices, axis=1).max() <= 1.5 * reach


# --- the transferred (u, v) unfolded ----------------------------------------------------------


# The shipped looks at small sampling and seeds of each whose transferred (u, v) fold.
SMALL = ["sampling.segments=128", "sampling.cap_rings=32", "sampling.back_rings=64",
         "decimate.target_faces=3000"]


LOOKS = ["default", "paper-figure3", "tight-curls", "gentle-wave"]
# SPEC §1's widened shapes, as config overrides: an elliptic cap over a straight back, over a
# flared one, and a narrowed one
WIDENED = {
    "elliptic": ["shape.cap.width=1.15", "shape.cap.depth=0.9", "shape.cap.height=1.1"],
    "flared": ["shape.cap.width=0.9", "shape.cap.depth=1.15", "shape.cap.height=1.1",
               "shape.back.tip_scale=1.4"],
    "narrowed": ["shape.cap.width=1.2", "shape.cap.depth=0.8", "shape.cap.height=0.7",
                 "shape.back.tip_scale=0.6"],
}
UNFOLD_KEYS = {"folded_faces", "vertices_moved", "max_move_m", "relax_rounds", "unresolved"}


def assert_parameters_never_fold(configs):
    """Each config built and decimated: one vertex at the crown -- at the full mesh's pole, with
    u = v = 0 -- and (u, v) that fold no face in the flow chart's plane (counted independently
    of hairgen's chart), as decimate.unfold says; the flow chart takes them as they are
    (uv.repair all 0). Returns how many of the builds the unfold had work in."""
    unfolded = 0
    for cfg in configs:
        full = welded(cfg)[0]
        out, report = dec.decimate(full, cfg.decimate, cfg.shape,
                                   stage_rng(cfg.seed, "decimate"))
        at = (out.part == CAP) & (out.v == 0)
        assert at.sum() == 1 and out.u[at][0] == 0
        pole = full.vertices[(full.part == CAP) & (full.v == 0)][0]
        assert np.array_equal(out.vertices[at][0], pole)
        assert folds_in_the_chart_plane(out, cfg.shape) == 0
        assert set(report["unfold"]) == UNFOLD_KEYS and report["unfold"]["unresolved"] == 0
        _, uv_report = uv.unwrap(out, cfg.uv, cfg.shape)
        assert uv_report["repair"] == {"folded_faces": 0, "vertices_moved": 0,
                                       "max_move_texels": 0.0, "relax_rounds": 0,
                                       "unresolved": 0}
        assert uv_report["flipped_faces"] == 0
        unfolded += report["unfold"]["folded_faces"] > 0
    return unfolded


@pytest.mark.parametrize("look", LOOKS)
def test_decimated_parameters_never_fold(look):
    """Over the shipped looks and a few seeds at small sampling, most of which fold a few thin
    triangles in the transfer, decimation's (u, v) never fold in the flow chart's plane."""
    configs = [load_config(CONFIGS / f"{look}.yaml", [f"seed={seed}", *SMALL])
               for seed in (2, 3, 8)]
    assert assert_parameters_never_fold(configs)  # the sweep does meet folds of the transfer


@pytest.mark.slow
@pytest.mark.parametrize("shape", WIDENED)
def test_decimated_parameters_never_fold_on_the_widened_shapes(shape):
    """The same over the shipped looks on an elliptic cap, flared and narrowed backs, where
    the flow chart's plane is the rim's and the strands' arc-length fractions: the unfold works
    in that plane, and reads its moved vertices back through the arcs' inverses."""
    configs = [load_config(CONFIGS / f"{look}.yaml", [f"seed={seed}", *SMALL, *WIDENED[shape]])
               for look in LOOKS for seed in (0, 1, 2)]
    assert assert_parameters_never_fold(configs) >= 3


def unfolded_mesh(mesh, shape):
    """The mesh with its (part, u, v) put through `transfer.unfold`, and the unfold's report."""
    (pole,) = np.flatnonzero((mesh.part == CAP) & (mesh.v == 0))
    part, u, v, report = transfer.unfold(mesh.vertices, mesh.faces, mesh.part.copy(),
                                         mesh.u.copy(), mesh.v.copy(), int(pole), shape)
    return mesh.replace(part=part, u=u, v=v), report


@pytest.mark.parametrize("shape", [None, *ELLIPTIC])
@pytest.mark.parametrize("kind", ["swapped", "past its neighbour", "rings down"])
def test_the_unfold_repairs_a_bad_transfer(kind, shape):
    """A few vertices with spoilt (u, v) fold their triangles in the flow chart's plane; the
    unfold moves them (and only what it must round them) until nothing is folded: the flow chart
    is one chart, every triangle counter-clockwise, no point covered twice, the outline where it
    was, and at every vertex U = rim coordinate, V = 1 − strand coordinate exactly; every vertex
    it left alone keeps its parameters, and the report counts it all -- on the paper's shapes
    and the widened ones (an ellipsoid over a flared back, over a narrowed one)."""
    cfg, mesh = uv_test_mesh(shape=ELLIPTIC.get(shape))
    clean, _ = uv.unwrap(mesh, cfg.uv, cfg.shape)
    u, v, touched = bad_transfer(mesh, kind)
    spoilt = mesh.replace(u=u, v=v)
    folded = folded_in_parameters(spoilt, cfg)
    assert folded >= 1  # the case is honest: the transferred parameters do fold
    assert folds_in_the_chart_plane(spoilt, cfg.shape) == folded
    fixed, report = unfolded_mesh(spoilt, cfg.shape)
    assert folds_in_the_chart_plane(fixed, cfg.shape) == 0
    out, uv_report = uv.unwrap(fixed, cfg.uv, cfg.shape)
    assert_one_clean_chart(out, uv_report, cfg)
    assert report["folded_faces"] == folded and report["unresolved"] == 0
    if kind == "rings down":  # the least motion alone cannot unfold it
        assert report["relax_rounds"] >= 1
    # what moved, in the chart's plane: near the spoilt vertices only, counted and measured as
    # reported; the rest keep their (part, v), and u but for its reading back (x/W)
    width = flow_extent(cfg.shape)[0]
    d = chart_plane(fixed, cfg.shape) - chart_plane(spoilt, cfg.shape)
    d[:, 0] -= width * np.rint(d[:, 0] / width)
    step = np.hypot(d[:, 0], d[:, 1])
    moved = step > 1e-12
    assert moved[touched].any()
    assert not (moved & ~ring_of(spoilt, touched, 2)).any()
    assert moved.sum() == report["vertices_moved"]
    # (the moved vertices' new parameters give the plane the unfold left, to rounding)
    assert step.max() == pytest.approx(report["max_move_m"], abs=1e-12)
    assert np.array_equal(fixed.part[~moved], spoilt.part[~moved])
    assert np.array_equal(fixed.v[~moved], spoilt.v[~moved])
    np.testing.assert_allclose(fixed.u[~moved], spoilt.u[~moved], rtol=0, atol=1e-15)
    assert not corners_off_the_layout(fixed, out, uv_report, cfg).any()
    # the chart's outline (the mesh boundary, the cut, the pole's row) is the clean one's
    assert np.array_equal(out.uv_faces, clean.uv_faces)
    outline = outline_vertices(out.uv_faces)
    assert np.array_equal(out.uv[outline], clean.uv[outline])


@pytest.mark.slow
def test_the_unfold_rederives_azimuths_winding_round_the_crown():
    """A face off the pole whose corners' azimuths wind round the crown is no chart triangle.
    The unfold re-derives such azimuths from the neighbours' where it can; where it cannot, its
    report says so and the flow chart refuses the mesh -- never an overlapping UV."""
    cfg, mesh = uv_test_mesh(displacement={"alpha": 0.0})
    outcomes = set()
    for face in winding_faces(mesh, cfg):
        for spread in ([0.1, 0.43, 0.76], [0.76, 0.43, 0.1]):
            u = mesh.u.copy()
            u[mesh.faces[face]] = spread
            fixed, report = unfolded_mesh(mesh.replace(u=u), cfg.shape)
            assert report["folded_faces"] >= 1
            if report["unresolved"]:
                with pytest.raises(BuildError, match="triangles of the flow chart fold"):
                    uv.unwrap(fixed, cfg.uv, cfg.shape)
                outcomes.add("refused")
                continue
            assert folds_in_the_chart_plane(fixed, cfg.shape) == 0
            out, uv_report = uv.unwrap(fixed, cfg.uv, cfg.shape)
            assert uv_report["flipped_faces"] == 0
            assert np.all(signed_areas(out.uv, out.uv_faces) > 0)
            if "repaired" not in outcomes:  # (the lattice count is slow; once is enough)
                assert max_coverage(out.uv, out.uv_faces)[0] == 1
            outcomes.add("repaired")
    assert "repaired" in outcomes


# --- the nearest-vertex grid a coarse level's deviation starts from -----------------------------


def test_the_vertex_grid_finds_the_nearest_vertex_compiled_as_in_numpy():
    """VertexGrid.nearest (compiled, one query at a time, ring shells) gives what its numpy
    reference (all queries, whole cubes) and brute force give: the nearest vertex, the lowest
    index among equally near ones (vertices given twice), also for queries beyond the rings
    searched (by brute force)."""
    from hairgen.decimate.grid import VertexGrid

    rng = np.random.default_rng(11)
    X = rng.normal(size=(3000, 3)) * [0.1, 0.1, 0.02]
    X = np.concatenate([X, X[:300]])  # ties: vertex i and 3000 + i
    grid = VertexGrid(X, 0.01)
    pts = np.concatenate([X[:200] + rng.normal(scale=0.002, size=(200, 3)), X[:50],
                          rng.normal(size=(100, 3)) * 0.2,
                          [[5.0, 0.0, 0.0], [-3.0, 2.0, 1.0]]])  # far off: brute force
    d2 = ((pts[:, None, :] - X[None, :, :]) ** 2).sum(axis=2)
    brute = np.argmin(d2, axis=1)  # the lowest index among the nearest
    compiled, reference = grid.nearest(pts), grid.nearest_reference(pts)
    assert np.array_equal(reference, brute)
    assert np.array_equal(compiled, brute)
    assert (compiled[200:250] == np.arange(50)).all()  # a vertex given twice: the lower index


def test_a_thread_running_at_the_fork_is_named_in_a_warning_not_a_silent_serial_run():
    """The helper forks only a process without other threads; where one runs, the stage says
    so (naming it) and runs its parts here, with the same result."""
    import threading

    release = threading.Event()
    other = threading.Thread(target=release.wait, name="a-library-thread")
    other.start()
    try:
        with pytest.warns(RuntimeWarning, match="other threads are running \\(a-library-thread\\)"):
            helper = two_cores.Helper(recall, ([],), [], True)
    finally:
        release.set()
        other.join()
    try:
        assert helper.child is None and helper.result() == []
    finally:
        helper.close()
