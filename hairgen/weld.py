"""Close the displaced surfaces into one disk (SPEC §3): the joint, the meridian and the pole.

The displaced rims do not coincide (dPdv, the waves' phase and the sway differ between the cap's
rim and the back's top), so the joint ring is one set of shared vertices whose displacement is the
mean of both sides, and within `seam.blend` (a fraction of v on each side) each side's
displacement eases into that value with the C¹ weight w(t) = 1 − (3t² − 2t³), t = distance/blend.
At the joint w = 1 and w' = 0, so the displacement's v-derivative vanishes from both sides: no
step, no crease. The pole is one vertex carrying the mean of its ring's limit, eased in the same
way so the crown shows no spike. The meridian u = 0 ≡ u = 1 is one column of vertices. The
correction at a point is `shell.welded` (and `shell.ease`, `shell.rim_target`), the evaluation
the bake shares; here it runs on the grid's rings.

Vertex layout (S segments, C cap rings, B back rings, h = S/2):
    0                                   the pole
    1 + (i − 1)·S + j                   cap ring i = 1..C, u = j/S, j < S (ring C is the rim)
    1 + C·S + (k − 1)·(h + 1) + j       back row k = 1..B, u = j/S, j <= h (row 0 is the joint)
"""

from __future__ import annotations

import numpy as np

from hairgen import shell
from hairgen.displace import Field
from hairgen.mesh import BACK, CAP, Mesh, vertex_normals
from hairgen.surfaces import Grid


def ease(distance: np.ndarray, blend: float) -> np.ndarray:
    """C¹ blend weight (`shell.ease`): 1 at distance 0, 0 from distance `blend` on; 1 only at 0
    when blend = 0."""
    with np.errstate(over="ignore"):  # a blend of 1e-320 overflows the quotient: t = 1
        return np.asarray(shell.ease(np.asarray(distance, float), blend), float)


def weld(grid: Grid, field: Field, seam) -> tuple[Mesh, dict]:
    """One welded Mesh (design frame, with part/u/v and smooth normals) and the weld report.

    seam is `config.Seam`. Report: gap_m, the largest raw mismatch of the two displaced rims
    (metres), and the counts of shared joint, meridian and pole vertices.
    """
    c, s = len(grid.cap_v), len(grid.cap_u)
    h = s // 2
    b = len(grid.back_v) - 1
    blend = seam.blend
    d_cap, d_back = field.cap, field.back

    rim, top = d_cap[-1, : h + 1], d_back[0]
    gap = float(np.max(np.linalg.norm(rim - top, axis=-1)))
    joint = 0.5 * (rim + top)

    # The cap's target along its whole rim: the shared value on the joint, on the open front
    # the rim's own displacement with the two end corrections (`shell.rim_target`).
    target = d_cap[-1].copy()
    target[: h + 1] = joint
    reach = np.ones(s)
    u_front = grid.cap_u[h + 1:, None]
    with np.errstate(over="ignore"):
        target[h + 1:], front = shell.rim_target(d_cap[-1, h + 1:], joint[h] - d_cap[-1, h],
                                                 joint[0] - d_cap[-1, 0], u_front, blend)
    reach[h + 1:] = front[:, 0]

    w_cap = ease(1.0 - grid.cap_v, blend)[:, None, None] * reach[None, :, None]
    w_pole = ease(grid.cap_v, blend)[:, None, None]
    pole = field.crown.mean(axis=0)
    # P + D is the welded point where both weights are 0: only the rings in a band are eased
    cap_points = grid.cap.P + d_cap
    for i in np.flatnonzero((w_cap.max(axis=(1, 2)) > 0) | (w_pole[:, 0, 0] > 0)):
        cap_points[i] = shell.welded(grid.cap.P[i], d_cap[i], w_cap[i], target, w_pole[i], pole)
    # the joint's vertices are one shared value each, exactly (and the pole, below)
    cap_points[-1, : h + 1] = grid.cap.P[-1, : h + 1] + joint
    back_points = grid.back.P[1:] + d_back[1:]
    w_back = ease(grid.back_v[1:], blend)
    for k in np.flatnonzero(w_back > 0):
        back_points[k] = shell.welded(grid.back.P[k + 1], d_back[k + 1], w_back[k], joint, 0.0,
                                      0.0)

    vertices = np.concatenate([
        (grid.crown.P[0] + pole)[None],  # the crown (0, 0, C) of SPEC §1
        cap_points.reshape(-1, 3),
        back_points.reshape(-1, 3),
    ])
    part = np.concatenate([np.full(1 + c * s, CAP, np.int8), np.full(b * (h + 1), BACK, np.int8)])
    u = np.concatenate([[0.0], np.tile(grid.cap_u, c), np.tile(grid.back_u, b)])
    v = np.concatenate([[0.0], np.repeat(grid.cap_v, s), np.repeat(grid.back_v[1:], h + 1)])
    faces = grid_faces(s, c, b)
    mesh = Mesh(vertices=vertices, faces=faces, normals=vertex_normals(vertices, faces),
                part=part, u=u, v=v)
    return mesh, {"gap_m": gap, "joint_vertices": h + 1, "meridian_vertices": c,
                  "pole_vertices": 1}


def grid_faces(s: int, c: int, b: int) -> np.ndarray:
    """(F, 3) int64 faces of the welded grid, wound so that (B − A) × (C − A) faces outward.

    Outward is dPdv × dPdu on both surfaces, so each quad with corners a = (i, j), b = (i + 1, j),
    c = (i + 1, j + 1), d = (i, j + 1) (i along v, j along u) is split into (a, b, d) and
    (b, c, d): the v step before the u step. F = S + 2·S·(C − 1) + S·B, in the order pole fan,
    cap quads ring by ring, back quads row by row.
    """
    h = s // 2
    faces = np.empty((s + 2 * s * (c - 1) + 2 * h * b, 3), np.int64)
    j = np.arange(s)
    jn = (j + 1) % s  # the meridian wraps: column S is column 0
    faces[:s, 0] = 0
    faces[:s, 1] = 1 + j
    faces[:s, 2] = 1 + jn

    def quads(out, a, b_, c_, d):
        q = out.reshape(a.shape + (2, 3))
        q[..., 0, 0], q[..., 0, 1], q[..., 0, 2] = a, b_, d
        q[..., 1, 0], q[..., 1, 1], q[..., 1, 2] = b_, c_, d

    ring = 1 + np.arange(c - 1)[:, None] * s  # first index of cap rings 1..C-1
    quads(faces[s: s + 2 * s * (c - 1)], ring + j, ring + s + j, ring + s + jn, ring + jn)

    # back row k = 0 is the cap's rim (ring C, its first h + 1 vertices); rows 1..B follow the cap
    rim = 1 + (c - 1) * s
    row = np.concatenate([[rim], 1 + c * s + np.arange(b) * (h + 1)])[:, None]
    jb = np.arange(h)
    quads(faces[s + 2 * s * (c - 1):], row[:-1] + jb, row[1:] + jb, row[1:] + jb + 1,
          row[:-1] + jb + 1)
    return faces
