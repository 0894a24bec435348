"""(part, u, v) carried to the decimated vertices from their closest points on the
full-resolution surface: the flow UVs (SPEC §5) are made from them."""

from __future__ import annotations

import numpy as np

from hairgen.closest import Projection
from hairgen.decimate.meshes import Full
from hairgen.mesh import BACK, CAP


def surface_parameters(full: Full, proj: Projection):
    """part (n,) int8, u (n,), v (n,) at each closest point (None where the mesh has none).

    Conventions of mesh.py: joint vertices are CAP with v = 1, the pole's u is 0. u is
    interpolated unwrapped across the cap's u = 0/1 meridian, and a triangle at the pole takes
    u from its other corners (the pole has none)."""
    if full.part is None:
        return None, None, None
    tri = full.F[proj.face]
    w = proj.bary
    cp = full.part[tri]
    cu, cv = full.u[tri].copy(), full.v[tri].copy()
    back = (cp == BACK).any(axis=1)
    pole = (cp == CAP) & (cv == 0) & ~back[:, None]
    # On a back triangle the joint corners (CAP, v = 1) are the back's v = 0.
    cv[back[:, None] & (cp == CAP)] = 0.0
    spread = np.where(pole, -np.inf, cu).max(axis=1) - np.where(pole, np.inf, cu).min(axis=1)
    wrap = ~back & (spread > 0.5)
    cu[wrap[:, None] & (cu < 0.5)] += 1.0
    wu = np.where(pole, 0.0, w)
    total = wu.sum(axis=1)
    u = np.where(total > 0, (wu * cu).sum(axis=1) / np.where(total > 0, total, 1.0), 0.0)
    v = np.clip((w * cv).sum(axis=1), 0.0, 1.0)
    part = np.where(back, BACK, CAP).astype(np.int8)
    joint = back & (v <= 0.0)
    part[joint] = CAP
    v[joint] = 1.0
    cap = part == CAP
    u[cap] = np.mod(u[cap], 1.0)
    u[~cap] = np.clip(u[~cap], 0.0, 0.5)
    u[cap & (v <= 0.0)] = 0.0
    return part, u, v
