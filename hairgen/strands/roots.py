"""The strands' roots (SPEC §12): `count` points spread evenly by area over the scalp, the cap's
undisplaced surface moved inward by `thickness` (on a fitted head, the (u, v) placed here are
carried in along the shell's normal onto the head's scalp by `strands.head`).

A fixed sequence, not a draw of `count` points: point n is the n-th of Roberts' R2 sequence on
the unit square (a low-discrepancy sequence whose every prefix is itself well spread), rotated
by an offset from the seed (Cranley–Patterson), so a larger `count` keeps every root of a
smaller one where it was. The square goes to the disk by Shirley and Chiu's concentric map and
the disk to the scalp by its area: the angle by the share of the scalp's area at azimuths below
u, the radius squared by the share of the area at (u, v' < v) along that azimuth. Both maps
keep area, so the roots are as evenly spread by area as the sequence is on the square; both
keep neighbourhoods round to within a small factor (the concentric map's, and the disk's rim
becoming the scalp's equator), so there are no clusters and no gaps.
"""

from __future__ import annotations

import zlib

import numpy as np

from hairgen import shell

# Roberts' R2: the powers of 1/g, g the plastic number (the root of x³ = x + 1)
PLASTIC = 1.324717957244746
R2 = np.array([1.0 / PLASTIC, 1.0 / PLASTIC ** 2])
# The scalp's area tabulated on a (u, v) grid of this many intervals, inverted per column
COLUMNS, ROWS, LEVELS = 256, 256, 1024
# Roots keep off the crown's exact pole, where the azimuth u means nothing
POLE_V = 1e-4


def sequence(count: int, seed: int) -> np.ndarray:
    """(count, 2) points of the unit square: R2 rotated by the seed's offset."""
    key = zlib.crc32(b"strands roots")
    offset = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,))).random(2)
    n = np.arange(1, count + 1, dtype=np.float64)[:, None]
    return np.mod(offset + n * R2, 1.0)


def concentric_disk(square: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ρ² (n,) in [0, 1], angle share (n,) in [0, 1)) of square points (n, 2) by Shirley and
    Chiu's area-keeping concentric map of [−1, 1]² onto the unit disk."""
    a, b = 2.0 * square[:, 0] - 1.0, 2.0 * square[:, 1] - 1.0
    wide = np.abs(a) > np.abs(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(wide, a, b)
        phi = np.where(wide, 0.25 * np.pi * (b / a), 0.5 * np.pi - 0.25 * np.pi * (a / b))
    phi = np.where(r == 0.0, 0.0, phi)
    angle = np.mod(np.arctan2(r * np.sin(phi), r * np.cos(phi)) / shell.TAU, 1.0)
    return r * r, angle


def scalp(shape, thickness: float, u, v) -> tuple[np.ndarray, np.ndarray]:
    """(points (..., 3), unit normals (..., 3)) of the scalp at the cap's (u, v): the cap's
    point moved inward by `thickness` along its normal (SPEC §12), design frame, metres."""
    k = shell.constants_of(shape)
    f = shell.cap_frame(*shell.turn(np.asarray(u, float)), *shell.cap_factors(np.asarray(v, float)),
                        k)
    shape_ = np.broadcast_shapes(np.shape(u), np.shape(v))
    p = np.stack([np.broadcast_to(f[i], shape_) for i in range(3)], axis=-1)
    n = np.stack([np.broadcast_to(f[9 + i], shape_) for i in range(3)], axis=-1)
    return p - thickness * n, n


class ScalpArea:
    """The scalp's area tabulated on a (u, v) grid and inverted: `place` takes disk points to
    (u, v) so that equal disk areas are equal scalp areas."""

    def __init__(self, shape, thickness: float):
        u = np.linspace(0.0, 1.0, COLUMNS + 1)
        v = np.linspace(0.0, 1.0, ROWS + 1)
        q, _ = scalp(shape, thickness, u[None, :], v[:, None])
        # the area element |Q_u × Q_v| of the moved surface, by central differences
        qu = np.gradient(q, u, axis=1)
        qv = np.gradient(q, v, axis=0)
        area = np.linalg.norm(np.cross(qu, qv), axis=-1)  # (ROWS + 1, COLUMNS + 1)
        along = np.concatenate([np.zeros((1, COLUMNS + 1)),
                                np.cumsum(0.5 * (area[1:] + area[:-1]) / ROWS, axis=0)])
        column = along[-1]  # area per unit u at each azimuth
        around = np.concatenate([[0.0], np.cumsum(0.5 * (column[1:] + column[:-1]) / COLUMNS)])
        self.u_grid, self.around = u, around / around[-1]
        levels = np.linspace(0.0, 1.0, LEVELS + 1)
        share = along / column[None, :]
        # v at each share of a column's area, per column: (COLUMNS + 1, LEVELS + 1)
        self.v_of = np.stack([np.interp(levels, share[:, j], v) for j in range(COLUMNS + 1)])

    def place(self, rho2: np.ndarray, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u (n,) in [0, 1), v (n,) in (0, 1]) of disk points (ρ², angle share) (n,)."""
        u = np.interp(angle, self.around, self.u_grid)
        c = np.minimum(u * COLUMNS, COLUMNS - 1e-9)
        j = c.astype(np.int64)
        wc = c - j
        r = np.minimum(rho2 * LEVELS, LEVELS - 1e-9)
        k = r.astype(np.int64)
        wr = r - k
        t = self.v_of
        v = ((1 - wc) * ((1 - wr) * t[j, k] + wr * t[j, k + 1])
             + wc * ((1 - wr) * t[j + 1, k] + wr * t[j + 1, k + 1]))
        return np.mod(u, 1.0), np.clip(v, POLE_V, 1.0)


def scalp_roots(shape, thickness: float, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(u (count,), v (count,)) of the roots on the cap's scalp, evenly spread by area; root n
    is the same for every count > n."""
    rho2, angle = concentric_disk(sequence(count, seed))
    return ScalpArea(shape, thickness).place(rho2, angle)


def scalp_mesh(shape, thickness: float, columns: int = 96, rows: int = 32
               ) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3) int64) of the scalp as a closed-round triangle grid of
    `columns` × `rows` cells (u wraps; v from the pole to the rim), facing out: what a card
    must hide where no head is fitted (SPEC §13)."""
    u = np.arange(columns) / columns
    v = np.linspace(0.0, 1.0, rows + 1)
    points, _ = scalp(shape, thickness, u[None, :], v[:, None])
    a = (np.arange(rows)[:, None] * columns + np.arange(columns)[None, :]).ravel()
    b = (np.arange(rows)[:, None] * columns + (np.arange(columns)[None, :] + 1) % columns).ravel()
    c, d = a + columns, b + columns
    faces = np.concatenate([np.stack([a, c, b], axis=1), np.stack([b, c, d], axis=1)])
    return points.reshape(-1, 3), faces.astype(np.int64)
