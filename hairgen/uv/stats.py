"""The manifest's UV statistics (SPEC §5, §6): charts, padding, stretch, texel density.

`uv_report` measures any mesh with uv / uv_faces, whichever method made them; `unwrap` adds
what only it knows (the repair's counts, the flow layout).
"""

from __future__ import annotations

import math

import numpy as np

from hairgen.jit import Kernel
from hairgen.mesh import Mesh, find_root, edges_with_counts


class Faces:
    """Per-face edge vectors e1 = q1 − q0, e2 = q2 − q0 (F, 3), metres; their metric
    E = e1·e1, F = e1·e2, G = e2·e2 (F,), m²; area2 (F,) twice the face area, m²."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        q0 = vertices[faces[:, 0]]
        self.e1 = vertices[faces[:, 1]] - q0
        self.e2 = vertices[faces[:, 2]] - q0
        self.E = np.einsum("ij,ij->i", self.e1, self.e1)
        self.F = np.einsum("ij,ij->i", self.e1, self.e2)
        self.G = np.einsum("ij,ij->i", self.e2, self.e2)
        self.area2 = np.sqrt(np.maximum(self.E * self.G - self.F * self.F, 0.0))


def uv_report(mesh: Mesh, resolution: int, method: str, strand: np.ndarray | None = None,
              geo: Faces | None = None) -> dict:
    """The manifest's UV statistics (SPEC §5, §6) of a mesh with uv/uv_faces.

    charts                 connected components of the UV triangles (sharing UV vertices)
    flipped_faces          UV triangles wound clockwise or of zero area (0 for a valid map)
    uv_area_stretch        {l2: Sander et al. 2001 L2 texture stretch, normalised so 1 is an
                            isometry up to scale (sqrt(Σ A3·(Γ²+γ²)/2 / Σ A3 · ΣAuv/ΣA3), Γ, γ
                            the singular values of the UV -> surface Jacobian); area_distortion:
                            ½ Σ |Auv/ΣAuv − A3/ΣA3|, the fraction of texture area that would have
                            to move for even texel density (0 = even, < 1); area_ratio_min/max:
                            the extremes over faces of (Auv/A3)/(ΣAuv/ΣA3) (1 = even)}
    texel_density          sqrt(ΣAuv·resolution² / ΣA3), texels per metre
    texel_density_along_strands (given strand (F,), the faces' strand coordinate; for flow,
                            whose V runs along the strands) {min, max, spread = max/min, bands}:
                            texels per metre along V, area-weighted per 1/16 of the strand
    padding_texels_min     the smallest gap between two charts or a chart and the border, texels
    repair                 (unwrap) {folded_faces: chart triangles folded before the repair,
                            vertices_moved, max_move_texels: the largest move, relax_rounds:
                            rounds of region re-derivation (0: least motion sufficed),
                            unresolved: triangles still folded (0, or the build fails)}: what
                            xatlas left flipped; all 0 for flow, whose chart is the mesh's
                            unfolded (u, v) (decimation's report counts its unfolding)
    uv_utilization         ΣAuv, the fraction of the texture covered
    uv_in_range            all uv in [0, 1]²
    """
    uv, uvf = mesh.uv, mesh.uv_faces
    if geo is None:
        geo = Faces(mesh.vertices, mesh.faces)
    report = {"method": method}
    report.update(_layout_stats(uv, uvf, resolution))
    report.update(_area_stats(uv, uvf, geo, resolution, strand))
    return report


def _layout_stats(uv: np.ndarray, uvf: np.ndarray, resolution: int) -> dict:
    """charts, uv_vertices, padding_texels_min, uv_in_range (see `uv_report`): what depends on
    the charts' outlines only."""
    labels, charts = uv_charts(uvf, len(uv))
    return {
        "charts": charts,
        "uv_vertices": int(len(uv)),
        "padding_texels_min": round(padding_texels(uv, uvf, labels, charts, resolution), 4),
        "uv_in_range": bool(np.all((uv >= 0.0) & (uv <= 1.0))),
    }


def _area_stats(uv: np.ndarray, uvf: np.ndarray, geo: Faces, resolution: int,
                strand: np.ndarray | None) -> dict:
    """flipped_faces, uv_area_stretch, texel_density(_along_strands), uv_utilization (see
    `uv_report`)."""
    p0 = uv[uvf[:, 0]]
    d1, d2 = uv[uvf[:, 1]] - p0, uv[uvf[:, 2]] - p0
    d1x, d1y, d2x, d2y = d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1]
    a2 = d1x * d2y - d2x * d1y  # twice the signed UV area
    good = a2 > 0
    inv2 = 1.0 / np.where(good, a2, 1.0) ** 2
    # |dP/dU|² and |dP/dV|² of the UV -> surface map, J = [e1 e2]·[d1 d2]⁻¹, from the metric
    su2 = (geo.E * d2y * d2y - 2.0 * geo.F * d1y * d2y + geo.G * d1y * d1y) * inv2
    sv2 = (geo.G * d1x * d1x - 2.0 * geo.F * d1x * d2x + geo.E * d2x * d2x) * inv2
    a3 = 0.5 * geo.area2
    auv = 0.5 * np.abs(a2)
    a3_total = float(a3.sum())
    auv_total = float(auv.sum())
    l2 = float(np.sqrt(np.dot(a3[good], 0.5 * (su2 + sv2)[good]) / a3_total
                       * auv_total / a3_total))
    ratio = (auv / np.maximum(a3, 1e-300)) / (auv_total / a3_total)
    stats = {
        "flipped_faces": int(np.count_nonzero(~good)),
        "uv_area_stretch": {
            "l2": round(l2, 6),
            "area_distortion": round(float(0.5 * np.abs(auv / auv_total
                                                        - a3 / a3_total).sum()), 6),
            "area_ratio_min": round(float(ratio.min()), 6),
            "area_ratio_max": round(float(ratio.max()), 6),
        },
        "texel_density": round(float(np.sqrt(auv_total * resolution ** 2 / a3_total)), 4),
        "uv_utilization": round(auv_total, 6),
    }
    if strand is not None:
        stats["texel_density_along_strands"] = _along_strands(strand, sv2, a3, good, resolution)
    return stats


def _charts_kernel(uv_faces, labels):
    """Union-find over the edges of uv_faces (F, 3); labels (n,) out, numbered by each chart's
    smallest vertex (the root: unions keep the smaller one). Returns the number of charts."""
    parent = np.arange(labels.shape[0])
    for i in range(uv_faces.shape[0]):
        for k in range(1, 3):
            ra, rb = find_root(parent, uv_faces[i, 0]), find_root(parent, uv_faces[i, k])
            if ra < rb:
                parent[rb] = ra
            elif rb < ra:
                parent[ra] = rb
    charts = 0
    for v in range(labels.shape[0]):
        root = find_root(parent, v)
        if root == v:
            labels[v] = charts
            charts += 1
        else:
            labels[v] = labels[root]
    return charts


_charts = Kernel(_charts_kernel, helpers=(find_root,))


def uv_charts(uv_faces: np.ndarray, n_uv: int) -> tuple[np.ndarray, int]:
    """Chart label per UV vertex (n_uv,) and the number of charts (the connected components of
    the UV vertices joined by the faces' edges)."""
    labels = np.empty(n_uv, np.int64)
    charts = _charts(np.ascontiguousarray(uv_faces, np.int64), labels)
    return labels, int(charts)


def _along_strands(strand: np.ndarray, sv2: np.ndarray, a3: np.ndarray, good: np.ndarray,
                   resolution: int, bands: int = 16) -> dict:
    """Texels per metre along the strands, area-weighted per band of strand coordinate.

    strand (F,) the faces' mean strand coordinate; sv2 (F,) = |dP/dV|², (metres per UV unit)²
    along V, which is the strand direction of the flow chart; a3 (F,) face areas, m².
    """
    per_face = resolution / np.sqrt(np.maximum(sv2, 1e-300))
    band = np.clip((strand * bands).astype(np.int64), 0, bands - 1)
    w = np.where(good, a3, 0.0)
    wsum = np.bincount(band, weights=w, minlength=bands)
    dens = np.bincount(band, weights=w * per_face, minlength=bands)
    used = wsum > 0
    mean = dens[used] / wsum[used]
    return {"min": round(float(mean.min()), 4), "max": round(float(mean.max()), 4),
            "spread": round(float(mean.max() / mean.min()), 6), "bands": int(used.sum())}


def padding_texels(uv: np.ndarray, uv_faces: np.ndarray, labels: np.ndarray, charts: int,
                    resolution: int) -> float:
    """The smallest gap, in texels, from a chart to the texture's border or to another chart.

    Between charts: the least distance from a boundary vertex of one chart to a boundary edge of
    another (the distance between two disjoint polygons is attained at such a pair), searched
    within a radius that doubles until some pair is found.
    """
    border = float(min(uv.min(), 1.0 - uv.max())) * resolution
    if charts <= 1:
        return border
    edges, counts = edges_with_counts(uv_faces)
    edges = edges[counts == 1]
    a, b = uv[edges[:, 0]], uv[edges[:, 1]]
    edge_chart = labels[edges[:, 0]]
    verts = np.unique(edges)
    if len(verts) * len(edges) <= BRUTE_FORCE_PAIRS:  # the flow layout's two charts
        gap = _vertex_edge_gap(np.ascontiguousarray(uv[verts]), labels[verts],
                               np.ascontiguousarray(a), np.ascontiguousarray(b), edge_chart)
        return min(border, gap * resolution)
    from scipy.spatial import cKDTree  # imported here: only many charts need its slow import

    mid = 0.5 * (a + b)
    half = 0.5 * float(np.linalg.norm(b - a, axis=1).max())
    vtree, etree = cKDTree(uv[verts]), cKDTree(mid)
    radius = 2.0 / resolution
    while True:
        # every (vertex, edge) pair closer than `radius` has its edge's midpoint within
        # radius + half of the vertex; once the nearest such pair is within radius it is the
        # global minimum
        pairs = vtree.sparse_distance_matrix(etree, radius + half, output_type="ndarray")
        i, j = verts[pairs["i"]], pairs["j"]
        other = labels[i] != edge_chart[j]
        i, j = i[other], j[other]
        gap = np.inf
        if len(i):
            p, ea, eb = uv[i], a[j], b[j]
            d = eb - ea
            t = np.clip(np.sum((p - ea) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-300),
                        0.0, 1.0)
            gap = float(np.linalg.norm(p - (ea + t[:, None] * d), axis=1).min())
        if gap <= radius or radius >= 2.0:
            break
        radius *= 2.0
    gap *= resolution
    return min(border, gap)


# Up to this many (boundary vertex, boundary edge) pairs the gap between charts is taken over
# all of them (the flow layout's: a few hundred of each), else searched by k-d trees
BRUTE_FORCE_PAIRS = 4_000_000


def _vertex_edge_gap_kernel(p, chart, a, b, edge_chart):
    """The least distance from the points p (k, 2) of charts chart (k,) to the edges a-b (m, 2)
    of the other charts (edge_chart (m,)); inf where there are none. Per pair the k-d tree
    search's formula: t = clamp((p − a)·d / max(d·d, 1e-300)), |p − (a + t·d)|, d = b − a."""
    best = np.inf
    for i in range(p.shape[0]):
        for j in range(a.shape[0]):
            if chart[i] == edge_chart[j]:
                continue
            dx, dy = b[j, 0] - a[j, 0], b[j, 1] - a[j, 1]
            t = ((p[i, 0] - a[j, 0]) * dx + (p[i, 1] - a[j, 1]) * dy) / max(dx * dx + dy * dy,
                                                                          1e-300)
            t = min(max(t, 0.0), 1.0)
            ex, ey = p[i, 0] - (a[j, 0] + t * dx), p[i, 1] - (a[j, 1] + t * dy)
            best = min(best, math.sqrt(ex * ex + ey * ey))
    return best


_vertex_edge_gap = Kernel(_vertex_edge_gap_kernel, nogil=True)
