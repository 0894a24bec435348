"""The deviation report of SPEC §4: how far the decimated surface is from the full-resolution
one, sampled both ways; max and RMS, in metres and as a fraction of the bounding-box diagonal."""

from __future__ import annotations

import numpy as np

from hairgen.closest import Projection, Surface, closest
from hairgen.decimate.meshes import Decimated, Full
from hairgen.mesh import face_normals

SAMPLES = 8192  # per direction, plus every decimated vertex
# Above this many original vertices per decimated point the decimated -> full search starts
# from a k-d tree's nearest vertex: gathering every corner's members costs more.
TREE_FROM_MEMBERS = 64


def _sample_faces(X, F, count, rng):
    """`count` uniform points on uniformly drawn faces: (faces (c,), bary (c, 3), points (c, 3),
    area (c,) of each drawn face, for area-weighting)."""
    f = rng.integers(0, len(F), count)
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    bary = np.stack([1.0 - s, s * (1.0 - r2), s * r2], axis=1)
    tri = X[F[f]]
    area = 0.5 * np.linalg.norm(face_normals(X, F[f]), axis=1)
    return f, bary, np.einsum("ij,ijk->ik", bary, tri), area


def sampled_distances(full: Full, P: np.ndarray, G: np.ndarray, owner: np.ndarray,
                      seed: int) -> dict:
    """Distances sampled between the decimated mesh (P (n, 3), G (m, 3), owner (V,)) and the
    full surface: decimated -> full at points on decimated faces, full -> decimated at points
    on full faces, with the drawn faces' areas. Faces are drawn uniformly (weighting by area
    afterwards gives the RMS over the surface)."""
    rng = np.random.default_rng(seed)
    dec = Decimated(P, G, np.zeros(len(P), np.int64), owner)
    n = SAMPLES
    # decimated -> full, started from the nearest original vertex merged into the face's corners
    # (the corners' own closest points can be many needle-thin crown triangles away); where
    # each corner holds many (a coarse level of a LOD chain), from the nearest of all.
    f, bary, pts, area_d = _sample_faces(P, G, n, rng)
    if len(full.X) > TREE_FROM_MEMBERS * len(P):
        start = full.nearest_vertex(pts)
    else:
        start = dec.nearest_member(full.X, pts, G[f])
    d_dec = closest(full.surface, pts, start).dist
    # full -> decimated, started from the decimated vertex the original one merged into.
    f, bary, pts, area_f = _sample_faces(full.X, full.F, n, rng)
    start = owner[full.F[f, np.argmax(bary, axis=1)]]
    d_full = closest(Surface(P, G), pts, start, rounds=16).dist
    return {"d_dec": d_dec, "area_d": area_d, "d_full": d_full, "area_f": area_f}


def prepare_coarse(full: Full) -> None:
    """Make what `sampled_distances` of a coarse level (of a LOD chain) starts from: the full
    mesh's nearest-vertex grid (`Full.vertex_grid`), ahead of it on the helper's core."""
    full.vertex_grid()


def report(full: Full, proj: Projection, distances: dict) -> dict:
    """The report of SPEC §4: max and RMS of the `sampled_distances` in both directions (plus
    every decimated vertex's distance, proj) in metres and as a fraction of the full mesh's
    bounding-box diagonal."""
    d_dec, area_d, d_full, area_f = (distances[k] for k in ("d_dec", "area_d", "d_full",
                                                            "area_f"))
    diag = full.diagonal

    def rms(d, w):
        return float(np.sqrt(np.sum(w * d * d) / np.sum(w)))

    dmax = float(max(d_dec.max(), d_full.max(), proj.dist.max()))
    drms = float(np.sqrt(0.5 * (rms(d_dec, area_d) ** 2 + rms(d_full, area_f) ** 2)))
    return {
        "deviation_max_m": dmax,
        "deviation_rms_m": drms,
        "deviation_max_fraction": dmax / diag,
        "deviation_rms_fraction": drms / diag,
        "bbox_diagonal_m": diag,
        "deviation_samples": int(len(d_dec) + len(d_full) + len(proj.dist)),
        "deviation_decimated_to_full_max_m": float(max(d_dec.max(), proj.dist.max())),
        "deviation_decimated_to_full_rms_m": rms(d_dec, area_d),
        "deviation_full_to_decimated_max_m": float(d_full.max()),
        "deviation_full_to_decimated_rms_m": rms(d_full, area_f),
    }


def unchanged(full: Full) -> dict:
    """The deviation report of a mesh left as it was."""
    zero = np.zeros(1)
    return report(full, Projection(np.zeros(1, np.int64), np.zeros((1, 3)), zero),
                  {"d_dec": zero, "area_d": np.ones(1), "d_full": zero,
                   "area_f": np.ones(1)}) | {"deviation_samples": 0}
