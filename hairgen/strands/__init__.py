"""Strands from the same look (SPEC §12): curves grown through the hair the shell encloses.

    roots.py    the roots: evenly spread by area over the scalp, a prefix-stable sequence
    grow.py     each strand from its root along the flow, at its own depth under the shell
    head.py     on a fitted head: the roots on its scalp, no point inside it
    checks.py   the manifest's `strands` section: lengths, the roots' spacing, every point in
                the hair (measured against the welded mesh, not by the growth's own formulas)

`grow_strands(cfg, shape, rng_seed)` is the stage; `Strands` what it hands on, in the design
frame (the exporters map it to each file's frame as they do the mesh).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from hairgen.chart import flow_coordinates
from hairgen.mesh import CAP
from hairgen.strands.grow import DEPTH, grow, nearest_ridge, ridges
from hairgen.strands.roots import scalp, scalp_roots

__all__ = ["Grown", "Strands", "grow_strands", "place_st", "placed_st", "transformed_strands"]

# strands drawn per block of the per-strand random stream, so a larger count keeps the draws
# of a smaller one; and grown per chunk, which bounds the (chunk, points, 3) temporaries
BLOCK = 4096
CHUNK = 8 * BLOCK


@dataclass(frozen=True)
class Strands:
    """S strands of equal point counts, design frame: counts (S,) int32 points per strand,
    points (P, 3) float64 metres (P = counts.sum(), strand after strand, root first), widths
    (P,) float64 metres, root_st (S, 2) float64 the flow chart's UV at each root (SPEC §5, in
    [0, 1]), clump (S,) int64 the lock (ridge) each gathers toward. Read-only arrays."""

    counts: np.ndarray
    points: np.ndarray
    widths: np.ndarray
    root_st: np.ndarray
    clump: np.ndarray

    def __post_init__(self):
        s, p = len(self.counts), int(np.sum(self.counts))
        if self.points.shape != (p, 3) or self.widths.shape != (p,):
            raise ValueError(f"Strands: points {self.points.shape} and widths "
                             f"{self.widths.shape} for {p} points")
        if self.root_st.shape != (s, 2) or self.clump.shape != (s,):
            raise ValueError(f"Strands: root_st {self.root_st.shape} and clump "
                             f"{self.clump.shape} for {s} strands")
        for a in (self.counts, self.points, self.widths, self.root_st, self.clump):
            a.flags.writeable = False


@dataclass(frozen=True)
class Grown:
    """The stage's result: the strands and where each point lies on the shell's (part, u, v)
    (P,) (for the checks, which start their search of the welded mesh there)."""

    strands: Strands
    part: np.ndarray
    u: np.ndarray
    v: np.ndarray


def draws(seed: int, count: int, columns: int) -> np.ndarray:
    """(count, columns) uniform draws in [0, 1), one row per strand, a strand's row the same
    for every count."""
    key = zlib.crc32(b"strands")
    blocks = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key, b)))
              .random((BLOCK, columns)) for b in range(-(-count // BLOCK))]
    return np.concatenate(blocks)[:count] if blocks else np.zeros((0, columns))


def grow_strands(cfg, shape, seed: int, lift=None, head=None) -> Grown:
    """The strands of `cfg` (the whole config: its strands, displacement, seam and sampling)
    on `shape` (the config's, or a fitted head's), from `seed`; `lift`: the fitted head's
    conform (`head.conform.Lift`), so that they follow the shell the build makes; `head`: the
    fitted head's (vertices (V, 3), faces (F, 3)), design frame, metres, whose scalp the roots
    are on and which no point goes inside (SPEC §12), or None."""
    from hairgen.bake.surface import Surface
    from hairgen.shell import terms

    section = cfg.strands
    count = section.count
    if head is not None:
        from hairgen.strands.head import CLEARANCE, Head

        head = Head(*head, CLEARANCE + 0.5 * section.width.root)
    u0, v0 = scalp_roots(shape, section.thickness, count, seed)
    root, _ = scalp(shape, section.thickness, u0, v0)
    r = draws(seed, count, 2)
    depth = section.thickness * (DEPTH[0] + (DEPTH[1] - DEPTH[0]) * r[:, 0])
    keep = 1.0 - section.length_jitter * r[:, 1]
    lock, ridge_u = nearest_ridge(u0, ridges(terms(cfg.displacement.locks)))
    # the displace stage's stream: the surface's noise is the shell's
    def surface(displacement):
        rng = np.random.default_rng(np.random.SeedSequence(
            seed, spawn_key=(zlib.crc32(b"displace"),)))
        return Surface(shape, displacement, cfg.seam, cfg.sampling, rng, lift)

    exact = surface(cfg.displacement)
    plain = surface(cfg.displacement.model_copy(
        update={"noise": cfg.displacement.noise.model_copy(update={"amp": 0.0})}))
    k = section.points
    points, part, u, v = (np.empty((count, k, 3)), np.empty((count, k), np.int8),
                          np.empty((count, k)), np.empty((count, k)))
    for a in range(0, count, CHUNK):
        b = min(count, a + CHUNK)
        points[a:b], part[a:b], u[a:b], v[a:b] = grow(
            exact, plain, shape, section, u0[a:b], v0[a:b], root[a:b], depth[a:b], keep[a:b],
            ridge_u[a:b], head)
    taper = np.linspace(0.0, 1.0, k)
    widths = np.tile(section.width.root + (section.width.tip - section.width.root) * taper,
                     count)
    U, s = flow_coordinates(np.full(count, CAP, np.int8), u0, v0, shape)
    strands = Strands(counts=np.full(count, k, np.int32), points=points.reshape(-1, 3),
                      widths=widths, root_st=np.stack([U, 1.0 - s], axis=1),
                      clump=lock.astype(np.int64))
    return Grown(strands, part.ravel(), u.ravel(), v.ravel())


def place_st(strands: Strands, uv_report: dict, shape) -> Strands:
    """The strands with root_st placed in the texture as the shell's flow layout places its
    chart (the manifest's uv.layout, SPEC §5), so a strand shader samples the shell's maps at
    its root; unchanged where the shell has no flow layout."""
    return Strands(counts=strands.counts, points=strands.points, widths=strands.widths,
                   root_st=placed_st(strands.root_st, uv_report, shape), clump=strands.clump)


def placed_st(st: np.ndarray, uv_report: dict, shape) -> np.ndarray:
    """Flow-chart UVs st (n, 2) on the cap (`Strands.root_st`'s) placed in the texture as the
    shell's flow layout places its chart; st itself where the shell has no flow layout."""
    if uv_report.get("method") != "flow" or "layout" not in uv_report:
        return st
    from hairgen.uv.layout import FlowLayout

    layout = FlowLayout.of_report(uv_report["layout"], shape)
    U, s = st[:, 0], 1.0 - st[:, 1]
    second, shift = layout.assign(np.repeat(U[:, None], 3, axis=1))
    if shift is not None:
        U = np.where(shift, U - 1.0, U)
    return layout.place(U, s, second)


def transformed_strands(strands: Strands, matrix: np.ndarray) -> Strands:
    """The strands mapped by the (4, 4) similarity `matrix` (column vectors, as
    `mesh.transformed`): points moved, widths scaled by its scale."""
    linear = np.asarray(matrix, dtype=np.float64)[:3, :3]
    scale = float(np.cbrt(np.linalg.det(linear)))
    return Strands(counts=strands.counts,
                   points=strands.points @ linear.T + np.asarray(matrix)[:3, 3],
                   widths=strands.widths * scale, root_st=strands.root_st, clump=strands.clump)
