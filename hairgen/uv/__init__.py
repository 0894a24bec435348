"""The UV stage (SPEC §5): texture coordinates and strand tangents, by `flow` or `xatlas`.

`unwrap` is the stage (`unwrap_levels` for a LOD chain: one layout for every level). Beside it:

    flow.py          the flow chart: azimuth across, strand coordinate along, cut and pole, in
                     the plane decimation unfolds in (`hairgen.chart`: `flow_extent`,
                     `FlowPlane`, `flow_coordinates`)
    layout.py        where it lands, one scale and offset (`FlowLayout`): `l-shape`, one chart,
                     or `packed`, a quarter turn of the cap a second chart beside the back
    tangents.py      strand tangents, root -> tip
    atlas.py         xatlas's charts of the undisplaced shell, computed in a child process,
                     and the repair of what xatlas leaves flipped (`hairgen.chart`'s)
    atlas_worker.py  that child (`python -m hairgen.uv.atlas_worker`)
    stats.py         the manifest's UV statistics (`uv_report`)

Conventions (both methods):

- `Mesh.uv` is in the OBJ / USD / Blender convention: origin at the image's lower-left corner,
  V up. (glTF's TEXCOORD_0 has its origin top-left; its writer stores 1 − V.)
- UV seams split only the face-varying `uv` / `uv_faces`; vertices, faces, normals, part, u, v
  are returned untouched.
- Every UV triangle winds counter-clockwise, like its face seen from outside (SPEC §1), so the
  tangent frame has one handedness over the whole asset.
- `tangents` (V, 3) are unit, orthogonal to `normals`, and point along the strands root -> tip
  (see `tangents`), whatever the method: they come from the flow chart in both.
- The mesh's (u, v) come unfolded (the weld's grid, or decimation's transfer, unfolded there)
  and with one vertex at the crown at v = 0: flow asserts both and repairs nothing. A folded
  or flipped UV triangle is a BuildError, never an overlapping UV.
"""

from __future__ import annotations

from hairgen.chart import flow_extent
from hairgen.errors import BuildError
from hairgen.mesh import Mesh, vertex_normals
from hairgen.uv.atlas import base_positions, repair_uv, xatlas_uv
from hairgen.uv.flow import flow_chart
from hairgen.uv.layout import FlowLayout, pack_flow, fit_layout, flow_layout
from hairgen.uv.stats import Faces, uv_report
from hairgen.uv.tangents import strand_tangents

__all__ = ["FlowLayout", "flow_extent", "flow_layout", "unwrap", "unwrap_levels", "uv_report"]

# The report's `repair` of the flow chart, which unfolds nothing (decimation did).
_NOTHING_REPAIRED = {"folded_faces": 0, "vertices_moved": 0, "max_move_texels": 0.0,
                     "relax_rounds": 0, "unresolved": 0}


def unwrap(mesh: Mesh, cfg, shape, *, timeout_s: float | None = None) -> tuple[Mesh, dict]:
    """UVs and strand tangents for a disk mesh in the design frame (SPEC §5).

    mesh: vertices (V, 3) metres, faces (F, 3), part/u/v (V,) (SPEC §1; the output of the weld
    or of decimation, whose vertices carry interpolated part/u/v that do not fold in the flow
    chart's plane, with one vertex at the crown at v = 0); normals (V, 3) (computed if None).
    cfg: `config.UV`; shape: `config.Shape`. Both methods are deterministic: no random draws.
    timeout_s bounds the xatlas child (default: `atlas.XATLAS_TIMEOUT_BASE_S` +
    `atlas.XATLAS_TIMEOUT_PER_FACE_S` per face).

    Returns the mesh with uv (T, 2) in [0, 1]², uv_faces (F, 3) and tangents (V, 3), and the
    report (see `uv_report`).
    Raises BuildError where the mesh has not one vertex at the crown, or (flow) its (u, v)
    fold in the chart's plane.
    """
    normals, flow = _chart(mesh, cfg, shape)
    layout = None
    if cfg.method == "flow":
        uv, uv_faces, layout = pack_flow(flow, shape, cfg)
        repair = dict(_NOTHING_REPAIRED)  # the chart is the mesh's (u, v) as they are
    else:
        uv, uv_faces = xatlas_uv(base_positions(mesh, shape), mesh.faces, cfg, timeout_s)
        uv, repair = repair_uv(uv, uv_faces, mesh, cfg.resolution)
    return _finish(mesh, normals, flow, uv, uv_faces, layout, repair, cfg, shape)


def unwrap_levels(levels: list[Mesh], cfg, shape) -> tuple[list[Mesh], dict]:
    """`unwrap` for the levels of a LOD chain (SPEC §4), LOD0 first, by `flow`: one layout,
    fitted to every level's chart at once, so that a point of the surface has the same UV at
    every level (each level's (u, v) are the full surface's, `decimate.finish`) and one
    texture set serves them all.

    Returns the levels with uv, uv_faces and tangents, and the report: LOD0's `unwrap` report,
    the layout they share, and under `levels` each level's (charts, utilisation, texel
    density, ...).
    """
    if cfg.method != "flow":
        raise BuildError(f"uv: a LOD chain shares one flow layout, not {cfg.method!r} charts")
    charts = [_chart(level, cfg, shape) for level in levels]
    layout = fit_layout(shape, cfg, [flow for _, flow in charts])
    out, reports = [], []
    for level, (normals, flow) in zip(levels, charts):
        uv, uv_faces, _ = pack_flow(flow, shape, cfg, layout)
        mesh, report = _finish(level, normals, flow, uv, uv_faces, layout,
                               dict(_NOTHING_REPAIRED), cfg, shape)
        out.append(mesh)
        reports.append(report)
    return out, {**reports[0], "levels": reports}


def _chart(mesh: Mesh, cfg, shape):
    """(normals, the flow chart) of a mesh, checked for the unwrap."""
    if mesh.part is None or mesh.u is None or mesh.v is None:
        raise BuildError("uv: the mesh carries no part/u/v surface parameters (SPEC §1)")
    if cfg.method not in ("flow", "xatlas"):
        raise BuildError(f"uv: unknown method {cfg.method!r}")
    normals = mesh.normals if mesh.normals is not None else vertex_normals(mesh.vertices,
                                                                          mesh.faces)
    flow = flow_chart(mesh, shape)
    if cfg.method == "flow" and flow.folded:
        raise BuildError(f"uv: {flow.folded} triangles of the flow chart fold "
                         f"({flow.around} of them round the crown): the mesh's (u, v) must "
                         f"not fold in the chart's plane, which decimation sees to (SPEC §5: "
                         f"charts do not overlap; the crown is folded: lower displacement.alpha, "
                         f"or uv.method: xatlas)")
    return normals, flow


def _finish(mesh: Mesh, normals, flow, uv, uv_faces, layout, repair, cfg, shape
            ) -> tuple[Mesh, dict]:
    """The tangents and the report of an unwrapped mesh; a map out of range or flipped is a
    BuildError."""
    geo = Faces(mesh.vertices, mesh.faces)
    tangents = strand_tangents(mesh, normals, flow, geo, shape)
    out = mesh.replace(normals=normals, uv=uv, uv_faces=uv_faces, tangents=tangents)
    strand = flow.s.mean(axis=1) if cfg.method == "flow" else None
    report = uv_report(out, cfg.resolution, cfg.method, strand=strand, geo=geo)
    report["repair"] = repair
    if layout is not None:
        report["layout"] = layout.report()
    if not report["uv_in_range"]:
        raise BuildError("uv: texture coordinates left [0, 1]² (SPEC §5); uv.padding leaves "
                         "the charts too little room at this uv.resolution")
    if report["flipped_faces"]:
        raise BuildError(f"uv: {report['flipped_faces']} UV triangles are flipped or degenerate "
                         f"(SPEC §5: charts do not overlap; {repair['folded_faces']} came "
                         f"folded, the repair left {repair['unresolved']}); the other "
                         f"uv.method may unwrap this hair")
    return out, report
