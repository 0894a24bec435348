"""Texels of the flow chart back to the surface (SPEC §5, §10): the inverse of `uv.flow`.

The flow chart puts the surface point of azimuth u and strand coordinate s (arc length from the
crown as a fraction of the strand) at `uv.FlowLayout.place`(U, s), U = `surfaces.rim_coordinate`(u)
(rebuilt from the uv stage's report by `FlowLayout.of_report`). A texel's centre (column c, row
r, row 0 the image's top, V up) is at x = (c + ½)/n, y = 1 − (r + ½)/n; from it U, s follow by
the layout's affine inverse (`FlowLayout.locate`, which also says which chart of `packed` holds
it), u by inverting the rim's arc length (the identity on a round rim), then the part and v
by inverting the strand's arc length (`surfaces.strand_coordinate`): s up to the cap's share
of the strand is the cap, the rest the back. Where U passes 1 (faces straddling the cut) the cap's u wraps.
"""

from __future__ import annotations

import numpy as np

from hairgen.bake.raster import TEXEL_ID
from hairgen.jit import Kernel
from hairgen.mesh import BACK, CAP
from hairgen.uv.layout import FlowLayout
from hairgen.surfaces import TAU, back_arc, back_scale, cap_arc, rim_length

NEWTON_STEPS = 8


def texel_chart(layout: FlowLayout, shape, resolution: int, index: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the texels of flat index (m,) (row · n + column, row 0 the image's top) lie on the
    surface, by `layout`'s inverse (`FlowLayout.locate`, either chart of `packed`): (part (m,)
    int8, key (m,) int64, v (m,), azimuths (k,)), the texel's azimuth azimuths[key] (not
    wrapped; the cap's is wrapped by the caller). Texels of one column and chart share an
    azimuth, so there are at most two per column: the rim's inverse is taken once for each."""
    return texel_strands(layout, shape, resolution, index)[:4]


def texel_strands(layout: FlowLayout, shape, resolution: int, index: np.ndarray
                  ) -> tuple[np.ndarray, ...]:
    """`texel_chart` and where on its strand each texel lies: (part, key, v, azimuths, s (m,)
    the strand coordinate clipped to [0, 1], tips (k,) where each azimuth's strand ends in s:
    1 where it runs on down the back (u mod 1 in [0, ½]), the cap's share of the strand on
    the open front, whose strands end at the rim)."""
    columns = ChartColumns(layout, shape, resolution, index)
    part, key, v, s = columns.strands(index)
    return part, key, v, columns.azimuths, s, columns.tips


def located_alike(shape) -> bool:
    """Whether `texel_strands` gives a texel the same values whichever texels it is located
    with: not on a flared or narrowed back, whose arc length (`surfaces.back_arc`) is a
    matrix product, whose last bits depend on the rows beside each."""
    return shape.back.tip_scale == 1.0


class ChartColumns:
    """The (column, chart) groups of the texels of flat index (m,) at n = resolution and the
    strand of each (`texel_strands`): azimuths (k,) and tips (k,), found once, so that the
    texels can be located a block at a time (`strands`), each block with the values a call on
    all of them gives (the groups are numbered, and their arc tables made, over all of them)
    where `located_alike`(shape) (`alike`).

    `layout.locate` of the texel centres is taken by its separable halves: once per column and
    row. Texels of one column and chart share an azimuth, so there are at most two per column:
    the rim's inverse is taken once for each."""

    def __init__(self, layout: FlowLayout, shape, resolution: int, index: np.ndarray):
        self.resolution = n = int(resolution)
        self._shape = shape
        self.alike = located_alike(shape)
        centre = (np.arange(n) + 0.5) / n
        U1, U2, self._across = layout.locate_x(centre)
        self._s1, self._s2, self._along = layout.locate_y(1.0 - centre)
        # the groups present, by a table of the 2n possible ones, not a sort; U is the same
        # for every texel of a group (it depends on the column and the chart only)
        present = np.zeros(2 * n, bool)
        _present(np.ascontiguousarray(index, TEXEL_ID), n, self._across, self._along, present)
        self._key = (np.cumsum(present) - 1).astype(TEXEL_ID)
        self.azimuths = rim_azimuth(np.concatenate([U1, U2])[present], shape)
        self.tips = strand_tips(shape, self.azimuths)

    def strands(self, index: np.ndarray) -> tuple[np.ndarray, ...]:
        """(part (m,) int8, key (m,), v (m,), s (m,)) of `texel_strands` for the texels of flat
        index (m,), some of those the columns were found for."""
        n = self.resolution
        index = np.ascontiguousarray(index, TEXEL_ID)
        group, s = np.empty(len(index), TEXEL_ID), np.empty(len(index))
        _groups(index, n, self._across, self._s1, self._s2, self._along, group, s)
        key = self._key[group]
        del group
        part, v = strand_point(self._shape, self.azimuths, s, key)
        return part, key, v, s


def strand_tips(shape, u: np.ndarray) -> np.ndarray:
    """(k,) where the strands at azimuths u (k,) end in the strand coordinate s
    (`texel_strands`)."""
    um = np.mod(np.asarray(u, float), 1.0)
    cap_len = np.broadcast_to(cap_arc(shape, um, np.ones_like(um)), um.shape)
    back_len = (back_arc(shape, um, np.ones_like(um)) if shape.back.tip_scale != 1.0
                else np.full(um.shape, shape.height))
    return np.where(um <= 0.5, 1.0, cap_len / (cap_len + back_len))


def _present_kernel(index, n, across, along, present):
    """present[column + n·(in the second chart)] = True for the texels of flat ids index."""
    for i in range(index.shape[0]):
        row, col = index[i] // n, index[i] % n
        present[col + n * (across[col] and along[row])] = True


def _groups_kernel(index, n, across, s1, s2, along, group, s):
    """Per texel of flat id index[i]: group[i] = column + n·(in the second chart) and s[i] its
    strand coordinate there clipped to [0, 1]."""
    for i in range(index.shape[0]):
        row, col = index[i] // n, index[i] % n
        second = across[col] and along[row]
        group[i] = col + n * second
        s[i] = min(max(s2[row] if second else s1[row], 0.0), 1.0)


def _round_kernel(s, key, cap_len, total, height, part, v):
    """strand_point on the paper's shape (a hemisphere cap, a straight back): v is linear in
    the arc length on each part, arc = s·total[key], the cap up to cap_len[key]."""
    for i in range(s.shape[0]):
        k = key[i]
        arc = s[i] * total[k]
        if arc <= cap_len[k]:
            part[i], v[i] = CAP, min(max(arc / cap_len[k], 0.0), 1.0)
        else:
            part[i], v[i] = BACK, min(max((arc - cap_len[k]) / height, 0.0), 1.0)


_present = Kernel(_present_kernel, nogil=True)
_groups = Kernel(_groups_kernel, nogil=True)
_round = Kernel(_round_kernel, nogil=True)


def rim_azimuth(U: np.ndarray, shape) -> np.ndarray:
    """The azimuth u whose `rim_coordinate` is U (any real U: the coordinate gains 1 a turn)."""
    a, b = shape.cap.width * shape.radius, shape.cap.depth * shape.radius
    if a == b:
        return np.asarray(U, float).copy()
    from hairgen.surfaces import rim_coordinate

    turns = np.floor(U)
    frac = U - turns
    u = frac.copy()
    perimeter = rim_length(shape)
    for _ in range(NEWTON_STEPS):  # the rim's speed is bounded away from 0: Newton converges
        speed = TAU * np.hypot(a * np.sin(TAU * u), b * np.cos(TAU * u)) / perimeter
        u = np.clip(u - (rim_coordinate(u, shape) - frac) / speed, 0.0, 1.0)
    return turns + u


def strand_point(shape, u: np.ndarray, s: np.ndarray, key: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(part (n,) int8, v (n,)) of the points at azimuth u and strand coordinate s (n,) in
    [0, 1]: the inverse of `surfaces.strand_coordinate`. u is the unwrapped azimuth, one per
    point, or with key (n,) one per group of points (k,), point i's being u[key[i]] (the
    texels of a column share theirs).

    The arc lengths of a group's meridian and generator are taken once per group. Off the
    paper's shape (an elliptic cap, a flared back) v inverts an arc length: a table of it per
    group at TABLE_NODES values of v gives each point's first guess by linear interpolation,
    which Newton's method, on the exact arc length, refines in NEWTON_POLISH steps (each
    squares the guess's error of ~1e-5) -- per point, the arc length's quadrature is the cost.
    """
    s = np.asarray(s, float)
    if key is None:
        u, key = np.unique(np.asarray(u, float), return_inverse=True)
        key = key.reshape(s.shape)
    u = np.asarray(u, float)
    a, b, c = (f * shape.radius for f in (shape.cap.width, shape.cap.depth, shape.cap.height))
    h, flared = shape.height, shape.back.tip_scale != 1.0
    um = np.mod(u, 1.0)  # per group
    ones = np.ones_like(um)
    cap_len = np.broadcast_to(cap_arc(shape, um, ones), um.shape)
    back_len = back_arc(shape, um, ones) if flared else np.full(um.shape, h)
    if a == b == c and not flared:  # one compiled pass: the same operations
        part, v = np.empty(s.shape, np.int8), np.empty(s.shape)
        _round(np.ascontiguousarray(s.ravel()), np.ascontiguousarray(key.ravel(), TEXEL_ID),
               np.ascontiguousarray(cap_len), cap_len + back_len, float(h), part.ravel(),
               v.ravel())
        return part, v
    arc = s * (cap_len + back_len)[key]
    on_cap = arc <= cap_len[key]
    part = np.where(on_cap, CAP, BACK).astype(np.int8)
    v = np.empty(s.shape)
    # the cap: arc = cap_arc(v), |dPdv| = (π/2)·√(ρ²cos²(πv/2) + C²sin²(πv/2))
    target, kc = arc[on_cap], key[on_cap]
    if a == b == c:
        v[on_cap] = target / cap_len[kc]
    else:
        rho = np.hypot(a * np.cos(TAU * um), b * np.sin(TAU * um))[kc]
        vc = _first_guess(lambda uu, vv: cap_arc(shape, uu, vv), um, kc, target)
        for _ in range(NEWTON_POLISH):
            speed = 0.5 * np.pi * np.hypot(rho * np.cos(0.5 * np.pi * vc),
                                           c * np.sin(0.5 * np.pi * vc))
            vc = np.clip(vc - (cap_arc(shape, um[kc], vc) - target) / speed, 0.0, 1.0)
        v[on_cap] = vc
    # the back: arc − cap = back_arc(v), |dPdv| = √((ρ·r′(v))² + H²)
    kb = key[~on_cap]
    target = arc[~on_cap] - cap_len[kb]
    if not flared:
        v[~on_cap] = target / h
    else:
        rho = np.hypot(a * np.cos(TAU * um), b * np.sin(TAU * um))[kb]
        vb = _first_guess(lambda uu, vv: back_arc(shape, uu, vv), um, kb, target)
        for _ in range(NEWTON_POLISH):
            speed = np.hypot(rho * back_scale(vb, shape.back.tip_scale)[1], h)
            vb = np.clip(vb - (back_arc(shape, um[kb], vb) - target) / speed, 0.0, 1.0)
        v[~on_cap] = vb
    return part, np.clip(v, 0.0, 1.0)


TABLE_NODES = 65
NEWTON_POLISH = 2


def _first_guess(arc_of, um: np.ndarray, key: np.ndarray, target: np.ndarray) -> np.ndarray:
    """v (m,) with arc_of(um[key], v) ≈ target (m,), by linear interpolation in a table of
    arc_of per group at TABLE_NODES values of v in [0, 1] (arc_of increases with v)."""
    if not len(target):
        return np.zeros(0)
    nodes = np.linspace(0.0, 1.0, TABLE_NODES)
    table = arc_of(np.repeat(um, TABLE_NODES), np.tile(nodes, len(um))).reshape(len(um), -1)
    # one sorted row after another: each row lifted above the one before by more than its rise
    lift = (np.arange(len(um)) * (2.0 * table[:, -1].max() + 1.0))[:, None]
    row = (table + lift).ravel()
    at = target + lift[key, 0]
    j = np.clip(np.searchsorted(row, at) - 1, key * TABLE_NODES,
                key * TABLE_NODES + TABLE_NODES - 2)
    lo, hi = row[j], row[j + 1]
    t = np.clip((at - lo) / np.where(hi > lo, hi - lo, 1.0), 0.0, 1.0)
    return (j - key * TABLE_NODES + t) / (TABLE_NODES - 1)
