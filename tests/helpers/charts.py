"""Welded meshes for the UV and decimation tests and independent checks of their charts: chart
counts by a union-find written here, overlap by point sampling the UV triangles, folds counted
from the mesh's own (u, v), and the ways a closest-point transfer spoils (u, v)."""

from __future__ import annotations

import numpy as np

from hairgen import displace, surfaces, weld
from hairgen.config import Config
from hairgen.mesh import CAP
from hairgen.pipeline import stage_rng
from hairgen.uv import flow_extent


WAVY = {
    "waves": [{"freq": 5, "amp": 0.22}, {"freq": 11, "amp": 0.05}],
    "locks": [{"freq": 24, "amp": 0.08}],
    "sway": [{"freq": 1.5, "amp": 0.03}],
    "noise": {"amp": 0.1, "freq": 6.0, "octaves": 4},
}


def build(segments=32, cap_rings=8, back_rings=12, displacement=None, shape=None, seed=3):
    """(config, welded mesh) from the real stages."""
    data = {"seed": seed,
            "sampling": {"segments": segments, "cap_rings": cap_rings, "back_rings": back_rings},
            "displacement": WAVY if displacement is None else displacement}
    if shape is not None:
        data["shape"] = shape
    cfg = Config.model_validate(data)
    grid = surfaces.sample(cfg.shape, cfg.sampling)
    field = displace.displace(grid, cfg.displacement, stage_rng(cfg.seed, "displace"))
    mesh, _ = weld.weld(grid, field, cfg.seam)
    return cfg, mesh


def signed_areas(uvs, uv_faces):
    p = uvs[uv_faces]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])


def chart_of_face(uv_faces, n_uv):
    """Union-find over UV vertices (faces sharing a UV vertex are one chart); label per face."""
    parent = list(range(n_uv))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b, c in uv_faces.tolist():
        for x, y in ((a, b), (a, c)):
            rx, ry = find(x), find(y)
            if rx != ry:
                parent[max(rx, ry)] = min(rx, ry)
    roots = np.array([find(a) for a in uv_faces[:, 0].tolist()])
    return np.unique(roots, return_inverse=True)[1]


def max_coverage(uvs, uv_faces, n=384, eps=1e-9):
    """The most UV triangles that cover one point of an n x n lattice of [0, 1]² (interiors only).
    1 everywhere covered means no two triangles overlap."""
    count = np.zeros((n, n), np.int32)
    centres = (np.arange(n) + 0.5) / n
    for tri in uvs[uv_faces]:
        lo = np.clip(np.floor(tri.min(0) * n - 0.5).astype(int), 0, n - 1)
        hi = np.clip(np.ceil(tri.max(0) * n - 0.5).astype(int), 0, n - 1)
        xs, ys = np.meshgrid(centres[lo[0]:hi[0] + 1], centres[lo[1]:hi[1] + 1], indexing="ij")
        a, b, c = tri
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        l1 = ((xs - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (ys - a[1])) / det
        l2 = ((b[0] - a[0]) * (ys - a[1]) - (xs - a[0]) * (b[1] - a[1])) / det
        inside = (l1 > eps) & (l2 > eps) & (1 - l1 - l2 > eps)
        count[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1] += inside
    return int(count.max()), int(np.count_nonzero(count))


def outline_vertices(uv_faces):
    """The UV vertices on some chart's outline: ends of UV edges used by one triangle only."""
    edges = np.sort(np.concatenate([uv_faces[:, [0, 1]], uv_faces[:, [1, 2]],
                                    uv_faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    return np.unique(unique[counts == 1])


def strand(mesh, cfg):
    return surfaces.strand_coordinate(mesh.part, mesh.u, mesh.v, cfg.shape)


def unrepaired_uv(mesh, cfg, report):
    """Per vertex, where the flow layout puts its own (U, strand coordinate): x = u_min +
    (u_max − u_min)·U, y = tip_v + (root_v − tip_v)·(1 − s) (U the rim's arc-length fraction at
    u) — what every vertex must have, the flow chart repairing nothing."""
    lay = report["layout"]
    x = lay["u_min"] + (lay["u_max"] - lay["u_min"]) * surfaces.rim_coordinate(mesh.u, cfg.shape)
    y = lay["tip_v"] + (lay["root_v"] - lay["tip_v"]) * (1 - strand(mesh, cfg))
    return np.column_stack([x, y])


def folded_in_parameters(mesh, cfg):
    """Faces clockwise in (U, 1 − s), counted here from the mesh's own u, v — faces at the
    pole or across the u = 0 cut left out (the perturbations below stay away from both)."""
    f = mesh.faces
    pu, ps = surfaces.rim_coordinate(mesh.u, cfg.shape)[f], strand(mesh, cfg)[f]
    plain = ~np.any(mesh.v[f] == 0, axis=1) & (np.ptp(pu, axis=1) < 0.5)
    area = ((pu[:, 1] - pu[:, 0]) * (ps[:, 0] - ps[:, 2])
            - (pu[:, 2] - pu[:, 0]) * (ps[:, 0] - ps[:, 1]))
    return int(np.count_nonzero(plain & (area <= 0)))


def ring_of(mesh, vertices, rings):
    near = np.zeros(len(mesh.vertices), bool)
    near[vertices] = True
    for _ in range(rings):
        near[mesh.faces[near[mesh.faces].any(axis=1)].ravel()] = True
    return near


def column(mesh, part, u):
    rows = np.flatnonzero((mesh.part == part) & np.isclose(mesh.u, u))
    return rows[np.argsort(mesh.v[rows])]


def bad_transfer(mesh, kind):
    """(u, v, vertices touched): (u, v) spoilt as a closest-point transfer spoils them on a
    thin triangle -- two neighbours across the strands swapped, a vertex carried past its
    neighbour along the strand, or several rings down (which only the re-derivation fixes)."""
    u, v = mesh.u.copy(), mesh.v.copy()
    if kind == "swapped":
        i, j = column(mesh, 1, 0.25)[5], column(mesh, 1, 0.28125)[5]
        u[i], u[j] = u[j], u[i]
        return u, v, [i, j]
    if kind == "past its neighbour":
        k = column(mesh, CAP, 0.625)[3]
        v[k] += 1.6 / 8
        return u, v, [k]
    k = column(mesh, 1, 0.25)[4]
    v[k] += 3.5 / 12
    return u, v, [k]


def crown_vertex(mesh):
    """The vertex at v = 0, else the least-v corner of the cap face whose corners' azimuths
    wind once round the crown (the short-way steps of u round it add up to a turn)."""
    on_cap = np.flatnonzero(mesh.part == CAP)
    if mesh.v[on_cap].min() == 0:
        return on_cap[np.argmin(mesh.v[on_cap])]
    f = mesh.faces[(mesh.part[mesh.faces] == CAP).all(axis=1)]
    steps = mesh.u[f][:, [1, 2, 0]] - mesh.u[f]
    turn = (steps - np.round(steps)).sum(axis=1)
    (around,) = np.flatnonzero(np.abs(turn) > 0.5)
    return f[around][np.argmin(mesh.v[f[around]])]


def winding_faces(mesh, cfg):
    """Two faces touching the cap's second ring, off the pole."""
    ring2 = np.flatnonzero(np.isclose(mesh.v, 2 / cfg.sampling.cap_rings) & (mesh.part == CAP))
    return np.flatnonzero(np.isin(mesh.faces, ring2).any(axis=1)
                          & ~np.any(mesh.faces == 0, axis=1))[:2]


def assert_one_clean_chart(out, report, cfg):
    """One chart, every triangle counter-clockwise, no point covered twice, in range with the
    padding, and the report agreeing."""
    assert np.all(signed_areas(out.uv, out.uv_faces) > 0)
    assert chart_of_face(out.uv_faces, len(out.uv)).max() == 0
    assert max_coverage(out.uv, out.uv_faces)[0] == 1
    margin = cfg.uv.padding / cfg.uv.resolution
    assert out.uv.min() >= margin - 1e-12 and out.uv.max() <= 1 - margin + 1e-12
    assert report["flipped_faces"] == 0 and report["charts"] == 1


def corners_off_the_layout(mesh, out, report, cfg):
    """(F, 3) bool: UV corners not where the layout puts their vertex's own (u, s), up to a
    period at the cut; the crown's vertex (its u means nothing) is never off."""
    lay = report["layout"]
    width = lay["u_max"] - lay["u_min"]
    expect = unrepaired_uv(mesh, cfg, report)[out.faces]
    got = out.uv[out.uv_faces]
    dx = got[..., 0] - expect[..., 0]
    dx -= width * np.rint(dx / width)
    off = np.hypot(dx, got[..., 1] - expect[..., 1]) > 1e-12
    off[out.faces == crown_vertex(mesh)] = False
    return off


ELLIPTIC = {
    "flared": {"cap": {"width": 0.85, "depth": 1.1, "height": 1.15}, "back": {"tip_scale": 1.4}},
    "narrowed": {"cap": {"width": 1.2, "depth": 0.8, "height": 0.7}, "back": {"tip_scale": 0.6}},
}


def chart_plane(mesh, shape) -> np.ndarray:
    """(V, 2) metres: each vertex's place in the flow chart's plane before packing, x = W·U,
    y = −L·s (SPEC §5: U the rim's arc-length fraction, s the strand's)."""
    width, length = flow_extent(shape)
    s = surfaces.strand_coordinate(mesh.part, mesh.u, mesh.v, shape)
    return np.column_stack([width * surfaces.rim_coordinate(mesh.u, shape), -length * s])


def folds_in_the_chart_plane(mesh, shape) -> int:
    """Faces that fold in the flow chart's plane, counted here from the mesh's own (u, v): off
    the pole, the short-way steps of U round a face must add up to no turn (else it winds round
    the crown) and the face must run counter-clockwise in (x, y) = (W·U, −L·s); at the pole,
    the face's other two corners must follow in increasing U, taken the short way."""
    width, length = flow_extent(shape)
    s = surfaces.strand_coordinate(mesh.part, mesh.u, mesh.v, shape)
    U = surfaces.rim_coordinate(mesh.u, shape)
    (pole,) = np.flatnonzero((mesh.part == CAP) & (mesh.v == 0))
    f = mesh.faces
    at_pole = np.any(f == pole, axis=1)
    # each face turned so that a pole corner comes first
    first = np.argmax(f == pole, axis=1)
    f = np.take_along_axis(f, (first[:, None] + np.arange(3)) % 3, axis=1)
    du = U[f[:, [1, 2, 0]]] - U[f]
    du -= np.rint(du)
    ds = s[f[:, [1, 2, 0]]] - s[f]
    x1, x2 = width * du[:, 0], width * (du[:, 0] + du[:, 1])
    y1, y2 = -length * ds[:, 0], -length * (ds[:, 0] + ds[:, 1])
    turn = np.abs(du.sum(axis=1)) > 0.5
    folded = np.where(at_pole, du[:, 1] <= 0, turn | (x1 * y2 - x2 * y1 <= 0))
    return int(np.count_nonzero(folded))


# The shipped looks at small sampling, decimated by the real stage: strongly displaced shells
# whose transferred (u, v) fold a few thin triangles for most seeds (round the crown above all),
# as the 50k-face builds do, and decimation unfolds.
SMALL = ["sampling.segments=128", "sampling.cap_rings=32", "sampling.back_rings=64",
         "decimate.target_faces=3000"]
