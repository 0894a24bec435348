"""Decimate the welded full-resolution disk to a face budget (SPEC §4).

The boundary loop keeps its place and the mesh stays a disk; the report gives the deviation from
the full-resolution surface. The stage, in order:

- the crown's rings, too fine around for the library, are thinned first (`crown`);
- a library pass, fast-simplification or pymeshlab, both quadric edge collapse keeping every
  boundary vertex (`libraries`); from `IN_PARTS_FROM_FACES` faces on, on two parts at once
  (`two_cores`);
- the boundary loop is thinned by collapses along itself, so that the vertices left on it are
  original ones, on the original polyline; where that falls short of the budget, another library
  pass takes the rest from the interior (`boundary`);
- the pole stays a vertex, exactly at the crown (`crown`);
- (part, u, v) are carried over from the closest points of the full-resolution surface
  (`transfer`, `hairgen.closest`) and unfolded where they fold in the flow chart's plane
  (`transfer.unfold`), the disk is checked, and the deviation is sampled (`deviation`; on the
  helper's core, beside the transfer, where the mesh was split in two).

What it hands on, and the UV stage asserts: one vertex at the crown, with v = 0 exactly (where
the full mesh has a pole), and (u, v) that do not fold in the flow chart's plane (SPEC §5),
unless the report's `unfold.unresolved` says otherwise.

`simplify` makes the final geometry and `finish` does the rest, so that a caller can start work
on the geometry (the pipeline: the preview render) in between; `decimate` is both in one call.
A LOD chain's later levels come from `simplify_next`, each from the level before (from the
full-resolution mesh where that would lose the disk or the pole), in terms of the same
full-resolution mesh, and `finish` likewise (SPEC §4); `chain` makes a whole LOD chain so.
The nearest-vertex grid the coarse levels' deviation starts from is `grid`. How the work in
progress is made, with its fallbacks, is `passes`.
"""

from __future__ import annotations

import time

import numpy as np

from hairgen.closest import closest
from hairgen.decimate import deviation, two_cores
from hairgen.decimate.boundary import boundary_report
from hairgen.decimate.crown import crown_vertex
from hairgen.decimate.passes import (NOTHING_FOLDED, Simplified, disk_problem, fallbacks,
                                     from_full, keeping_the_disk, next_level, simplify_once,
                                     unchanged)
from hairgen.decimate.transfer import surface_parameters, unfold
from hairgen.errors import BuildError
from hairgen.mesh import Mesh, vertex_normals

__all__ = ["IN_PARTS_FROM_FACES", "Simplified", "chain", "decimate", "finish", "simplify",
           "simplify_next", "warm"]

# From this many faces the mesh is decimated in two parts, on two cores where it may be.
IN_PARTS_FROM_FACES = two_cores.FROM_FACES


def decimate(mesh: Mesh, cfg, shape, rng: np.random.Generator, *, parallel: bool = True
             ) -> tuple[Mesh, dict]:
    """`simplify` then `finish`, for a caller with nothing to start between them."""
    _, simplified = simplify(mesh, cfg, rng, parallel=parallel)
    return finish(simplified, shape, rng)


def simplify(mesh: Mesh, cfg, rng: np.random.Generator, *, parallel: bool = True
             ) -> tuple[Mesh, Simplified]:
    """Decimate `mesh` (the welded disk, design frame) to `cfg.faces_for(len(mesh.faces))` faces
    (a LOD chain's LOD0), up to the final geometry, falling back where the method cannot keep
    the disk.

    The config's method first (`simplify_once`); where it fails (BuildError) or leaves what
    `finish` would refuse (not a disk, faces turned inward), the `fallbacks`: the
    other library at the same target, then both at twice the faces, four times, ..., and at
    last the welded mesh itself, which is a disk (the pipeline checked it). The report's
    `fallback` says which attempt made the result and why the first failed; it is absent where
    the first did."""
    if cfg.method not in ("fast-simplification", "pymeshlab"):
        raise BuildError(f"decimate: unknown method {cfg.method!r}")
    target = cfg.faces_for(len(mesh.faces))

    def attempt(method: str, faces: int) -> tuple[Mesh, Simplified]:
        method = cfg.method if method == "none" else method  # faces: all of them
        once = cfg if (method, faces) == (cfg.method, target) else cfg.model_copy(
            update={"method": method, "target_faces": faces, "ratio": None})
        return simplify_once(mesh, once, rng, parallel=parallel)

    return keeping_the_disk(fallbacks(cfg.method, target, len(mesh.faces)), attempt)


def simplify_next(previous: Simplified, target: int, rng: np.random.Generator, *,
                  parallel: bool = True) -> tuple[Mesh, Simplified]:
    """The next level of a LOD chain (SPEC §4): `previous`'s mesh (a `simplify` or
    `simplify_next` not yet finished, or finished: it is left as it was) decimated further to
    `target` faces, on this core.

    The result stays in terms of the same full-resolution mesh (every original vertex knows the
    point it merged into), so `finish` carries (part, u, v) over from the full surface, unfolds
    them and measures the deviation against it, as for LOD0: every level's flow UVs are the same
    function of the surface, and its deviation its own. The boundary vertices left are original
    ones, on the original polyline, thinned to the same share of the full loop as `simplify`
    keeps at this budget; the pole stays a vertex. Where the level made from `previous` cannot
    keep them (a coarse level's library pass took the pole into a cluster it can be neither
    moved back from nor inserted beside without turning faces), the level is decimated from
    the full-resolution mesh instead, as `simplify` does (parallel: as there); the report's
    decimated_from says which ("previous" or "full"). rng: this level's own stream (the
    boundary pass's ties, then `finish`'s samples). The helper `previous` kept open
    (`finish`'s keep_helper) passes to this level, which samples its deviation there beside the
    transfer. Returns the geometry and the work for `finish`. Raises BuildError if the method
    cannot keep the disk, or the pole a vertex, from the full mesh either.
    """
    full, method = previous.full, previous.method
    helper, previous.helper = previous.helper, None
    try:
        dec, report, passes, pole, removed = next_level(previous, target, rng)
    except BuildError:
        # SPEC §4: a level comes from the one before only as long as §3's invariants hold
        try:
            geometry, work = keeping_the_disk(
                fallbacks(method, target, len(full.F)),
                lambda m, faces: from_full(full, m, faces, rng, parallel) if m != "none"
                else unchanged(full, Mesh(vertices=full.X, faces=full.F, part=full.part,
                                           u=full.u, v=full.v), method, faces))
        except BaseException:
            if helper is not None:
                helper.close()
            raise
        work.report["decimated_from"] = "full"
        if work.helper is None:
            work.helper = helper
        elif helper is not None:
            helper.close()
        return geometry, work
    except BaseException:
        if helper is not None:
            helper.close()
        raise
    normals = vertex_normals(dec.points, dec.faces)
    geometry = Mesh(vertices=dec.points, faces=dec.faces, normals=normals)
    return geometry, Simplified(full, method, report, dec=dec, normals=normals, helper=helper,
                                passes=passes, pole=pole, crown_removed=0,
                                boundary_removed=removed)


def finish(simplified: Simplified, shape, rng: np.random.Generator, *,
           keep_helper: bool = False) -> tuple[Mesh, dict]:
    """The rest of the stage after `simplify` (or `simplify_next`): (part, u, v) carried over
    and unfolded, the disk checked and the deviation measured; the helper process closed
    (keep_helper: left open in `simplified.helper`, for the next level of a LOD chain, which
    `simplify_next` hands it; the helper then prepares that level's deviation meanwhile,
    `deviation.prepare_coarse`).

    shape is `config.Shape` (the flow chart's plane the (u, v) are unfolded in); rng the
    generator `simplify` (or `simplify_next`) drew from (the deviation samples come next in its
    stream).
    Returns the decimated Mesh -- simplify's vertices (V', 3) m, faces (F', 3) and smooth
    normals, part/u/v transferred from the full mesh and unfolded (None where the input has
    none) -- and the report: method, target_faces, faces, vertices, the deviation from the
    full-resolution surface (deviation_max_m / _rms_m / _max_fraction / _rms_fraction: max and
    RMS of distances sampled both ways, metres and fraction of the bounding-box diagonal, and
    each direction apart), boundary_drift_m (farthest decimated boundary vertex from the
    original boundary polyline), boundary_chord_m (farthest original boundary vertex from the
    decimated boundary polyline), what the work-arounds did (library_passes, pole,
    crown_vertices_removed, boundary_vertices_removed, collapses_undone) and unfold: what
    `transfer.unfold` found folded and did (folded_faces, vertices_moved, max_move_m,
    relax_rounds, unresolved).
    Raises BuildError if the method could not keep the disk.
    """
    s = simplified
    if s.done is not None:
        return s.done, s.report
    full, dec, helper = s.full, s.dec, s.helper
    try:
        P, G = dec.points, dec.faces
        # The sampled deviation runs on the helper's core while this one does the transfer.
        seed = int(rng.integers(2**63))
        if helper is None:
            helper = two_cores.Helper(deviation.sampled_distances,
                                      (full, P, G, dec.owner, seed), full, parallel=False)
        else:
            helper.submit(deviation.sampled_distances, P, G, dec.owner, seed)
        proj = closest(full.surface, P, dec.nearest_original(full.X))
        part, u, v = surface_parameters(full, proj)
        unfolded = dict(NOTHING_FOLDED)
        if part is not None:
            part, u, v, unfolded = unfold(P, G, part, u, v, crown_vertex(dec, full), shape)
        out = Mesh(vertices=P, faces=G, normals=s.normals, part=part, u=u, v=v)
        # `simplify` checked its mesh (`require_disk`); a level `simplify_next` made from the
        # one before is checked here
        problem = None if s.disk_checked else disk_problem(dec, full)
        if problem is not None:
            raise BuildError(f"decimate: {s.method} {problem}")

        report = dict(s.report)
        report.update(faces=len(G), vertices=len(P), library_passes=s.passes, pole=s.pole,
                      crown_vertices_removed=int(s.crown_removed),
                      boundary_vertices_removed=s.boundary_removed, collapses_undone=dec.undone,
                      boundary_vertices_full=len(full.loop))
        report.update(boundary_report(full, dec))
        report["unfold"] = unfolded
        report.update(deviation.report(full, proj, helper.result()))
        if keep_helper:  # the next level's decimation here, its deviation's start there
            helper.ahead(deviation.prepare_coarse)
        return out, report
    finally:
        if helper is not None and not keep_helper:
            helper.close()
        s.helper = helper if keep_helper else None


def chain(mesh: Mesh, cfg, shape, rngs: list[np.random.Generator], on_geometry=None,
          parallel: bool = True) -> tuple[list[Mesh], dict]:
    """The LOD chain (SPEC §4) of `cfg.lods`: LOD0 decimated from the full-resolution mesh as a
    single mesh would be (the same stream, the same result), each later level from the one
    before, every level finished -- (part, u, v) carried over and unfolded in the flow chart's
    plane of `shape`, deviation measured -- against the full-resolution surface.

    rngs: each level's own stream, LOD0 first. on_geometry(mesh), if given, is called with
    LOD0's final geometry as soon as it exists (the pipeline starts the preview on it).
    Returns the levels and the report: LOD0's `finish` report, lods, and under levels each
    level's with the seconds it took."""
    levels, reports = [], []
    start = time.perf_counter()
    geometry, work = simplify(mesh, cfg, rngs[0], parallel=parallel)
    if on_geometry is not None:
        on_geometry(geometry)
    try:
        for k, (budget, rng) in enumerate(zip(cfg.lods, rngs)):
            if k:
                _, work = simplify_next(work, budget, rng, parallel=parallel)
            # the helper (decimation's second core) stays open for the next level's deviation
            level, report = finish(work, shape, rng, keep_helper=k + 1 < len(cfg.lods))
            levels.append(level)
            reports.append({**report, "seconds": round(time.perf_counter() - start, 4)})
            start = time.perf_counter()
    finally:
        if work.helper is not None:
            work.helper.close()
    return levels, {**reports[0], "lods": list(cfg.lods), "levels": reports}


def warm() -> None:
    """Compile (or load from numba's cache) what a small warm-up build does not reach: the
    nearest-vertex search a coarse level's deviation starts from, used only where the full
    mesh has over 64 vertices to the level's every one (`deviation`)."""
    from hairgen.decimate.grid import VertexGrid

    VertexGrid(np.zeros((1, 3)), 1.0).nearest(np.zeros((1, 3)))
