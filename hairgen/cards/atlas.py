"""The atlas every card level shares (SPEC §13): similar cards on one texture, each texture a
rectangle sized by its card's physical size under one scale for the whole atlas, padded and
packed, with a reserve for later levels.

- Shape: a card's length (its root row to its tip row, metres), width (the mean of 2·half_width
  over its rows) and bend (the turning of its centre line, radians). Cards are clustered on
  (log length, log width, bend), each scaled by its spread over the cards.
- Textures: LOD0's cards are clustered into the textures outside the reserve (`textures` less
  the reserve's share, `reserve`·`textures` rounded, where there are later levels); a later
  level's card takes the LOD0 texture nearest its shape where it fits it (length and width
  within FIT of the texture's), and those that fit none are clustered into the reserve's
  textures. A texture is drawn from its representative: the member card nearest its centre.
- Rectangles: texture t is w_t × h_t texels, round(k·width) across (U) by round(k·length)
  along (V), one scale k (texels per metre) for every texture; each keeps `pad` free texels on
  every side (its cell), and the cells are shelf-packed, tallest first, LOD0's into the columns
  left of the reserve and the reserve's into the last round(reserve·N) columns (a band the
  atlas's full height, as the textures are tall: V runs along the strands), those the band
  cannot hold on shelves below LOD0's. k is the largest found (bisection) at which all fit.
- UV: hairgen's V up (row 0 of the image is V = 1); a rectangle is [u0, v0, u1, v1], V along
  the strands: the root at v0, the tip at v1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hairgen.cardset import CardAtlas, CardLevel
from hairgen.config.cards import PAD
from hairgen.errors import ConfigError

__all__ = ["FILES", "FIT", "PAD", "AtlasLayout", "atlas_files", "card_shapes", "layout_atlas"]

# a later level's card shares a LOD0 texture whose length and width are within this factor
FIT = 1.25
# Lloyd iterations of the shape clustering, and bisection steps of the atlas's scale
ITERATIONS = 24
BISECTIONS = 40


@dataclass(frozen=True, eq=False)
class AtlasLayout:
    """Where each of T textures lies and which texture each card uses.

    resolution  N, the atlas's side in texels
    boxes       (T, 4) int64 [x0, y0, x1, y1] texel columns and rows (row 0 the top), ends
                exclusive: the texture's rectangle, padding not included
    rects       (T, 4) float64 [u0, v0, u1, v1] the same in atlas UV (root at v0)
    texture     per level, (C,) int64: the texture each card uses
    source      (T, 2) int64 (level, card): each texture's representative card
    reserved    (T,) bool: in the reserve
    scale       texels per metre (k)
    pad         texels free round every rectangle
    report      the manifest's atlas figures
    """

    resolution: int
    boxes: np.ndarray
    rects: np.ndarray
    texture: list
    source: np.ndarray
    reserved: np.ndarray
    scale: float
    pad: int
    report: dict = field(default_factory=dict)


def card_shapes(level: CardLevel) -> np.ndarray:
    """(C, 3) float64 per card: length (m), width (m), bend (radians): the last row's arc
    length, the mean of 2·half_width over its rows, and the sum of the angles between its
    centre line's successive segments."""
    start = level.row_start
    step = np.diff(level.centre, axis=0)
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    unit = step / np.where(norm > 0.0, norm, 1.0)
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", unit[:-1], unit[1:]), -1.0, 1.0))
    a, b = start[:-1].tolist(), start[1:].tolist()
    shapes = np.zeros((level.cards, 3))
    shapes[:, 0] = level.along[start[1:] - 1] - level.along[start[:-1]]
    add = np.add.reduce  # np.mean's and np.sum's sum, without their wrappers' cost per card
    shapes[:, 1] = [2.0 * (add(level.half_width[i:j]) / (j - i)) for i, j in zip(a, b)]
    shapes[:, 2] = [add(turn[i:j - 2]) if j - i > 2 else 0.0 for i, j in zip(a, b)]
    return shapes


def _features(shapes: np.ndarray, spread: np.ndarray) -> np.ndarray:
    f = np.stack([np.log(np.maximum(shapes[:, 0], 1e-9)),
                  np.log(np.maximum(shapes[:, 1], 1e-9)), shapes[:, 2]], axis=1)
    return f / spread


def _clusters(points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(labels (n,), representatives (k',)) of Lloyd's k-means on points (n, 3), started from
    the points at evenly spaced ranks of their first two features (no draw: the same cards give
    the same textures); empty clusters are dropped and labels renumbered in order of their
    representative."""
    n = len(points)
    k = max(1, min(k, n))
    order = np.lexsort((points[:, 1], points[:, 0]))
    centres = points[order[((np.arange(k) + 0.5) * n / k).astype(np.int64)]].copy()
    labels = np.zeros(n, np.int64)
    for _ in range(ITERATIONS):
        d = ((points[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
        new = np.argmin(d, axis=1)
        count = np.bincount(new, minlength=k)
        sums = np.stack([np.bincount(new, points[:, i], minlength=k) for i in range(3)], axis=1)
        used = count > 0
        centres[used] = sums[used] / count[used, None]
        if np.array_equal(new, labels):
            break
        labels = new
    d = ((points[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
    labels = np.argmin(d, axis=1)
    used = np.unique(labels)
    reps = np.array([np.flatnonzero(labels == j)[np.argmin(d[labels == j, j])] for j in used],
                    np.int64)
    renumber = np.full(k, -1, np.int64)
    renumber[used[np.argsort(reps, kind="stable")]] = np.arange(len(used))
    return renumber[labels], np.sort(reps)


def _shelves(sizes: np.ndarray, width: int, height: int, pad: int, start: int = 0):
    """(at (t, 2) int64 [x, y], placed (t,) bool, end) of rectangles sizes (t, 2) [w, h] texels
    shelf-packed, tallest first, into a width × height region from row `start`, pad free
    texels round each; a rectangle that fits no more is left out (placed False) and the
    shorter ones after it are still tried; end: the row below the last shelf."""
    at = np.zeros((len(sizes), 2), np.int64)
    placed = np.zeros(len(sizes), bool)
    x, y, shelf = 0, start, 0
    for i in np.lexsort((np.arange(len(sizes)), -sizes[:, 0], -sizes[:, 1])):
        cw, ch = int(sizes[i, 0]) + 2 * pad, int(sizes[i, 1]) + 2 * pad
        if cw > width:
            continue
        if x + cw > width:
            if y + shelf + ch > height:
                continue
            x, y, shelf = 0, y + shelf, 0
        if y + ch > height:
            continue
        at[i], placed[i] = (x + pad, y + pad), True
        x, shelf = x + cw, max(shelf, ch)
    return at, placed, y + shelf


def _sizes(dims: np.ndarray, scale: float) -> np.ndarray:
    """(t, 2) int64 [w, h] texels of textures dims (t, 2) [width, length] metres at scale."""
    return np.maximum(np.rint(dims * scale), 1).astype(np.int64)


def layout_atlas(levels: list[CardLevel], resolution: int, textures: int, reserve: float,
                 pad: int = PAD) -> AtlasLayout:
    """The atlas of every level's cards (module docstring): `textures` at most, the last
    `reserve` of its columns kept free of LOD0's, `pad` texels round each. Raises ConfigError
    where the atlas cannot hold its textures with their padding."""
    n = int(resolution)
    shapes = [card_shapes(level) for level in levels]
    every = np.concatenate(shapes)
    spread = np.maximum(np.std(np.stack([np.log(np.maximum(every[:, 0], 1e-9)),
                                         np.log(np.maximum(every[:, 1], 1e-9)), every[:, 2]],
                                        axis=1), axis=0), 1e-3)
    later = len(levels) > 1
    reserved_count = int(round(textures * reserve)) if later else 0
    base = max(1, textures - reserved_count)
    labels0, reps0 = _clusters(_features(shapes[0], spread), base)
    source = [(0, int(c)) for c in reps0]
    dims = [shapes[0][c, :2] for c in reps0]
    texture = [labels0]
    misfits = []  # (level, card) of later cards that fit no LOD0 texture
    base_dims = np.array([[shapes[0][c, 1], shapes[0][c, 0]] for c in reps0])
    base_points = _features(shapes[0][reps0], spread)
    for li in range(1, len(levels)):
        f = _features(shapes[li], spread)
        nearest = np.argmin(((f[:, None, :] - base_points[None]) ** 2).sum(axis=2), axis=1)
        ratio = np.stack([shapes[li][:, 1], shapes[li][:, 0]], axis=1) / base_dims[nearest]
        fits = np.all((ratio <= FIT) & (ratio >= 1.0 / FIT), axis=1)
        texture.append(nearest.copy())
        misfits += [(li, int(c)) for c in np.flatnonzero(~fits)]
    reserved = [False] * len(source)
    if misfits and reserved_count:
        pts = _features(np.array([shapes[li][c] for li, c in misfits]), spread)
        labels, reps = _clusters(pts, reserved_count)
        first = len(source)
        for j, (li, c) in enumerate(misfits):
            texture[li][c] = first + labels[j]
        for r in reps:
            li, c = misfits[int(r)]
            source.append((li, c))
            dims.append(shapes[li][c, :2])
            reserved.append(True)
    dims = np.array([[d[1], d[0]] for d in dims])  # [width, length]
    reserved = np.array(reserved, bool)
    band = int(round(reserve * n)) if later else 0
    left = n - band

    def packed(scale):
        """(at, sizes) at scale: LOD0's textures left of the band, the reserve's in the band,
        and those the band cannot hold on shelves below LOD0's; None where they do not fit."""
        sizes = _sizes(dims, scale)
        at = np.zeros((len(dims), 2), np.int64)
        base_at, ok, end = _shelves(sizes[~reserved], left, n, pad)
        if not ok.all():
            return None
        at[~reserved] = base_at
        if reserved.any():
            ids = np.flatnonzero(reserved)
            in_band, ok, _ = _shelves(sizes[ids], band, n, pad)
            at[ids[ok]] = in_band[ok] + [left, 0]
            rest = ids[~ok]
            below, ok, _ = _shelves(sizes[rest], left, n, pad, start=end)
            if not ok.all():
                return None
            at[rest] = below
        return at, sizes

    hi = np.sqrt(n * n / float(np.sum(dims[:, 0] * dims[:, 1])))  # all of the atlas's area
    best = None
    for _ in range(BISECTIONS):  # halved down to a scale at which they fit
        best = packed(hi)
        if best is not None:
            best = (hi, best)
            break
        hi *= 0.5
    if best is None:
        raise ConfigError(f"cards.atlas.resolution: {n} texels cannot hold {len(dims)} card "
                          f"textures with {pad} texels of padding each; raise it or lower "
                          f"cards.atlas.textures")
    lo, hi = best[0], 2.0 * best[0]
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        got = packed(mid)
        if got is None:
            hi = mid
        else:
            lo, best = mid, (mid, got)
    scale, (at, sizes) = best
    boxes = np.concatenate([at, at + sizes], axis=1)
    rects = np.stack([boxes[:, 0] / n, 1.0 - boxes[:, 3] / n, boxes[:, 2] / n,
                      1.0 - boxes[:, 1] / n], axis=1)
    report = _report(shapes, texture, sizes, scale, n, reserved, band)
    return AtlasLayout(n, boxes, rects, texture, np.array(source, np.int64).reshape(-1, 2),
                       reserved, float(scale), int(pad), report)


def _report(shapes, texture, sizes, scale, n, reserved, band) -> dict:
    """Occupancy (the rectangles' share of the atlas), the scale and each card's texel density
    sqrt(along · across), texels per metre, with its spread (std / mean) over every card."""
    density = np.concatenate([
        np.sqrt(sizes[t, 1] / np.maximum(s[:, 0], 1e-12) * sizes[t, 0]
                / np.maximum(s[:, 1], 1e-12)) for s, t in zip(shapes, texture)])
    return {"resolution": n, "textures": int(len(sizes)),
            "reserve_textures": int(reserved.sum()), "reserve_columns": int(band),
            "occupancy": float(np.sum(sizes[:, 0] * sizes[:, 1]) / (n * n)),
            "texels_per_m": float(scale),
            "texel_density": {"mean": float(density.mean()), "min": float(density.min()),
                              "max": float(density.max()),
                              "spread": float(density.std() / density.mean())}}


# the atlas's PNG files by map: `<name>_cards_<map>.png`, the colour map sRGB with the coverage
# in its alpha, the others linear
FILES = ("color", "depth", "root", "id", "tangent")


def atlas_files(atlas: CardAtlas, name: str) -> dict[str, bytes]:
    """{file name: PNG bytes} of the atlas's maps for the asset `name` (`bake.images.png_image`:
    the same bytes for the same texels)."""
    from hairgen.bake.images import png_image

    files = {}
    for kind in FILES:
        image = atlas.images[kind]
        files[f"{name}_cards_{kind}.png"] = png_image(
            image.reshape(image.shape[0], image.shape[1], -1), srgb=kind == "color")
    return files
