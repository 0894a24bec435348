"""Decimate the welded full-resolution disk to a face budget (SPEC §4).

The boundary loop keeps its place and the mesh stays a disk; the report gives the deviation from
the full-resolution surface. The stage, in order:

- the crown's rings, too fine around for the library, are thinned first (`crown`);
- a library pass, fast-simplification or pymeshlab, both quadric edge collapse keeping every
  boundary vertex (`libraries`); from `two_cores.FROM_FACES` faces on, on two parts at once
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
full-resolution mesh, and `finish` likewise (SPEC §4); the nearest-vertex grid the
coarse levels' deviation starts from is `grid`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.closest import closest
from hairgen.decimate import deviation, two_cores
from hairgen.decimate.boundary import boundary_report, coarsen_boundary, require_boundary_kept
from hairgen.decimate.crown import crown_vertex, keep_pole, thin_crown
from hairgen.decimate.libraries import fast_simplification_pass, pymeshlab_pass
from hairgen.decimate.meshes import Decimated, Full, boundary_loop, prepare
from hairgen.decimate.orientation import inverted
from hairgen.decimate.transfer import surface_parameters, unfold
from hairgen.errors import BuildError
from hairgen.mesh import Mesh, disk_words, is_disk, topology, vertex_normals

# Above target by more than this after the boundary pass: a second library pass.
_FACE_TOLERANCE = 0.01
_MAX_PASSES = 4
# The report's `unfold` where nothing was transferred (the full mesh's own (u, v) do not fold).
_NOTHING_FOLDED = {"folded_faces": 0, "vertices_moved": 0, "max_move_m": 0.0, "relax_rounds": 0,
                   "unresolved": 0}


def decimate(mesh: Mesh, cfg, shape, rng: np.random.Generator, *, parallel: bool = True
             ) -> tuple[Mesh, dict]:
    """`simplify` then `finish`, for a caller with nothing to start between them."""
    _, simplified = simplify(mesh, cfg, rng, parallel=parallel)
    return finish(simplified, shape, rng)


@dataclass
class Simplified:
    """What `simplify` leaves to `finish`: the full-resolution reference, the decimated mesh and
    its smooth normals, the report so far and what the work-arounds did, and the helper process
    (open until `finish` closes it). Where the full mesh already fitted the budget, `done` is
    the stage's result and the rest is unused."""

    full: Full
    method: str
    report: dict
    done: Mesh | None = None
    dec: Decimated | None = None
    normals: np.ndarray | None = None
    helper: two_cores.Helper | None = None
    passes: int = 0
    pole: str = "none"
    crown_removed: int = 0
    boundary_removed: int = 0
    disk_checked: bool = False  # `_require_disk` passed: `finish` need not check it again


def simplify(mesh: Mesh, cfg, rng: np.random.Generator, *, parallel: bool = True
             ) -> tuple[Mesh, Simplified]:
    """Decimate `mesh` (the welded disk, design frame) to `cfg.faces_for(len(mesh.faces))` faces
    (a LOD chain's LOD0), up to the final geometry, falling back where the method cannot keep
    the disk.

    The config's method first (`_simplify_once`); where it fails (BuildError) or leaves what
    `finish` would refuse (not a disk, faces turned inward), the fallbacks of `_attempts`: the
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
        return _simplify_once(mesh, once, rng, parallel=parallel)

    return _keeping_the_disk(_attempts(cfg.method, target, len(mesh.faces)), attempt)


def _attempts(method: str, target: int, n_faces: int) -> list[tuple[str, int]]:
    """The fallbacks in order: `method` at `target`, the other library at it, then both at
    twice the faces, four times, ..., and at last ("none") the welded mesh itself."""
    other = "pymeshlab" if method == "fast-simplification" else "fast-simplification"
    attempts = [(method, target), (other, target)]
    while attempts[-1][1] < n_faces:
        step = min(2 * attempts[-1][1], n_faces)
        attempts += [(method, step), (other, step)] if step < n_faces else [("none", step)]
    return attempts


def _keeping_the_disk(attempts, attempt, first_error: str | None = None
                      ) -> tuple[Mesh, Simplified]:
    """The first of `attempts` ((method, faces) for `attempt`) whose mesh is a disk facing
    outward, its report's `fallback` saying which it was and why the first failed (absent
    where the first attempt made it and no `first_error` came before)."""
    for method, faces in attempts:
        try:
            geometry, simplified = attempt(method, faces)
            _require_disk(simplified)
        except BuildError as exc:
            first_error = first_error or str(exc)
            continue
        if first_error is not None:
            simplified.report.update(method=attempts[0][0], target_faces=int(attempts[0][1]),
                                     fallback={"method": method, "target_faces": int(faces),
                                               "reason": first_error})
        return geometry, simplified
    # not reached: the last attempt keeps the welded mesh, which is a disk
    raise BuildError(f"decimate: {first_error}")


def _require_disk(s: Simplified) -> None:
    """What `finish` requires of the decimated mesh, checked where a fallback can still follow:
    one disk (SPEC §3), no face turned inward. Closes the helper where it fails."""
    if s.done is not None:
        return
    problem = _disk_problem(s.dec, s.full)
    if problem is not None:
        if s.helper is not None:
            s.helper.close()
        raise BuildError(f"{s.method} {problem}")
    s.disk_checked = True


def _disk_problem(dec: Decimated, full: Full) -> str | None:
    """What keeps `dec` from being one disk facing outward (the words after the method's
    name), or None."""
    stats = topology(Mesh(vertices=dec.points, faces=dec.faces))
    inward = int(np.count_nonzero(inverted(dec.points, dec.faces, dec.owner,
                                           full.reference_normals)))
    if is_disk(stats) and not inward:
        return None
    return f"could not keep the hair one sheet facing outward: {_outward_words(stats, inward)}"


def _outward_words(stats: dict, inward: int) -> str:
    words = [] if is_disk(stats) else [disk_words(stats)]
    return "; ".join(words + ([f"{inward} faces turned inward"] if inward else []))


def _simplify_once(mesh: Mesh, cfg, rng: np.random.Generator, *, parallel: bool = True
                   ) -> tuple[Mesh, Simplified]:
    """Decimate `mesh` (the welded disk, design frame) to `cfg.faces_for(len(mesh.faces))` faces,
    up to the final geometry, by cfg's method alone.

    cfg is `config.Decimate` (method "fast-simplification" or "pymeshlab"); rng breaks ties in
    the boundary pass, and `finish` goes on drawing from it. parallel: a big mesh's two parts
    may be decimated on two cores at once (else one after the other, with the same result: a
    batch that keeps every core busy with its own builds). Returns a Mesh of the result's
    vertices (V', 3) m, faces (F', 3) and smooth normals (what a preview renders; final), and the
    work in progress to hand to `finish`.
    Raises BuildError if the method cannot keep the disk, or the pole a vertex.
    """
    if cfg.method not in ("fast-simplification", "pymeshlab"):
        raise BuildError(f"decimate: unknown method {cfg.method!r}")
    full = Full.of(mesh)
    target = cfg.faces_for(len(mesh.faces))
    if target >= len(mesh.faces):
        return _unchanged(full, mesh, cfg.method, target)
    return _from_full(full, cfg.method, target, rng, parallel)


def _unchanged(full: Full, mesh: Mesh, method: str, target: int) -> tuple[Mesh, Simplified]:
    """Nothing to remove: the full mesh already fits the budget of `target` faces."""
    report = {"method": method, "target_faces": int(target)}
    out = mesh.replace(normals=vertex_normals(mesh.vertices, mesh.faces))
    report.update(faces=len(mesh.faces), vertices=len(mesh.vertices), library_passes=0,
                  pole="kept" if full.part is not None else "none",
                  crown_vertices_removed=0,
                  boundary_vertices_removed=0, collapses_undone=0,
                  boundary_vertices=len(full.loop), boundary_vertices_full=len(full.loop),
                  boundary_drift_m=0.0, boundary_chord_m=0.0, unfold=dict(_NOTHING_FOLDED),
                  **deviation.unchanged(full))
    return out, Simplified(full, method, report, done=out)


def _from_full(full: Full, method: str, target: int, rng: np.random.Generator, parallel: bool
               ) -> tuple[Mesh, Simplified]:
    """`simplify`'s decimation of the full-resolution mesh to `target` faces: (the geometry,
    the work for `finish`)."""
    report = {"method": method, "target_faces": int(target)}
    # Boundary vertices to remove afterwards: as many as a uniform density at the target would
    # drop (the boundary keeps the same share of vertices); each such collapse removes one face.
    n_loop = len(full.loop)
    keep_boundary = max(min(n_loop, 8), round(n_loop * np.sqrt(target / len(full.F))))
    boundary_budget = n_loop - keep_boundary

    run = fast_simplification_pass if method == "fast-simplification" else pymeshlab_pass
    if method == "fast-simplification":
        import fast_simplification  # noqa: F401 -- here, not in a forked helper (two_cores.Helper)
    else:
        import pymeshlab  # noqa: F401
    helper = None
    if len(full.F) >= two_cores.FROM_FACES:
        dec, helper, dropped = two_cores.decimate_in_parts(full, target + boundary_budget,
                                                           target + boundary_budget, run,
                                                           parallel)
    else:
        crown = thin_crown(full, target + boundary_budget)
        dropped = 0 if crown is None else crown.removed
        n_faces = len(full.F) if crown is None else crown.faces
        boundary_budget = min(boundary_budget, max(0, n_faces - target))
        if target + boundary_budget >= n_faces:
            dec = Decimated.identity(prepare(full, crown))
        else:
            dec = run(prepare(full, crown), target + boundary_budget)
    try:
        require_boundary_kept(dec, full.X, full.loop, method)
        dec, removed, passes = _to_budget(full, dec, target, boundary_budget, run, method, rng)
        pole = keep_pole(dec, full)
        normals = vertex_normals(dec.points, dec.faces)
        geometry = Mesh(vertices=dec.points, faces=dec.faces, normals=normals)
    except BaseException:
        if helper is not None:
            helper.close()
        raise
    return geometry, Simplified(full, method, report, dec=dec, normals=normals,
                                helper=helper, passes=passes, pole=pole, crown_removed=dropped,
                                boundary_removed=removed)


def _to_budget(full: Full, dec: Decimated, target: int, boundary_budget: int, run, method: str,
               rng: np.random.Generator) -> tuple[Decimated, int, int]:
    """After the first library pass (its boundary checked): the boundary pass, then more
    library passes while above the budget. Returns the mesh, the boundary vertices removed and
    the library passes made."""
    removed = coarsen_boundary(dec, full, boundary_budget, rng)
    dec = dec.compact()
    passes = 1
    while len(dec.faces) > target * (1.0 + _FACE_TOLERANCE) and passes < _MAX_PASSES:
        # The boundary could not give up all it was meant to (a sliver or a corner in the
        # way), or mending folds put faces back: take the rest from the interior with another
        # pass over the decimated mesh, its boundary kept.
        again = run(dec.prepared(full.normals, full.part is not None), target)
        require_boundary_kept(again, dec.points, boundary_loop(dec.faces, len(dec.points)),
                              method)
        passes += 1
        if len(again.faces) >= len(dec.faces):
            break
        dec = dec.then(again)
    return dec, removed, passes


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
        dec, report, passes, pole, removed = _next_level(previous, target, rng)
    except BuildError:
        # SPEC §4: a level comes from the one before only as long as §3's invariants hold
        try:
            geometry, work = _keeping_the_disk(
                _attempts(method, target, len(full.F)),
                lambda m, faces: _from_full(full, m, faces, rng, parallel) if m != "none"
                else _unchanged(full, Mesh(vertices=full.X, faces=full.F, part=full.part,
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


def _next_level(previous: Simplified, target: int, rng: np.random.Generator):
    """`simplify_next`'s decimation: (the level, its report so far, library passes, how the
    pole was kept, boundary vertices removed)."""
    full, method = previous.full, previous.method
    run = fast_simplification_pass if method == "fast-simplification" else pymeshlab_pass
    dec = previous.dec if previous.dec is not None else Decimated.identity(prepare(full, None))
    report = {"method": method, "target_faces": int(target), "decimated_from": "previous"}
    loop = boundary_loop(dec.faces, len(dec.points))
    keep_boundary = max(min(len(full.loop), 8),
                        round(len(full.loop) * np.sqrt(target / len(full.F))))
    boundary_budget = max(0, min(len(loop) - keep_boundary, len(dec.faces) - target))
    prep = dec.prepared(full.normals, full.part is not None)
    first = Decimated.identity(prep) if target >= len(dec.faces) \
        else run(prep, target + boundary_budget)
    require_boundary_kept(first, dec.points, loop, method)
    # `then` makes new arrays: the boundary pass and the pole below write only this level's.
    dec = dec.then(first)
    dec = Decimated(dec.points.copy(), dec.faces.copy(), dec.orig, dec.owner, dec.undone)
    dec, removed, passes = _to_budget(full, dec, target, boundary_budget, run, method, rng)
    return dec, report, passes, keep_pole(dec, full), removed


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
        unfolded = dict(_NOTHING_FOLDED)
        if part is not None:
            part, u, v, unfolded = unfold(P, G, part, u, v, crown_vertex(dec, full), shape)
        out = Mesh(vertices=P, faces=G, normals=s.normals, part=part, u=u, v=v)
        # `simplify` checked its mesh (`_require_disk`); a level `simplify_next` made from the
        # one before is checked here
        problem = None if s.disk_checked else _disk_problem(dec, full)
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
