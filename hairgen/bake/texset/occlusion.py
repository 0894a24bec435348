"""The occlusion map (SPEC §10): ambient occlusion of the displaced surface, linear 8-bit,
horizon-based on the exact surface at the texels of the flow chart.

The ambient occlusion of a point X with unit normal n is the cosine-weighted share of the
hemisphere over n that the surface leaves open:

    A(X) = (1/π) ∫ V(ω) (n·ω) dω = (1/2π) ∫₀²ᵖ cos² e(φ) dφ

for a surface that is a height field over X's tangent plane (no overhangs: the budget keeps
the displaced shell from folding, SPEC §8), e(φ) the elevation of the horizon in the direction
φ (≥ 0; a horizon below the tangent plane leaves the whole slice open). Here e(φ) is found
on the chart: the texels hold the exact displaced surface X* and its unit normal n* (`Texels`,
`bake.surface`), the chart's rows and columns follow the strands and run across them (SPEC
§5), so the texels along a ray of the texel grid from X's texel are points of the surface
along a direction from X. In each of DIRECTIONS (the grid's axes and diagonals) the horizon
is the largest sin² e = ((Y − X)·n)² / |Y − X|² over the texels Y at STEPS distances (a
geometric series from 1 texel to the radius ρ = RADIUS·R, R the shape's radius) with
(Y − X)·n > 0, and

    texel = round(255 · (1 − (1/8) Σ_φ max sin² e(φ)))

The grooves between the locks and the troughs of the waves, whose sides rise over them, come
out darker, and so would any concave fold of a fitted shell within ρ.

Convergence: the result is a quadrature of the integral in φ (8 nodes) and a sampling of the
horizon along each ray (STEPS points); both only miss occluders, so each refinement can only
darken. Against 32 directions with every texel up to ρ, at 256² on default.yaml's look, the map
differs by 0.6 of 255 on the mean, 5 at the 99th percentile and 10 at most, the most where a
ray between the grid's directions would climb a wave trough's steep side (tests/bake/
test_texset.py holds it under 2 and 16). Where texels lie closer than LATTICE_M (2048² on
default.yaml's shape: every third texel) the horizons are found on the lattice of every q-th
texel, in steps of the lattice, and blended bilinearly to the texels between: against every
texel's own, 0.4 of 255 on the mean, 3 at the 99th percentile, 31 at most, where a narrow dark
line falls between the lattice's texels (a few hundred of 1.6 million); a fifth of the work
at q = 3, a ninth of the nodes.
Occluders farther than ρ are not seen (the shell's large-scale shape is convex), nor those
across a cut of the chart, beyond its edge or in the other chart of `packed`: a ray stops at
the first texel outside the level's chart and at one whose point lies farther than twice the
chart's distance (a texel across a gap). The outside of the shell is what the map holds: the
inside, seen through the open front and under the hanging back, shares its texels.

`horizons` is the compiled pass (parallel over blocks of texels), `horizons_reference` its plain
numpy twin (the same operations in the same order, so equal to rounding); `occlusion_texels`
the map's texels from the surface at every texel, `lattice_occlusion` the same from the
surface at the lattice's texels and the few others it reads (`ray_texels`).
"""

from __future__ import annotations

import numpy as np

from hairgen.bake.raster import TEXEL_ID
from hairgen.jit import Kernel, prange

# the rays of the texel grid (row, column): its axes and diagonals
DIRECTIONS = np.array([[0, 1], [1, 1], [1, 0], [1, -1], [0, -1], [-1, -1], [-1, 0], [-1, 1]],
                      np.int64)
STEPS = 10
RADIUS = 0.5
# the horizons are found on a lattice of texels about this far apart (metres), and blended
# between: finer than the shipped looks' finest relief (their noise's last octave, ~3 mm)
LATTICE_M = 0.001
# a ray stops at a texel whose point is farther than this many times the chart's distance
GAP = 2.0


def steps_of(radius_texels: float) -> np.ndarray:
    """(≤ STEPS,) int64 distances in texels along a ray: a geometric series from 1 to the radius
    (at least 1), rounded, each once."""
    top = max(float(radius_texels), 1.0)
    series = np.rint(top ** (np.arange(STEPS) / (STEPS - 1))).astype(np.int64)
    return np.unique(np.maximum(series, 1))


def _horizon_kernel(points, normals, inside, index, steps, directions, texel_m, out):
    """out[index[i]] = 1 − (1/D) Σ_φ max sin² e(φ) at texel index[i] of a grid (module
    docstring): points, normals (N², 3), inside (N, N) bool, texel_m the grid's metres per
    step; steps (k,) along each of the D directions (d, 2)."""
    n = inside.shape[0]
    m = index.shape[0]
    for block in prange((m + 255) // 256):
        for i in range(block * 256, min(m, (block + 1) * 256)):
            t = index[i]
            r, c = t // n, t % n
            px, py, pz = points[t, 0], points[t, 1], points[t, 2]
            nx, ny, nz = normals[t, 0], normals[t, 1], normals[t, 2]
            total = 0.0
            for d in range(directions.shape[0]):
                dr, dc = directions[d, 0], directions[d, 1]
                reach = GAP * texel_m * np.sqrt(dr * dr + dc * dc)
                best = 0.0
                for k in range(steps.shape[0]):
                    rr, cc = r + dr * steps[k], c + dc * steps[k]
                    if rr < 0 or rr >= n or cc < 0 or cc >= n or not inside[rr, cc]:
                        break
                    q = rr * n + cc
                    x, y, z = points[q, 0] - px, points[q, 1] - py, points[q, 2] - pz
                    length2 = (x * x + y * y) + z * z
                    far = reach * steps[k]
                    if length2 > far * far:
                        break
                    rise = (x * nx + y * ny) + z * nz
                    if rise > 0.0 and rise * rise > best * length2:
                        best = rise * rise / length2
                total += best
            out[t] = 1.0 - total / directions.shape[0]


def _blend_kernel(index, n, q, node_inside, node_ao, out, direct):
    """out[index[i]] = the texel (uint8) of the bilinear blend of node_ao (N²) over the nodes
    (every q-th texel of each row and column) round texel index[i] that are inside (their
    weights renormalised); direct[i] = True where none with a weight is (out left unset)."""
    big = node_inside.shape[0]
    for i in prange(index.shape[0]):
        t = index[i]
        r, c = t // n, t % n
        i0, j0 = r // q, c // q
        fr, fc = (r - i0 * q) / q, (c - j0 * q) / q
        total = weight = 0.0
        for a in range(2):
            for b in range(2):
                ii, jj = i0 + a, j0 + b
                w = (fr if a else 1.0 - fr) * (fc if b else 1.0 - fc)
                if w > 0.0 and ii < big and jj < big and node_inside[ii, jj]:
                    total += w * node_ao[ii * big + jj]
                    weight += w
        if weight > 0.0:
            out[t] = np.uint8(np.floor(255.0 * (total / weight) + 0.5))
        else:
            direct[i] = True


_horizon = Kernel(_horizon_kernel, parallel=True, nogil=True)
_blend = Kernel(_blend_kernel, parallel=True, nogil=True)


def spacing(texel_m: float) -> int:
    """q: the lattice's step in texels, LATTICE_M or the texel if larger."""
    return max(1, int(round(LATTICE_M / texel_m)))


def horizons(points: np.ndarray, normals: np.ndarray, inside: np.ndarray, index: np.ndarray,
             radius_texels: float, texel_m: float, out: np.ndarray) -> None:
    """out[index] = 1 − (1/8) Σ_φ max sin² e(φ) at the texels of flat index (m,) of a grid
    inside (N, N), by the compiled pass (`horizons_reference` is its numpy twin): points,
    normals (N², 3); radius_texels ρ in grid steps, texel_m the grid's metres per step."""
    _horizon(points, normals, np.ascontiguousarray(inside), np.ascontiguousarray(index, TEXEL_ID),
             steps_of(radius_texels), DIRECTIONS, float(texel_m), out)


def occlusion_texels(points: np.ndarray, normals: np.ndarray, inside: np.ndarray,
                     index: np.ndarray, radius_m: float, texel_m: float, out: np.ndarray
                     ) -> None:
    """Write the occlusion texels (uint8) of flat index (m,) into out (n²,): points, normals
    (n², 3) the surface at every texel of the chart inside (n, n); radius_m ρ, texel_m the
    chart's metres per texel. The horizons are found on the lattice of every q-th texel
    (`spacing`) and blended bilinearly to the texels between (module docstring); a texel with
    no lattice node inside round it gets its own."""
    n = inside.shape[0]
    q = spacing(texel_m)

    def lattice(a):
        return a if q == 1 else np.ascontiguousarray(a.reshape(n, n, 3)[::q, ::q])

    lattice_occlusion(lattice(points).reshape(-1, 3), lattice(normals).reshape(-1, 3), inside,
                      index, radius_m, texel_m, out, lambda ids: (points[ids], normals[ids]))


def lattice_occlusion(points: np.ndarray, normals: np.ndarray, inside: np.ndarray,
                      index: np.ndarray, radius_m: float, texel_m: float, out: np.ndarray,
                      surface_at) -> None:
    """`occlusion_texels` from the surface at the lattice's texels: points, normals (N², 3),
    N = ⌈n/q⌉, those of row i·q and column j·q at i·N + j (q = `spacing`(texel_m)), and
    surface_at(ids) -> (points, normals) (len(ids), 3) at any texels of flat ids (those on
    the rays of a texel with no lattice node round it: a few)."""
    n = inside.shape[0]
    q = spacing(texel_m)
    index = np.ascontiguousarray(index, TEXEL_ID)
    ao = np.empty(n * n)  # written at the texels that get their own horizons only
    if q == 1:
        horizons(points, normals, inside, index, radius_m / texel_m, texel_m, ao)
        out[index] = np.floor(255.0 * ao[index] + 0.5).astype(np.uint8)
        return
    node_inside = np.ascontiguousarray(inside[::q, ::q])
    big = node_inside.shape[0]
    node_ao = np.empty(big * big)
    nodes = np.flatnonzero(node_inside).astype(TEXEL_ID)
    horizons(points, normals, node_inside, nodes, radius_m / (q * texel_m), q * texel_m,
             node_ao)
    direct = np.zeros(len(index), bool)
    _blend(index, n, q, node_inside, node_ao, out, direct)
    if direct.any():
        own = index[direct]
        radius = radius_m / texel_m
        ids = ray_texels(own, inside, steps_of(radius))
        # a grid's arrays of which only the rays' texels are written and read (the pages of
        # the rest are never touched)
        grid_points, grid_normals = np.empty((n * n, 3)), np.empty((n * n, 3))
        grid_points[ids], grid_normals[ids] = surface_at(ids)
        horizons(grid_points, grid_normals, inside, own, radius, texel_m, ao)
        out[own] = np.floor(255.0 * ao[own] + 0.5).astype(np.uint8)


def ray_texels(index: np.ndarray, inside: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """(k,) TEXEL_ID, ascending: the texels of flat index (m,) and every texel inside (n, n)
    at `steps` along a ray of DIRECTIONS from one of them: all the horizons there read."""
    n = inside.shape[0]
    r, c = np.divmod(np.asarray(index, np.int64), n)
    found = [np.asarray(index, np.int64)]
    for dr, dc in DIRECTIONS:
        rr, cc = r[:, None] + dr * steps, c[:, None] + dc * steps
        on = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
        ids = rr[on] * n + cc[on]
        found.append(ids[inside.reshape(-1)[ids]])
    return np.unique(np.concatenate(found)).astype(TEXEL_ID)


def horizons_reference(points: np.ndarray, normals: np.ndarray, inside: np.ndarray,
                       index: np.ndarray, radius_texels: float, texel_m: float,
                       directions: np.ndarray = DIRECTIONS, steps: np.ndarray | None = None
                       ) -> np.ndarray:
    """1 − (1/D) Σ_φ max sin² e(φ) (m,) at the texels of flat index (m,) of a grid, by numpy
    over all of them at once (`_horizon_kernel`'s formula); directions (d, 2) and steps (k,)
    other than the map's give the refined estimates the module docstring compares with."""
    n = inside.shape[0]
    steps = steps_of(radius_texels) if steps is None else np.asarray(steps, np.int64)
    index = np.asarray(index, np.int64)
    r, c = index // n, index % n
    p, nrm = points[index], normals[index]
    total = np.zeros(len(index))
    for dr, dc in directions:
        reach = GAP * texel_m * np.sqrt(dr * dr + dc * dc)
        best = np.zeros(len(index))
        going = np.ones(len(index), bool)
        for k in steps:
            rr, cc = r + dr * k, c + dc * k
            going &= (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
            q = np.where(going, rr * n + cc, 0)
            going &= inside.reshape(-1)[q]
            d = points[np.where(going, q, index)] - p  # 0 where the ray has stopped
            length2 = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2]
            going &= length2 <= (reach * k) ** 2
            rise = (d[:, 0] * nrm[:, 0] + d[:, 1] * nrm[:, 1]) + d[:, 2] * nrm[:, 2]
            higher = going & (rise > 0) & (rise * rise > best * length2)
            best = np.where(higher, rise * rise / np.where(higher, length2, 1.0), best)
        total += best
    return 1.0 - total / len(directions)


def warm() -> None:
    """Compile (or load) the lattice's kernels, which a small warm-up build's coarse texels do
    not reach (`hairgen warm`): a rippled plane of texels a third of LATTICE_M apart."""
    n, texel_m = 12, LATTICE_M / 3
    r, c = np.mgrid[0:n, 0:n]
    points = np.stack([c * texel_m, r * texel_m, 1e-4 * np.sin(c)], axis=-1).reshape(-1, 3)
    normals = np.zeros((n * n, 3))
    normals[:, 2] = 1.0
    inside = np.ones((n, n), bool)
    inside[5, 5] = False
    index = np.flatnonzero(inside).astype(TEXEL_ID)
    occlusion_texels(points, normals, inside, index, 4 * texel_m, texel_m,
                     np.zeros(n * n, np.uint8))
