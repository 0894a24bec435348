"""The decimation's work in progress (`Simplified`) and how it is made: the full-resolution
mesh decimated to a face budget by a library pass, the boundary pass and more library passes
(`simplify_once`, `from_full`, `next_level`), falling back to the other library and to larger
budgets where a method cannot keep the disk (`fallbacks`, `keeping_the_disk`). The package's
`simplify`, `simplify_next` and `finish` are built on these (SPEC §4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.decimate import deviation, two_cores
from hairgen.decimate.boundary import coarsen_boundary, require_boundary_kept
from hairgen.decimate.crown import keep_pole, thin_crown
from hairgen.decimate.libraries import fast_simplification_pass, pymeshlab_pass
from hairgen.decimate.meshes import Decimated, Full, boundary_loop, prepare
from hairgen.decimate.orientation import inverted
from hairgen.errors import BuildError
from hairgen.mesh import Mesh, disk_words, is_disk, topology, vertex_normals

# Above target by more than this after the boundary pass: a second library pass.
FACE_TOLERANCE = 0.01
MAX_PASSES = 4
# The report's `unfold` where nothing was transferred (the full mesh's own (u, v) do not fold).
NOTHING_FOLDED = {"folded_faces": 0, "vertices_moved": 0, "max_move_m": 0.0, "relax_rounds": 0,
                  "unresolved": 0}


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
    disk_checked: bool = False  # `require_disk` passed: `finish` need not check it again


def fallbacks(method: str, target: int, n_faces: int) -> list[tuple[str, int]]:
    """The fallbacks in order: `method` at `target`, the other library at it, then both at
    twice the faces, four times, ..., and at last ("none") the welded mesh itself."""
    other = "pymeshlab" if method == "fast-simplification" else "fast-simplification"
    attempts = [(method, target), (other, target)]
    while attempts[-1][1] < n_faces:
        step = min(2 * attempts[-1][1], n_faces)
        attempts += [(method, step), (other, step)] if step < n_faces else [("none", step)]
    return attempts


def keeping_the_disk(attempts, attempt, first_error: str | None = None
                      ) -> tuple[Mesh, Simplified]:
    """The first of `attempts` ((method, faces) for `attempt`) whose mesh is a disk facing
    outward, its report's `fallback` saying which it was and why the first failed (absent
    where the first attempt made it and no `first_error` came before)."""
    for method, faces in attempts:
        try:
            geometry, simplified = attempt(method, faces)
            require_disk(simplified)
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


def require_disk(s: Simplified) -> None:
    """What `finish` requires of the decimated mesh, checked where a fallback can still follow:
    one disk (SPEC §3), no face turned inward. Closes the helper where it fails."""
    if s.done is not None:
        return
    problem = disk_problem(s.dec, s.full)
    if problem is not None:
        if s.helper is not None:
            s.helper.close()
        raise BuildError(f"{s.method} {problem}")
    s.disk_checked = True


def disk_problem(dec: Decimated, full: Full) -> str | None:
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


def simplify_once(mesh: Mesh, cfg, rng: np.random.Generator, *, parallel: bool = True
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
        return unchanged(full, mesh, cfg.method, target)
    return from_full(full, cfg.method, target, rng, parallel)


def unchanged(full: Full, mesh: Mesh, method: str, target: int) -> tuple[Mesh, Simplified]:
    """Nothing to remove: the full mesh already fits the budget of `target` faces."""
    report = {"method": method, "target_faces": int(target)}
    out = mesh.replace(normals=vertex_normals(mesh.vertices, mesh.faces))
    report.update(faces=len(mesh.faces), vertices=len(mesh.vertices), library_passes=0,
                  pole="kept" if full.part is not None else "none",
                  crown_vertices_removed=0,
                  boundary_vertices_removed=0, collapses_undone=0,
                  boundary_vertices=len(full.loop), boundary_vertices_full=len(full.loop),
                  boundary_drift_m=0.0, boundary_chord_m=0.0, unfold=dict(NOTHING_FOLDED),
                  **deviation.unchanged(full))
    return out, Simplified(full, method, report, done=out)


def from_full(full: Full, method: str, target: int, rng: np.random.Generator, parallel: bool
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
        dec, removed, passes = to_budget(full, dec, target, boundary_budget, run, method, rng)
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


def to_budget(full: Full, dec: Decimated, target: int, boundary_budget: int, run, method: str,
               rng: np.random.Generator) -> tuple[Decimated, int, int]:
    """After the first library pass (its boundary checked): the boundary pass, then more
    library passes while above the budget. Returns the mesh, the boundary vertices removed and
    the library passes made."""
    removed = coarsen_boundary(dec, full, boundary_budget, rng)
    dec = dec.compact()
    passes = 1
    while len(dec.faces) > target * (1.0 + FACE_TOLERANCE) and passes < MAX_PASSES:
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


def next_level(previous: Simplified, target: int, rng: np.random.Generator):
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
    dec, removed, passes = to_budget(full, dec, target, boundary_budget, run, method, rng)
    return dec, report, passes, keep_pole(dec, full), removed
