"""The card textures (SPEC §13): each texture of the atlas rasterised from its representative
card's clump strands, orthographically in card space.

- Card space: a strand point x is projected on its card's centre line (the nearest point of the
  polyline of rows, extended past the root and tip rows), where the card has the centre c, the
  unit across a and normal n (interpolated between the rows) and the half width w: U = ½ +
  ½·(x − c)·a / w, V = arc length from the root row / the card's length, depth (x − c)·n
  (metres, toward the side the card faces).
- Children: a card draws few strands (its clump's), far fewer than a lock of real hair, so
  each is drawn with children beside it, as groom tools interpolate them: copies shifted
  across by a draw of up to SPREAD half widths (kept within EDGE of the edge) and ended short
  of the tip by up to TIP of the length, so many that the widths of a texture's strands sum to
  FILL widths of its card (`children`): a lock's coverage, thin strands at the tips.
- Coverage: each strand segment is walked in steps of at most STEP texels; a step deposits its
  area (step × the strand's width in texels) uniformly over its footprint's box, on the
  texels of the texture's rectangle the box overlaps: summed, never dilated, so a texel has
  coverage exactly where a strand lies. The sum Σ (clipped to 1, the strands' share of the
  texel) is scaled per texture by the least k ≥ 1 at which the alpha test at `cutoff` keeps
  as much of the rectangle as the strands cover (k·Σ ≥ cutoff on that share of its texels),
  so thin strands are not tested away; alpha = round(255·min(1, k·Σ)), at least 1 where Σ > 0.
- The other maps are the front strand's (the greatest depth) at the texel: colour, the texture
  set's (SPEC §10, `bake.texset.color`) for that strand at its root fraction and chart
  coordinate; depth, linear in the atlas's range; root, the strand's arc-length fraction; id,
  the strand's; tangent, its direction in card tangent space (+U, +V, normal), 0.5 + 0.5·t.
  Every map but coverage is dilated over each texture's cell (its rectangle and padding,
  as `bake.raster.fill_outside` does a chart); the texels between cells are 0.
- Mips: the report gives the alpha-tested coverage at `cutoff` of a box-filtered mip chain of
  alpha as a ratio to level 0's, level by level, and the per-level alpha scale that keeps it
  (Castaño's coverage-preserving mips, Unity's "preserve coverage"), with the ratios it gives
  (`mip_drift`): a PNG carries no mips, so an engine that makes its own applies the scale.
"""

from __future__ import annotations

import numpy as np

from hairgen.bake.texset import Strands as TexsetStrands
from hairgen.bake.texset import color
from hairgen.cards.atlas import AtlasLayout
from hairgen.cardset import CardAtlas
from hairgen.cards.raster import dilate, project, shade, splat
from hairgen.strands import Strands

__all__ = ["GOLDEN", "MIPS", "Palette", "card_textures", "coverage_mips", "gather", "mip_drift",
           "strand_ids", "warm"]

# the mip levels below the atlas whose alpha-tested coverage the report gives
MIPS = 5
# the children drawn beside each strand (as groom tools interpolate them), so that a card's
# few strands give a lock's coverage: their widths sum to FILL card widths, at most
# MAX_CHILDREN a strand, each shifted across by up to SPREAD half widths (kept EDGE inside the
# card's edge) and shortened at the tip by up to TIP of its length
FILL = 2.5
MAX_CHILDREN = 64
SPREAD = 0.6
EDGE = 0.97
TIP = 0.1
# the id of strand i is frac(o + i·GOLDEN), o from the seed: neighbours in the strands' order
# far apart in the 8-bit map
GOLDEN = 0.6180339887498949


def strand_ids(seed: int, count: int) -> np.ndarray:
    """(count,) uint8: each strand's id byte, round(255·frac(o + i·GOLDEN))."""
    o = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x1D,))).random()
    return np.floor(255.0 * np.mod(o + GOLDEN * np.arange(count), 1.0) + 0.5).astype(np.uint8)


class Palette:
    """Each strand's colour terms in the texture set (SPEC §10): its column of the colour map
    at its root's azimuth (turned root and tip colours, the lock's and strand's value), its
    streak and its id.

    material: `config.Material`; locks: `displacement.locks`; seed: the config's;
    azimuth (S,) each root's u on the cap; s (P,) each point's flow chart strand coordinate
    (`chart.flow_coordinates` of `strands.Grown`'s part, u, v)."""

    def __init__(self, material, locks, seed: int, azimuth: np.ndarray, s: np.ndarray):
        texset = TexsetStrands(material, locks, seed)
        _, self.colors, self.m, um = texset.columns(np.asarray(azimuth, float))
        self.sx, self.sy = color.streak_columns(um, texset.offsets)
        self.offset_z = float(texset.offsets[2])
        self.value = float(material.variation.value)
        self.s = np.ascontiguousarray(s, np.float64)
        self.ids = strand_ids(seed, len(um))

    @classmethod
    def of_grown(cls, cfg, grown, shape) -> "Palette":
        """The palette of `strands.grow_strands`' result on `shape` for the config cfg (its
        material, displacement.locks and seed): each root's u and each point's strand
        coordinate from the growth's (part, u, v)."""
        from hairgen.chart import flow_coordinates

        counts = grown.strands.counts
        roots = np.concatenate([[0], np.cumsum(counts[:-1], dtype=np.int64)])
        s = flow_coordinates(grown.part, grown.u, grown.v, shape)[1]
        return cls(cfg.material, cfg.displacement.locks, cfg.seed, grown.u[roots], s)


def gather(layout: AtlasLayout, levels, strands: Strands):
    """The kernels' inputs: every level's rows stacked, each texture's rows and card length,
    and its members' points in order (q), with each q's point, strand and the start of each
    member's run of q."""
    row_base = np.cumsum([0] + [len(lv.along) for lv in levels])
    stack = {k: np.ascontiguousarray(np.concatenate([getattr(lv, k) for lv in levels]))
             for k in ("centre", "across", "normal", "half_width", "along")}
    offsets = np.concatenate([[0], np.cumsum(strands.counts, dtype=np.int64)])
    rows, members = [], []
    for li, c in layout.source:
        lv = levels[li]
        rows.append((row_base[li] + lv.row_start[c], row_base[li] + lv.row_start[c + 1]))
        members.append(lv.members[lv.member_start[c]:lv.member_start[c + 1]])
    rows = np.array(rows, np.int64).reshape(-1, 2)
    tex_members = np.concatenate([[0], np.cumsum([len(m) for m in members])]).astype(np.int64)
    member = np.concatenate(members).astype(np.int64) if members else np.zeros(0, np.int64)
    runs = (offsets[member + 1] - offsets[member]).astype(np.int64)
    q_member = np.concatenate([[0], np.cumsum(runs)]).astype(np.int64)
    q_point = (np.repeat(offsets[member] - q_member[:-1], runs)
               + np.arange(q_member[-1])).astype(np.int64)
    q_strand = np.repeat(member, runs).astype(np.int64)
    # a card of one row, or none across, still maps its strands somewhere finite
    length = np.maximum(stack["along"][rows[:, 1] - 1] - stack["along"][rows[:, 0]], 1e-9)
    return stack, rows, length, tex_members, q_member, q_point, q_strand


def children(tex_members, q_member, qhw, widths, fill: float = FILL):
    """Each texture's strands with their children (module docstring): (pick (Q',) the q each
    new q copies, the new tex_members and q_member, shift (Q',) its across offset in half
    widths). A member's first child is itself; texture t has C_t children a member, C_t =
    ceil(fill · its card's width / (members · their mean width)), at most MAX_CHILDREN (1
    where fill is 0)."""
    keeps, shifts, starts, tex_out = [], [], [], [0]
    for t in range(len(tex_members) - 1):
        j0, j1 = int(tex_members[t]), int(tex_members[t + 1])
        a, b = int(q_member[j0]), int(q_member[j1])
        if b <= a:
            tex_out.append(tex_out[-1])
            continue
        c = 1 if fill <= 0.0 else int(min(MAX_CHILDREN, max(1, np.ceil(
            fill * 2.0 * qhw[a:b].mean() / ((j1 - j0) * max(widths[a:b].mean(), 1e-12))))))
        rng = np.random.default_rng(np.random.SeedSequence(t, spawn_key=(0xC41D,)))
        draws = rng.random((j1 - j0, c, 2))
        run = np.diff(q_member[j0:j1 + 1]).astype(np.int64)[:, None]
        # a child ends short of its parent's tip by up to TIP of its length
        keep = np.maximum(2, np.ceil(run * (1.0 - TIP * draws[:, :, 0]))).astype(np.int64)
        keep[:, 0] = run[:, 0]
        shift = SPREAD * (2.0 * draws[:, :, 1] - 1.0)
        shift[:, 0] = 0.0
        keeps.append(keep.reshape(-1))
        shifts.append(shift.reshape(-1))
        starts.append(np.repeat(q_member[j0:j1], c))
        tex_out.append(tex_out[-1] + (j1 - j0) * c)
    if not keeps:
        return (np.zeros(0, np.int64), np.asarray(tex_out, np.int64), np.zeros(1, np.int64),
                np.zeros(0))
    keep, start = np.concatenate(keeps), np.concatenate(starts).astype(np.int64)
    q_out = np.concatenate([[0], np.cumsum(keep)]).astype(np.int64)
    pick = np.repeat(start - q_out[:-1], keep) + np.arange(q_out[-1])
    return (pick.astype(np.int64), np.asarray(tex_out, np.int64), q_out,
            np.repeat(np.concatenate(shifts), keep))


def threshold_scale(values: np.ndarray, count: int, cutoff: float) -> float:
    """The least k at which `count` of values (flat, in [0, 1]) test at `cutoff` as 8-bit
    alpha, round(255·min(1, k·v)) / 255 >= cutoff: k·v reaches the least byte that passes less
    half a step, at the count-th greatest value (1.0 where count is 0 or no value is > 0)."""
    lit = values[values > 0.0]
    count = min(int(count), len(lit))
    if count <= 0:
        return 1.0
    at = float(np.partition(lit, len(lit) - count)[len(lit) - count])
    passing = (np.ceil(255.0 * cutoff - 1e-9) - 0.5) / 255.0
    return passing / at * (1.0 + 1e-12)


def coverage_scale(sums: np.ndarray, cutoff: float) -> float:
    """The least k ≥ 1 at which min(1, k·Σ) tests at cutoff on the share mean(min(1, Σ)) of a
    texture's texels (sums: its rectangle's Σ, flat)."""
    a = np.minimum(sums, 1.0)
    share = float(a.mean()) if a.size else 0.0
    return max(1.0, threshold_scale(a, int(np.ceil(share * a.size)), cutoff))


def box_mips(alpha: np.ndarray, levels: int = MIPS) -> list[np.ndarray]:
    """[alpha, its box-filtered halves, ...] as floats in [0, 1], `levels` below alpha (n, n)
    uint8 at most (while the side halves)."""
    a = alpha.astype(np.float32) * np.float32(1.0 / 255.0)
    chain = [a]
    for _ in range(levels):
        if a.shape[0] < 2 or a.shape[0] % 2:
            break
        a = 0.25 * (a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2])
        chain.append(a)
    return chain


def coverage_mips(alpha: np.ndarray, cutoff: float, levels: int = MIPS, chain=None
                  ) -> tuple[list[np.ndarray], list[float]]:
    """(mips, scales): alpha (n, n) uint8 and its `levels` box-filtered mips, each level's
    8-bit alpha round(255·min(1, s_m·a_m)) with the least s_m (Castaño's coverage-preserving
    mips) at which as large a share of it tests at cutoff as of level 0 (s_0 = 1); chain:
    `box_mips(alpha, levels)` where the caller has it."""
    chain = box_mips(alpha, levels) if chain is None else chain
    base = float(np.mean(chain[0] >= cutoff))
    mips, scales = [np.asarray(alpha, np.uint8)], [1.0]
    for a in chain[1:]:
        k = threshold_scale(a.reshape(-1), int(round(base * a.size)), cutoff)
        mips.append(np.floor(255.0 * np.minimum(k * a, 1.0) + 0.5).astype(np.uint8))
        scales.append(float(k))
    return mips, scales


def mip_drift(alpha: np.ndarray, cutoff: float, levels: int = MIPS) -> dict:
    """How the alpha-tested coverage (the share of texels with alpha ≥ cutoff) of alpha (n, n)
    uint8 holds over its box-filtered mips: `plain` each level's as a ratio to level 0's;
    `scale` and `scaled` the same of `coverage_mips`: the per-level scale and the ratios it
    gives."""
    chain = box_mips(alpha, levels)
    base = float(np.mean(chain[0] >= cutoff))
    mips, scales = coverage_mips(alpha, cutoff, levels, chain)
    passing = np.ceil(255.0 * cutoff - 1e-9)  # the least byte that tests at cutoff

    def ratio(share):
        return float(share) / base if base > 0.0 else 1.0

    return {"plain": [ratio(np.mean(a >= cutoff)) for a in chain], "scale": scales,
            "scaled": [ratio(np.mean(m >= passing)) for m in mips]}


def card_textures(layout: AtlasLayout, levels, strands: Strands, palette: Palette,
                  cutoff: float = 0.5, fill: float = FILL) -> CardAtlas:
    """The atlas's images (module docstring) for the layout of `levels`' cards (`atlas.
    layout_atlas`) from the strands they draw and their children (`children`, at `fill`; 0:
    the strands alone), coloured by `palette`, alpha for `cutoff`."""
    n = layout.resolution
    stack, rows, length, tex_members, q_member, q_point, q_strand = gather(
        layout, levels, strands)
    points = np.ascontiguousarray(strands.points, np.float64)
    qa, ql, qd, qhw, qt = project(points, rows, tex_members, q_member, q_point, stack)
    widths = np.ascontiguousarray(strands.widths, np.float64)[q_point]
    pick, tex_members, q_member, shift = children(tex_members, q_member, qhw, widths, fill)
    qa = np.clip(qa[pick] + shift * qhw[pick], -EDGE * qhw[pick], EDGE * qhw[pick])
    ql, qd, qhw, qt, widths = ql[pick], qd[pick], qhw[pick], qt[pick], widths[pick]
    q_point, q_strand = q_point[pick], q_strand[pick]
    sums, front, best_q, best_f = splat(layout.boxes, length, tex_members, q_member, qa, ql,
                                        qd, qhw, widths, n)
    index = np.flatnonzero(best_q.reshape(-1) >= 0).astype(np.int32)
    depths = front.reshape(-1)[index]
    lo, hi = (float(depths.min()), float(depths.max())) if len(index) else (0.0, 0.0)
    rgba, planes = shade(layout.boxes, best_q, best_f, front, lo, hi, q_point, q_strand, qa, ql, qd,
                         qt, palette)
    rgba, planes = rgba.reshape(n, n, 4), planes.reshape(-1, n, n)
    alpha = rgba[:, :, 3]
    scales = []
    for t, (x0, y0, x1, y1) in enumerate(layout.boxes):
        box = sums[y0:y1, x0:x1]
        k = coverage_scale(box.reshape(-1), cutoff)
        scales.append(k)
        # at least 1 wherever a strand lies, so the map says where they are
        alpha[y0:y1, x0:x1] = np.where(box > 0.0, np.maximum(
            np.floor(255.0 * np.minimum(k * box, 1.0) + 0.5), 1.0), 0.0)
    # dilated over each texture's cell, its padding included: beyond it mips mix textures
    dilate(layout.boxes, layout.pad, best_q >= 0, rgba, planes)
    images = {"color": rgba, "root": planes[0], "id": planes[1], "depth": planes[2],
              "tangent": np.stack([planes[3], planes[4], planes[5]], axis=2)}
    mips = mip_drift(alpha, cutoff)
    report = dict(layout.report)
    report.update({"covered": float(np.mean(alpha > 0)), "alpha_cutoff": float(cutoff),
                   "alpha_scale": {"min": float(min(scales, default=1.0)),
                                   "max": float(max(scales, default=1.0))},
                   "mips": mips,
                   "mip_drift": float(max(abs(r - 1.0) for r in mips["plain"])),
                   "mip_drift_scaled": float(max(abs(r - 1.0) for r in mips["scaled"])),
                   "depth_range_m": [lo, hi]})
    return CardAtlas(resolution=n, images=images, rects=np.array(layout.rects, float),
                     depth_range=(lo, hi), report=report)


def warm() -> None:
    """The card textures' kernels compiled, or loaded from numba's cache, on a one-card atlas
    with two strands (`hairgen warm`), through the path a build takes."""
    from hairgen.cardset import CardLevel
    from hairgen.cards.atlas import layout_atlas
    from hairgen.config.material import Material

    rows = 3
    y = np.linspace(0.0, 0.1, rows)
    level = CardLevel(centre=np.stack([np.zeros(rows), y, np.zeros(rows)], axis=1),
                      across=np.tile([1.0, 0.0, 0.0], (rows, 1)),
                      normal=np.tile([0.0, 0.0, 1.0], (rows, 1)),
                      half_width=np.full(rows, 0.005), along=y.copy(),
                      row_start=np.array([0, rows]), members=np.array([0, 1]),
                      member_start=np.array([0, 2]), clump=np.zeros(1, np.int64),
                      root_st=np.zeros((1, 2)))
    points = np.concatenate([np.stack([np.full(rows, x), y, np.zeros(rows)], axis=1)
                             for x in (-0.002, 0.002)])
    strands = Strands(counts=np.full(2, rows, np.int32), points=points,
                      widths=np.full(2 * rows, 1e-4), root_st=np.zeros((2, 2)),
                      clump=np.zeros(2, np.int64))
    material = Material().model_copy(update={"variation": Material().variation.model_copy(
        update={"value": 0.1})})
    palette = Palette(material, [], 0, np.zeros(2), np.zeros(2 * rows))
    card_textures(layout_atlas([level], 64, 1, 0.0), [level], strands, palette)
