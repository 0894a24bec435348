"""The full-resolution displaced and welded surface (SPEC §1-§3) at any (part, u, v), exactly:
the function the pipeline samples on its grid, not the sampled mesh.

`Surface(...)` holds a config's shape, displacement (with the noise's per-octave offsets, drawn
as `displace.displace` draws them) and weld; `Surface.at(part, u, v)` returns points and unit
normals, design frame. One compiled kernel (`hairgen.jit.Kernel`, parallel over points)
evaluates `hairgen.shell`, the pointwise SPEC §1-§3 that `surfaces`, `displace` and `weld`
evaluate on their grid, so at the grid's (u, v) it gives the welded vertices to rounding
(tests/bake/test_bake.py holds it to 1e-12 m):

    cap   X = P + D + w_j(v)·reach(u)·(target(u) − D) + w_p(v)·(pole − D)
    back  X = P + D + w_j(v)·(joint(u) − D)

with D the paper's displacement (SPEC §2), joint(u) = ½(D_cap(u, 1) + D_back(u, 0)), target and
reach the weld's (the joint on u ≤ ½, the rim's own displacement plus the two end corrections
fading out over blend/4 on the open front), w the weld's C¹ ease and pole the mean of the
sampled crown ring's displacement (the weld's value, so it depends on sampling.segments).

The normal is the unit X_v × X_u (outward, as dPdv × dPdu is, SPEC §1), the partials taken by
forward differences of the analytic X with the step h = 2⁻²⁶ in u and v (backward in v where
v + h passes a part's end: the joint, the tips). Accuracy: a forward difference errs by
h/2·|X''| (truncation) and about ε·|X|/h (rounding). The most curved term of the shipped looks
is a lock of 64 grooves, X'' ≈ (2π·64)²·α·d ≈ 32 m against |X_u| ≈ 2πR ≈ 0.6 m: a relative
error of the partial of ~4·10⁻⁷, rounding ~5·10⁻⁹, so the normal's direction is right to
~4·10⁻⁷ rad, five orders below the 2° a map is held to (tests/bake/test_bake.py measures < 10⁻³°
against central differences). The noise is C² with bounded second derivatives of smaller size
(its finest octave, 2⁴·freq cycles per R, has 1/16 of the amplitude) and is not differenced
at all: it is evaluated once per point with its analytic gradient and extrapolated to the
other two points, so its share of the partials is exact and the kernel pays one noise
evaluation per point instead of three. It is `noise_gradient.fractal_grad_row`'s, inlined: a
row of texels shares the undisplaced point's z (the cap's c·cos(πv/2), the back's −H·v), so
each octave's lattice cell is folded to its four columns once per row and cell, not per point
(the value and gradient are `noise_gradient.fractal_grad_at`'s to rounding).
Near the crown |X_u| shrinks like v, and so do X_uu and the rounding's share: texel centres
keep v > 10⁻⁴.
Forward differences need three evaluations of X per point where central ones need five; the
u-dependent terms (and the joint's displacement, noise included) are computed once per column
of a texel grid (`at_columns`), the v-dependent ones once per row.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen import noise, noise_gradient
from hairgen.bake.raster import TEXEL_ID
from hairgen.displace import displacement
from hairgen.jit import Kernel, prange, read_only
from hairgen.noise import fractal_at
from hairgen.noise_gradient import ROW_CACHE, fractal_grad_row
from hairgen.head.conform import Lift, conformed_frame
from hairgen.shell import (LIFTED, TIP_SCALE, back_frame, back_scale, bspline, cap_factors,
                           cap_frame, conformed, constants_of, displaced, ease, lattice_cell,
                           lift, lifted, outward, rim_target, sines, terms, turn, unit, welded)
from hairgen.surfaces import back_of, cap_of

# the differencing step in u and v (a power of two; see the module docstring)
STEP = 2.0 ** -26

# points per task of the parallel loop (each task allocates its scratch once)
_CHUNK = 256


def _vterms(part, v, k, out):
    """out[0:3] the v-dependent factors of the frame at v: sin, cos of πv/2 (cap) or r, r′
    (back; `shell.back_scale`), and v itself."""
    if part == 0:
        out[0], out[1] = cap_factors(v)
    elif k[TIP_SCALE] == 1.0:
        out[0], out[1] = 1.0, 0.0
    else:
        out[0], out[1] = back_scale(v, k[TIP_SCALE])
    out[2] = v


def _frame(part, su, cu, vt, k, coef, lattice):
    """The frame (`shell`) of the cap (part 0) or the back (part 1) from su, cu = `turn(u)` and
    the v factors vt (`_vterms`), conformed to the head where the lift (coef, lattice) moves
    it (`shell.conformed`; lattice[LIFTED] 0: no head)."""
    if part == 0:
        f = cap_frame(su, cu, vt[0], vt[1], k)
    else:
        f = back_frame(su, cu, vt[0], vt[1], vt[2], k)
    if lattice[LIFTED] == 0.0:
        return f
    g, gx, gy, gz = lift(f[0], f[1], f[2], coef, lattice)
    if g == 0.0 and gx == 0.0 and gy == 0.0 and gz == 0.0:
        return f
    return conformed(f, g, gx, gy, gz, lattice)


def _noise_of(f, k, noise_args):
    """noise_1/f at the frame f's undisplaced point, in units of R (SPEC §2); 0 without noise."""
    scales, weights, offsets, mode, amp, perm, gx, gy, gz, hob = noise_args
    if amp == 0.0:
        return 0.0
    r = k[0]
    return fractal_at(f[0] / r, f[1] / r, f[2] / r, scales, weights, offsets, mode, amp, perm,
                      gx, gy, gz, hob)


def _noise_row(f, k, noise_args, cells, out):
    """out[:4] = noise_1/f and its gradient at the frame f's undisplaced point, in units of R
    (`noise_gradient.fractal_grad_row`, on the row's cached lattice cells); untouched without
    noise."""
    if noise_args[4] != 0.0:
        r = k[0]
        scales, weights, offsets, mode, amp, perm, gx, gy, gz, hob = noise_args
        out[0], out[1], out[2], out[3] = fractal_grad_row(
            f[0] / r, f[1] / r, f[2] / r, scales, weights, offsets, mode, amp, perm, gx, gy, gz,
            hob, cells)


def _columns_kernel(cols_u, k, alpha, flow, waves, locks, sway, noise_args, blend, ends, step,
                    coef, lattice, table):
    """The u-dependent part of the weld per column u (and u + step): table[c, j] = su, cu,
    locks(u), the cap's target (3), its reach, the back's joint (3); j = 0 at u, 1 at u + step
    (mod 1: a cap's meridian is shared; the back's formulas simply continue)."""
    swayed = sway.shape[0] > 0
    for c in prange(cols_u.shape[0]):
        vt = np.empty(3)
        for j in range(2):
            u = cols_u[c] + j * step
            su, cu = turn(u)
            lock = sines(locks, u)
            _vterms(0, 1.0, k, vt)
            f = _frame(0, su, cu, vt, k, coef, lattice)
            rim = displaced(f, sines(waves, 1.0) + lock, sines(sway, 1.0),
                            _noise_of(f, k, noise_args), alpha, flow, swayed)
            _vterms(1, 0.0, k, vt)
            f = _frame(1, su, cu, vt, k, coef, lattice)
            top = displaced(f, sines(waves, 0.0) + lock, sines(sway, 0.0),
                            _noise_of(f, k, noise_args), alpha, flow, swayed)
            row = table[c, j]
            row[0], row[1], row[2] = su, cu, lock
            # joint(u) = ½(D_cap(u, 1) + D_back(u, 0)): the cap's target on u <= ½
            um = u % 1.0
            row[6] = 1.0
            for i in range(3):
                row[7 + i] = 0.5 * (rim[i] + top[i])
                row[3 + i] = row[7 + i]
                if um > 0.5:
                    row[3 + i], row[6] = rim_target(rim[i], ends[0, i], ends[1, i], um, blend)


def _welded(part, table, c, at, vt, along_v, sway_v, k, alpha, flow, swayed, noise0, p0, blend,
            pole, coef, lattice, x, j):
    """x[j] = the welded point X (module docstring) from its column's table row table[c, at]
    and its v factors vt (`_vterms`), along_v = waves(v), sway_v = sway(v); noise0 (4,) the
    noise and its gradient (per unit of P/R) at the undisplaced point p0 (3,), from which the
    noise here is extrapolated (exact at p0, and its derivative exact in the differences).
    (Indices, not row views: a view of an array the threads share takes an atomic reference
    count, which the threads then contend for.)"""
    v = vt[2]
    f = _frame(part, table[c, at, 0], table[c, at, 1], vt, k, coef, lattice)
    r = k[0]
    noise_value = noise0[0] + (noise0[1] * (f[0] - p0[0]) + noise0[2] * (f[1] - p0[1])
                               + noise0[3] * (f[2] - p0[2])) / r
    d = displaced(f, along_v + table[c, at, 2], sway_v, noise_value, alpha, flow, swayed)
    if part == 0:
        w_joint = ease(1.0 - v, blend) * table[c, at, 6]
        w_pole = ease(v, blend)
        for i in range(3):
            x[j, i] = welded(f[i], d[i], w_joint, table[c, at, 3 + i], w_pole, pole[i])
    else:
        w_joint = ease(v, blend)
        for i in range(3):
            x[j, i] = welded(f[i], d[i], w_joint, table[c, at, 7 + i], 0.0, 0.0)


def _surface_kernel(part, col, v, table, k, alpha, flow, waves, sway, noise_args, blend, pole,
                    step, coef, lattice, rows, point_rows, export, points, normals, depths):
    """points[point_rows[i]] = X(part[i], u, v[i]) with u the column col[i] of `table` (none
    where point_rows[i] < 0), and
    normals[rows[i]] the unit X_v × X_u by forward differences (backward in v past v = 1); see
    the module docstring. export: both in the export frame, (x, y, z) -> (x, z, −y) (SPEC §6),
    else the design frame; points of shape (0, 3): not written. depths[rows[i]] = (X − P)·N,
    the displacement along the undisplaced surface's unit normal N at P (depths of shape (0,):
    not written). The v factors are reused while consecutive points share (part, v), as a row
    of texels does."""
    n = part.shape[0]
    swayed = sway.shape[0] > 0
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        x = np.empty((3, 3))
        vt = np.empty(3)
        vt2 = np.empty(3)
        p0 = np.empty(3)
        noise0 = np.zeros(4)
        # the noise's per-octave cells along the chunk's rows (`noise_gradient.fractal_grad_row`)
        cells = np.full(noise_args[0].shape[0] * ROW_CACHE, np.nan)
        last_part, last_v = -1, -1.0
        along_v = sway_v = along_2 = sway_2 = 0.0
        sign = 1.0
        for i in range(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK)):
            p, vi = part[i], v[i]
            if p != last_part or vi != last_v:
                sign = 1.0 if vi + step <= 1.0 else -1.0
                _vterms(p, vi, k, vt)
                _vterms(p, vi + sign * step, k, vt2)
                along_v, sway_v = sines(waves, vi), sines(sway, vi)
                along_2 = sines(waves, vi + sign * step)
                sway_2 = sines(sway, vi + sign * step)
                last_part, last_v = p, vi
            c = col[i]
            # the noise and its gradient once, at the undisplaced point of (u, v)
            f = _frame(p, table[c, 0, 0], table[c, 0, 1], vt, k, coef, lattice)
            p0[0], p0[1], p0[2] = f[0], f[1], f[2]
            _noise_row(f, k, noise_args, cells, noise0)
            for j in range(3):  # X at (u, v), (u + h, v), (u, v ± h): one call site, inlined
                at, vj = (j, vt) if j < 2 else (0, vt2)
                along, swayed_v = (along_v, sway_v) if j < 2 else (along_2, sway_2)
                _welded(p, table, c, at, vj, along, swayed_v, k, alpha, flow, swayed, noise0, p0,
                        blend, pole, coef, lattice, x, j)
            du0, du1, du2 = x[1, 0] - x[0, 0], x[1, 1] - x[0, 1], x[1, 2] - x[0, 2]
            dv0 = sign * (x[2, 0] - x[0, 0])
            dv1 = sign * (x[2, 1] - x[0, 1])
            dv2 = sign * (x[2, 2] - x[0, 2])
            nx = dv1 * du2 - dv2 * du1
            ny = dv2 * du0 - dv0 * du2
            nz = dv0 * du1 - dv1 * du0
            length = math.sqrt(nx * nx + ny * ny + nz * nz)
            if length > 0.0:
                nx, ny, nz = nx / length, ny / length, nz / length
            else:  # the crown itself, where X_u vanishes: the base surface's normal there
                nx, ny, nz = f[9], f[10], f[11]
            _store(points, normals, rows[i], point_rows[i], export, x[0, 0], x[0, 1],
                   x[0, 2], nx, ny, nz)
            if depths.shape[0]:
                depths[rows[i]] = ((x[0, 0] - p0[0]) * f[9] + (x[0, 1] - p0[1]) * f[10]
                                   + (x[0, 2] - p0[2]) * f[11])


def _points_kernel(part, col, v, table, k, alpha, flow, waves, sway, noise_args, blend, pole,
                   coef, lattice, points):
    """points[i] = X(part[i], u, v[i]) with u the column col[i] of `table`, design frame:
    `_surface_kernel`'s points (the same operations, so the same values) without the normals'
    two further evaluations."""
    n = part.shape[0]
    swayed = sway.shape[0] > 0
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        x = np.empty((1, 3))
        vt = np.empty(3)
        p0 = np.empty(3)
        noise0 = np.zeros(4)
        cells = np.full(noise_args[0].shape[0] * ROW_CACHE, np.nan)
        last_part, last_v = -1, -1.0
        along_v = sway_v = 0.0
        for i in range(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK)):
            p, vi = part[i], v[i]
            if p != last_part or vi != last_v:
                _vterms(p, vi, k, vt)
                along_v, sway_v = sines(waves, vi), sines(sway, vi)
                last_part, last_v = p, vi
            c = col[i]
            f = _frame(p, table[c, 0, 0], table[c, 0, 1], vt, k, coef, lattice)
            p0[0], p0[1], p0[2] = f[0], f[1], f[2]
            _noise_row(f, k, noise_args, cells, noise0)
            _welded(p, table, c, 0, vt, along_v, sway_v, k, alpha, flow, swayed, noise0, p0,
                    blend, pole, coef, lattice, x, 0)
            points[i, 0], points[i, 1], points[i, 2] = x[0, 0], x[0, 1], x[0, 2]


def _store(points, normals, row, point_row, export, x, y, z, nx, ny, nz):
    """points[point_row], normals[row] = (x, y, z), (nx, ny, nz), in the export frame
    (x, z, −y) if export; points of shape (0, 3), or a point_row < 0, are not written."""
    if export:
        y, z, ny, nz = z, -y, nz, -ny
    if points.shape[0] and point_row >= 0:
        points[point_row, 0], points[point_row, 1], points[point_row, 2] = x, y, z
    normals[row, 0], normals[row, 1], normals[row, 2] = nx, ny, nz


_SHELL = (turn, cap_factors, back_scale, cap_frame, back_frame, unit, sines, displaced, ease,
          welded, rim_target)
_LIFT = (bspline, lattice_cell, lift, outward, lifted, conformed)
_HELPERS = (*_SHELL, *_LIFT, _vterms, _frame, _noise_of, *noise.FRACTAL_HELPERS)
_columns = Kernel(_columns_kernel, helpers=_HELPERS, parallel=True, fastmath=False,
                  nogil=True)
_ROW = (_welded, _noise_row, *noise_gradient.GRADIENT_HELPERS)
_kernel = Kernel(_surface_kernel, helpers=(*_HELPERS, *_ROW, _store),
                 inline=(*_SHELL, _vterms, _frame, _welded, _noise_row, _store,
                         *noise_gradient.ROW_INLINE),
                 parallel=True, fastmath=False, nogil=True)
_points = Kernel(_points_kernel, helpers=(*_HELPERS, *_ROW),
                 inline=(*_SHELL, _vterms, _frame, _welded, _noise_row,
                         *noise_gradient.ROW_INLINE),
                 parallel=True, fastmath=False, nogil=True)


class Surface:
    """The displaced, welded surface of a config (SPEC §1-§3), evaluable anywhere.

    shape, displacement, seam, sampling: the config's sections (`config.Shape`, ...); rng: the
    displace stage's generator (`pipeline.stage_rng(seed, "displace")`), from which the noise's
    offsets are drawn as `displace.displace` draws them. Only sampling.segments matters: the
    pole's displacement is the mean over the sampled crown ring, as the weld takes it.
    """

    def __init__(self, shape, displacement_cfg, seam, sampling, rng: np.random.Generator,
                 lift: Lift | None = None):
        cfg = displacement_cfg
        # the head's lift (SPEC §11), or none: lattice[LIFTED] = 0 and the kernels' base shell
        coef, lattice = (np.zeros((4, 4, 4)), np.zeros(9)) if lift is None else (lift.coef,
                                                                                lift.lattice)
        self._lift = (read_only(coef), read_only(lattice))

        def conform(frame):
            return frame if lift is None else conformed_frame(frame, lift)

        self.offsets = noise.octave_offsets(rng, cfg.noise.octaves)
        r = shape.radius
        self._shape = constants_of(shape)
        self._terms = tuple(terms(t) for t in (cfg.waves, cfg.locks, cfg.sway))
        self._noise_args = noise.fractal_args(cfg.noise, self.offsets)
        self._alpha, self._flow, self._blend = float(cfg.alpha), bool(cfg.flow), float(seam.blend)
        # the weld's pole: the mean of the crown ring's displacement, sampled as the grid is
        segments = sampling.segments
        cap_u = np.arange(segments) / segments
        crown = conform(cap_of(shape, cap_u, np.zeros(segments)))
        self.pole = displacement(crown, cap_u, 0.0, cfg, r, self.offsets).mean(axis=0)
        # the front's end corrections joint − D_cap(·, 1) at u = ½ and u = 0, as the weld
        # takes them from its grid (both are grid columns)
        ends = np.array([0.5, 0.0])
        rim = displacement(conform(cap_of(shape, ends, np.ones(2))), ends, 1.0, cfg, r,
                           self.offsets)
        top = displacement(conform(back_of(shape, ends, np.zeros(2))), ends, 0.0, cfg, r,
                           self.offsets)
        self._ends = 0.5 * (rim + top) - rim

    def at(self, part, u, v) -> tuple[np.ndarray, np.ndarray]:
        """(points (n, 3) metres, normals (n, 3) unit) of the surface at part (n,) (`mesh.CAP`
        or `mesh.BACK`), u, v (n,), design frame. u in [0, 1) on the cap, [0, ½] on the back
        (the back's formulas continue a little past its sides); v in [0, 1]."""
        columns, col = np.unique(np.asarray(u, np.float64), return_inverse=True)
        return self.at_columns(part, col.ravel(), v, columns)

    def at_columns(self, part, col, v, columns) -> tuple[np.ndarray, np.ndarray]:
        """`at` for points that share few distinct u: u = columns[col], col (n,) int64 (a
        texel grid's columns); the u-dependent terms are computed once per column."""
        points = np.empty((len(part), 3))
        normals = np.empty((len(part), 3))
        self.into(part, col, v, columns, np.arange(len(part)), points, normals, export=False)
        return points, normals

    def points_at_columns(self, part, col, v, columns) -> np.ndarray:
        """(n, 3) metres, design frame: the points of `at_columns` (the same values), without
        the normals."""
        part = np.ascontiguousarray(part, np.int8)
        col = np.ascontiguousarray(col, TEXEL_ID)
        v = np.ascontiguousarray(v, np.float64)
        points = np.empty((len(part), 3))
        _points(part, col, v, self.column_table(columns), self._shape, self._alpha,
                self._flow, self._terms[0], self._terms[2], self._noise_args, self._blend,
                self.pole, *self._lift, points)
        return points

    def column_table(self, columns) -> np.ndarray:
        """(len(columns), 2, 10) the u-dependent terms of each column (`_columns_kernel`)."""
        columns = np.array(columns, np.float64)
        table = np.empty((len(columns), 2, 10))
        _columns(columns, self._shape, self._alpha, self._flow, *self._terms,
                 self._noise_args, self._blend, self._ends, STEP, *self._lift, table)
        return table

    def into(self, part, col, v, columns, rows, points: np.ndarray | None,
             normals: np.ndarray, export: bool = True, depths: np.ndarray | None = None,
             point_rows: np.ndarray | None = None, table: np.ndarray | None = None) -> None:
        """`at_columns` written in place: points[rows], normals[rows] (points None: not
        computed into anything), in the export frame (SPEC §6) unless export is False. A
        caller that keeps the surface at a whole texel grid gives its arrays and the texels'
        rows, and no (m, 3) arrays are made and copied. depths: where given, depths[rows] =
        (X − P)·N, the displacement along the undisplaced unit normal (metres). point_rows:
        where given (m,), the points go to points[point_rows] instead (none where < 0), a
        caller keeping them at a part of the texels only. table: `column_table(columns)`,
        where made already (a caller computing a grid a block of texels at a time)."""
        part = np.ascontiguousarray(part, np.int8)
        col = np.ascontiguousarray(col, TEXEL_ID)
        v = np.array(v, np.float64)
        rows = np.ascontiguousarray(rows, TEXEL_ID)
        table = self.column_table(columns) if table is None else table
        _kernel(part, col, v, table, self._shape, self._alpha, self._flow, self._terms[0],
                self._terms[2], self._noise_args, self._blend, self.pole, STEP, *self._lift,
                rows, rows if point_rows is None else np.ascontiguousarray(point_rows, TEXEL_ID),
                bool(export),
                np.empty((0, 3)) if points is None else points, normals,
                np.empty(0) if depths is None else depths)
