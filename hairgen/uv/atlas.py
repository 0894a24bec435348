"""The `xatlas` method (SPEC §5): xatlas computes and packs its own charts.

xatlas segments and parameterizes the **undisplaced** base shape (each vertex projected onto
its part's ellipsoid or back, same faces), so charts follow the smooth shell, not the noise;
its face-varying result is used for our welded vertices. xatlas runs in a child process
(`atlas_worker`), since it can crash or hang on some inputs: a crash or a hang is a
BuildError, never a dead interpreter. What the child leaves flipped, `repair_uv` unfolds.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

from hairgen.chart import Chart, interior_vertices, repair_chart
from hairgen.errors import BuildError
from hairgen.mesh import CAP, Mesh, face_normals
from hairgen.processes import Child, module_argv, signal_name
from hairgen.surfaces import back_of, back_scale

# The child process's module (run with `python -m`).
WORKER = "hairgen.uv.atlas_worker"

# Test hook (tests/uv/test_atlas.py only): when this environment variable is "segv" the xatlas child
# kills itself with SIGSEGV, when "hang" it sleeps past any timeout, before doing any work. It
# exists so the crash isolation can be tested against a real dying process; nothing else sets it.
XATLAS_FAULT_ENV = "HAIRGEN_UV_XATLAS_FAULT"

# xatlas's time grows faster than linearly with the faces; the limit only has to tell a hang
# from slow work.
XATLAS_TIMEOUT_BASE_S = 120.0
XATLAS_TIMEOUT_PER_FACE_S = 2e-3


def base_positions(mesh: Mesh, shape) -> np.ndarray:
    """(V, 3) metres: each vertex moved to the closest point of the undisplaced shell of its part
    (SPEC §1): on the paper's sphere and cylinder radially (from the centre, from the axis); on
    the widened shapes by `_closest_points`. This is the smooth shape xatlas segments.

    The closest point rather than cap(u, v) / back(u, v): a decimated vertex carries u, v
    transferred from the full mesh, and where the displacement moves points along the surface
    (the flow and sway terms) a thin decimated triangle can come out folded in (u, v), and
    xatlas cuts the shell into many more charts around such folds. The projection removes the
    displacement along the normal (waves, locks, noise) and keeps the smooth tangential part,
    so it cannot fold a triangle that was not folded.
    """
    x = mesh.vertices
    r = shape.radius
    c = shape.cap
    if not (c.width == c.depth == c.height == 1.0 and shape.back.tip_scale == 1.0):
        return _closest_points(x, mesh.part == CAP, shape)
    on_cap = r * x / np.maximum(np.linalg.norm(x, axis=1), 1e-300)[:, None]
    rho = np.maximum(np.hypot(x[:, 0], x[:, 1]), 1e-300)
    on_back = np.column_stack([r * x[:, 0] / rho, r * x[:, 1] / rho, x[:, 2]])
    return np.where((mesh.part == CAP)[:, None], on_cap, on_back)


def _closest_points(x: np.ndarray, on_cap: np.ndarray, shape, rounds: int = 60) -> np.ndarray:
    """(V, 3) closest points of the widened shell to x (V, 3): the cap's half-ellipsoid where
    on_cap (V,) holds, the flared back elsewhere.

    A point moved along a ray onto the shell (`_onto_shell`: from the centre on the cap, from
    the axis at its own height on the back) is not the closest one where the normal is off the
    ray, by up to half a centimetre on an elliptic cap displaced by centimetres: enough to fold
    xatlas's charts. The closest point p has x − p along N(p), so p = onto(x − ((x − p)·N(p))·N(p))
    is iterated from the ray's point; it contracts (by ~0.2-0.3 a round on SPEC §1's shapes
    within the fold check's limits) to 1e-9·R.
    """
    p = _onto_shell(x, on_cap, shape)
    for _ in range(rounds):
        n = _shell_normals(p, on_cap, shape)
        along = np.einsum("ij,ij->i", x - p, n)
        q = _onto_shell(x - along[:, None] * n, on_cap, shape)
        moved = float(np.abs(q - p).max(initial=0.0))
        p = q
        if moved <= 1e-9 * shape.radius:
            break
    return p


def _onto_shell(x: np.ndarray, on_cap: np.ndarray, shape) -> np.ndarray:
    """x moved onto the ellipsoid along the ray from its centre (cap), or onto the back's
    ellipse of its height along the ray from the axis (back; the height clipped to the back)."""
    c, r = shape.cap, shape.radius
    axes = np.array([c.width, c.depth, c.height]) * r
    cap = x / np.maximum(np.linalg.norm(x / axes, axis=1), 1e-300)[:, None]
    scale, _ = back_scale(np.clip(-x[:, 2] / shape.height, 0.0, 1.0), shape.back.tip_scale)
    rho = np.maximum(np.hypot(x[:, 0] / axes[0], x[:, 1] / axes[1]) / scale, 1e-300)
    back = np.column_stack([x[:, 0] / rho, x[:, 1] / rho, x[:, 2]])
    return np.where(on_cap[:, None], cap, back)


def _shell_normals(p: np.ndarray, on_cap: np.ndarray, shape) -> np.ndarray:
    """(V, 3) unit outward normals of the shell at its points p: the ellipsoid's gradient on the
    cap, the back's N (SPEC §1) at the azimuth and height of p."""
    c, r = shape.cap, shape.radius
    axes = np.array([c.width, c.depth, c.height]) * r
    grad = p / axes**2
    cap = grad / np.linalg.norm(grad, axis=1, keepdims=True)
    u = np.arctan2(p[:, 1] / axes[1], p[:, 0] / axes[0]) / (2.0 * np.pi)
    back = back_of(shape, u, np.clip(-p[:, 2] / shape.height, 0.0, 1.0)).N
    return np.where(on_cap[:, None], cap, back)


def xatlas_uv(positions: np.ndarray, faces: np.ndarray, cfg, timeout_s: float | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """uv (T, 2), uv_faces (F, 3) from xatlas run on (positions, faces) in a child process, which
    gets timeout_s seconds (default: XATLAS_TIMEOUT_BASE_S + XATLAS_TIMEOUT_PER_FACE_S a face).

    The shell is scaled to a mean face area of 1 first: xatlas's tolerances are absolute, and on
    a hair-sized shell (faces of a few mm²) they break smooth regions into hundreds of charts.
    The atlas is then scaled uniformly into [p, 1 − p]², p = padding/resolution; it was packed
    at resolution − 2·padding texels, so the gaps between charts keep at least `padding` texels.
    """
    if timeout_s is None:
        timeout_s = XATLAS_TIMEOUT_BASE_S + XATLAS_TIMEOUT_PER_FACE_S * len(faces)
    area = 0.5 * np.linalg.norm(face_normals(positions, faces), axis=1)
    scale = 1.0 / np.sqrt(max(float(area.mean()), 1e-300))
    centred = (positions - positions.mean(axis=0)) * scale
    inner = cfg.resolution - 2 * cfg.padding
    with tempfile.TemporaryDirectory(prefix="hairgen-xatlas-") as folder:
        np.savez(os.path.join(folder, "in.npz"), positions=centred.astype(np.float32),
                 faces=faces.astype(np.uint32), inner=inner, padding=cfg.padding)
        # The job goes in a file, so that no write to a child that hangs can block; the
        # answer comes over the connection, which the timeout bounds.
        with Child(module_argv(WORKER, folder, XATLAS_FAULT_ENV)) as child:
            try:
                out = child.receive(timeout_s)
            except TimeoutError:
                raise BuildError(f"uv: xatlas timed out after {timeout_s:g} s "
                                 f"({len(faces)} faces); uv.method: flow unwraps the hair in a "
                                 f"fraction of that") from None
            except (EOFError, OSError):
                code = child.wait(5.0)
                if code is not None and code < 0:
                    raise BuildError(f"uv: xatlas crashed (signal {-code}, {signal_name(-code)})"
                                     f" on {len(faces)} faces; uv.method: flow does without it"
                                     ) from None
                last = child.last_line() or "?"
                hint = ("; raise uv.resolution or lower uv.padding" if "no single atlas" in last
                        else "; uv.method: flow does without it")
                raise BuildError(f"uv: xatlas failed (exit status {code}): {last}{hint}") from None
    vmapping, indices = out["vmapping"].astype(np.int64), out["indices"].astype(np.int64)
    raw, size = out["raw"], out["size"]
    if indices.shape != faces.shape or not np.array_equal(vmapping[indices], faces):
        raise BuildError("uv: xatlas changed the faces (dropped or reordered some)")
    fit = inner / float(max(size.max(), 1))
    uv = (cfg.padding + raw * fit) / cfg.resolution
    np.clip(uv, 0.0, 1.0, out=uv)
    return uv, indices


def repair_uv(uv: np.ndarray, uv_faces: np.ndarray, mesh: Mesh, resolution: int
               ) -> tuple[np.ndarray, dict]:
    """Unfold flipped triangles of a face-varying atlas (xatlas's) by `repair_chart` on its UV
    vertices, the charts' outlines fixed (so packing and padding stay); (uv, counts)."""
    where = np.empty(len(uv), np.int64)
    where[uv_faces.ravel()] = mesh.faces.ravel()  # each UV vertex's mesh vertex

    def corners(xy, rows):
        return xy[uv_faces[rows]], np.zeros(len(rows), bool)

    chart = Chart(uv, uv_faces, None, mesh.vertices[where], corners)
    bad = chart.bad(uv)
    if bad.any():
        chart.free = interior_vertices(uv_faces, len(uv))
    out, report = repair_chart(chart, bad)
    report["max_move_texels"] = round(report.pop("max_move") * resolution, 4)
    return out, report