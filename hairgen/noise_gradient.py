"""The gradient of RenderMan noise() and of the 1/f sums (SPEC §2) with respect to the point, for
the bake's normals (`bake.surface`): the noise's share of the surface's partials is taken from
it exactly instead of by differences.

Helpers of compiled kernels (`hairgen.jit.Kernel`), plain Python here: `fractal_grad_at` at any
point, `fractal_grad_row` for points that share z (a row of texels) through a per-octave cache
of the lattice cell's columns. Both give `noise.fractal_at`'s value to rounding.
"""

from __future__ import annotations

import numpy as np

from hairgen.noise import MODE_SIGNED, MODE_TURBULENCE


def noise_grad_at(x, y, z, perm, gx, gy, gz, half_over_bound):
    """(noise(), ∂/∂x, ∂/∂y, ∂/∂z) at one finite lattice point (x, y, z): noise() written as
    Σ_c w_c·(g_c·(p − c)) over the cell's eight corners c, w_c the products of the fades
    (1 − f or f per axis), differentiated: ∂/∂x = Σ_c (w_c·g_c,x + ∂w_c/∂x·(g_c·(p − c))),
    fade′(t) = 30t²(t − 1)². The value equals `noise.noise_at`'s to rounding (its nested
    lerps sum the same terms in another order). Corners hash as there:
    perm[perm[perm[i + ox] + j + oy] + k + oz] & 15."""
    cx, cy, cz = np.floor(x), np.floor(y), np.floor(z)
    tx, ty, tz = x - cx, y - cy, z - cz
    ix = np.uint64(cx - 256.0 * np.floor(cx * 0.00390625))     # cell mod 256, exact
    iy = np.uint64(cy - 256.0 * np.floor(cy * 0.00390625))
    iz = np.uint64(cz - 256.0 * np.floor(cz * 0.00390625))
    fx = tx * tx * tx * (tx * (tx * 6.0 - 15.0) + 10.0)
    fy = ty * ty * ty * (ty * (ty * 6.0 - 15.0) + 10.0)
    fz = tz * tz * tz * (tz * (tz * 6.0 - 15.0) + 10.0)
    dfx = 30.0 * tx * tx * (tx - 1.0) * (tx - 1.0)
    dfy = 30.0 * ty * ty * (ty - 1.0) * (ty - 1.0)
    dfz = 30.0 * tz * tz * (tz - 1.0) * (tz - 1.0)
    value = nx = ny = nz = 0.0
    for corner in range(8):
        ox, oy, oz = corner & 1, (corner >> 1) & 1, (corner >> 2) & 1
        h = np.uint64(perm[np.uint64(perm[np.uint64(perm[ix + np.uint64(ox)]) + iy
                                          + np.uint64(oy)]) + iz + np.uint64(oz)]) & np.uint64(15)
        dot = gx[h] * (tx - ox) + gy[h] * (ty - oy) + gz[h] * (tz - oz)
        wx, sx = (fx, dfx) if ox else (1.0 - fx, -dfx)
        wy, sy = (fy, dfy) if oy else (1.0 - fy, -dfy)
        wz, sz = (fz, dfz) if oz else (1.0 - fz, -dfz)
        w = wx * wy * wz
        value += w * dot
        nx += w * gx[h] + sx * wy * wz * dot
        ny += w * gy[h] + wx * sy * wz * dot
        nz += w * gz[h] + wx * wy * sz * dot
    return (0.5 + value * half_over_bound, nx * half_over_bound, ny * half_over_bound,
            nz * half_over_bound)


def add_octave(total, dx, dy, dz, v, vx, vy, vz, scale, weight, mode):
    """(total, dx, dy, dz) with one octave's noise v and gradient (vx, vy, vz) at scale added:
    weight·g(v) and weight·g′(v)·scale·gradient, g the mode's shaping (v; 2v − 1 signed;
    |2v − 1| turbulence, whose kink, where 2v − 1 = 0, has measure 0)."""
    k = 1.0
    if mode == MODE_TURBULENCE:
        k = 2.0 if v >= 0.5 else -2.0
        v = abs(2.0 * v - 1.0)
    elif mode == MODE_SIGNED:
        k = 2.0
        v = 2.0 * v - 1.0
    k *= scale * weight
    return total + v * weight, dx + k * vx, dy + k * vy, dz + k * vz


def fractal_grad_at(px, py, pz, scales, weights, offsets, mode, amp, perm, gx, gy, gz,
                     half_over_bound):
    """(`noise.fractal_at`, and its gradient with respect to p) at one finite point p."""
    total = dx = dy = dz = 0.0
    for o in range(scales.shape[0]):
        s = scales[o]
        v, vx, vy, vz = noise_grad_at(px * s + offsets[o, 0], py * s + offsets[o, 1],
                                       pz * s + offsets[o, 2], perm, gx, gy, gz,
                                       half_over_bound)
        total, dx, dy, dz = add_octave(total, dx, dy, dz, v, vx, vy, vz, s, weights[o], mode)
    return amp * total, amp * dx, amp * dy, amp * dz


# Points that share z -- a row of a texel grid on the hair, whose z is the row's (the cap's
# c·cos(πv/2), the back's −H·v) -- see noise() as a function of x and y only: in a cell, each
# column (ox, oy) of its corners has its two corners (oz = 0, 1) folded into six numbers, which
# the row's points in that cell share (`row_columns`). An octave's row of the cache holds the
# cell's x and y and the point's z, then column j = ox + 2·oy's six numbers from COLUMN[j];
# offsets are uint64, as the noise's indices are (no wraparound tests in the hot loop).
ROW_CACHE = 3 + 4 * 6
CELL_X, CELL_Y, CELL_Z = np.uint64(0), np.uint64(1), np.uint64(2)
COLUMN = tuple(np.uint64(3 + 6 * j) for j in range(4))


def row_columns(cx, cy, z, perm, gx, gy, gz, cache, o):
    """The octave's row of the cache from cache[o] on, for the cell (cx, cy, floor z) at z: per
    column, with g0 and g1 its corners' gradients at oz = 0 and 1, tz = z − floor z, w =
    fade(tz) and s = fade′(tz), the value's E = Ax·(tx − ox) + Ay·(ty − oy) + C (Σ over oz of
    the fade's weight times g·(t − corner)) and its derivative in tz,
    Z = Bx·(tx − ox) + By·(ty − oy) + Cz:

        Ax = (1 − w)·g0x + w·g1x      Bx = s·(g1x − g0x)
        Ay = (1 − w)·g0y + w·g1y      By = s·(g1y − g0y)
        C  = (1 − w)·g0z·tz + w·g1z·(tz − 1)
        Cz = (1 − w)·g0z + w·g1z + s·(g1z·(tz − 1) − g0z·tz)

    Corners hash as in `noise_grad_at`."""
    cz = np.floor(z)
    tz = z - cz
    ix = np.uint64(cx - 256.0 * np.floor(cx * 0.00390625))     # cell mod 256, exact
    iy = np.uint64(cy - 256.0 * np.floor(cy * 0.00390625))
    iz = np.uint64(cz - 256.0 * np.floor(cz * 0.00390625))
    w = tz * tz * tz * (tz * (tz * 6.0 - 15.0) + 10.0)
    s = 30.0 * tz * tz * (tz - 1.0) * (tz - 1.0)
    cache[o + CELL_X], cache[o + CELL_Y], cache[o + CELL_Z] = cx, cy, z
    for j in range(4):
        ox, oy = np.uint64(j & 1), np.uint64(j >> 1)
        bottom = np.uint64(perm[np.uint64(perm[ix + ox]) + iy + oy]) + iz
        h0 = np.uint64(perm[bottom]) & np.uint64(15)
        h1 = np.uint64(perm[bottom + np.uint64(1)]) & np.uint64(15)
        at = o + COLUMN[j]
        cache[at] = (1.0 - w) * gx[h0] + w * gx[h1]
        cache[at + np.uint64(1)] = (1.0 - w) * gy[h0] + w * gy[h1]
        cache[at + np.uint64(2)] = (1.0 - w) * gz[h0] * tz + w * gz[h1] * (tz - 1.0)
        cache[at + np.uint64(3)] = s * (gx[h1] - gx[h0])
        cache[at + np.uint64(4)] = s * (gy[h1] - gy[h0])
        cache[at + np.uint64(5)] = ((1.0 - w) * gz[h0] + w * gz[h1]
                                    + s * (gz[h1] * (tz - 1.0) - gz[h0] * tz))


def column_of(cache, at, dx, dy):
    """(E, Z, Ax, Ay) of the column whose six numbers start at cache[at] (`row_columns`), at
    dx = tx − ox, dy = ty − oy."""
    ax, ay = cache[at], cache[at + np.uint64(1)]
    e = ax * dx + ay * dy + cache[at + np.uint64(2)]
    z = cache[at + np.uint64(3)] * dx + cache[at + np.uint64(4)] * dy + cache[at + np.uint64(5)]
    return e, z, ax, ay


def noise_grad_row(x, y, z, perm, gx, gy, gz, half_over_bound, cache, o):
    """`noise_grad_at` (x, y, z) through the octave's row of the cache from cache[o] on
    (`row_columns`, made anew where the cell's x or y or the point's z is not the last
    point's): the same noise and gradient to rounding (the same terms, summed in another
    order), a third of the arithmetic for the points after a row's first in each cell. The
    columns' E, Ax, Ay and Z interpolated bilinearly in fx = fade(tx), fy = fade(ty):

        noise = lerp(E), ∂/∂x = lerp(Ax) + fade′(tx)·lerp_y(E(1, ·) − E(0, ·)),
        ∂/∂y = lerp(Ay) + fade′(ty)·lerp_x(E(·, 1) − E(·, 0)), ∂/∂z = lerp(Z)"""
    cx, cy = np.floor(x), np.floor(y)
    if cx != cache[o + CELL_X] or cy != cache[o + CELL_Y] or z != cache[o + CELL_Z]:
        row_columns(cx, cy, z, perm, gx, gy, gz, cache, o)
    tx, ty = x - cx, y - cy
    ux, uy = tx - 1.0, ty - 1.0
    fx = tx * tx * tx * (tx * (tx * 6.0 - 15.0) + 10.0)
    fy = ty * ty * ty * (ty * (ty * 6.0 - 15.0) + 10.0)
    sx = 30.0 * tx * tx * ux * ux
    sy = 30.0 * ty * ty * uy * uy
    e0, z0, ax0, ay0 = column_of(cache, o + COLUMN[0], tx, ty)
    e1, z1, ax1, ay1 = column_of(cache, o + COLUMN[1], ux, ty)
    e2, z2, ax2, ay2 = column_of(cache, o + COLUMN[2], tx, uy)
    e3, z3, ax3, ay3 = column_of(cache, o + COLUMN[3], ux, uy)
    d10, d32 = e1 - e0, e3 - e2                      # along x, at oy = 0 and 1
    a0, a1 = e0 + fx * d10, e2 + fx * d32
    value = a0 + fy * (a1 - a0)
    p0, p1 = ax0 + fx * (ax1 - ax0), ax2 + fx * (ax3 - ax2)
    q0, q1 = ay0 + fx * (ay1 - ay0), ay2 + fx * (ay3 - ay2)
    r0, r1 = z0 + fx * (z1 - z0), z2 + fx * (z3 - z2)
    dx = p0 + fy * (p1 - p0) + sx * (d10 + fy * (d32 - d10))
    dy = q0 + fy * (q1 - q0) + sy * (a1 - a0)
    dz = r0 + fy * (r1 - r0)
    return (0.5 + value * half_over_bound, dx * half_over_bound, dy * half_over_bound,
            dz * half_over_bound)


def fractal_grad_row(px, py, pz, scales, weights, offsets, mode, amp, perm, gx, gy, gz,
                      half_over_bound, cache):
    """`fractal_grad_at` for points that share pz, one after another (a row of texels), by
    `noise_grad_row` per octave: cache (octaves · ROW_CACHE,) float64, octave o's row from
    o · ROW_CACHE on, NaN before the first point (or any: it is only ever a cache)."""
    total = dx = dy = dz = 0.0
    for o in range(scales.shape[0]):
        s = scales[o]
        v, vx, vy, vz = noise_grad_row(px * s + offsets[o, 0], py * s + offsets[o, 1],
                                        pz * s + offsets[o, 2], perm, gx, gy, gz,
                                        half_over_bound, cache, np.uint64(o * ROW_CACHE))
        total, dx, dy, dz = add_octave(total, dx, dy, dz, v, vx, vy, vz, s, weights[o], mode)
    return amp * total, amp * dx, amp * dy, amp * dz


# the helpers of the kernels that need the noise's gradient, at any points or along rows that
# share z (hairgen.jit.Kernel's helpers)
GRADIENT_HELPERS = (fractal_grad_at, noise_grad_at, add_octave, fractal_grad_row, noise_grad_row,
                    row_columns, column_of)
# what a kernel inlines of them for the row's points (`bake.surface`: faster inlined than called)
ROW_INLINE = (fractal_grad_row, noise_grad_row, column_of, add_octave)
