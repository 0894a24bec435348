"""The strands grouped into each level's clumps (SPEC §13), seeded.

A strand is described by its root and a few points along it (`FRACTIONS` of its points, the
root weighted `ROOT_WEIGHT`), so a clump gathers strands that start together and run together.
LOD0's clumps are k-means clusters of the strands (Lloyd's iterations from a seeded sample of
strands, each strand assigned among the centres nearest its root; a cluster left empty takes the
strand farthest from its own cluster's centre). Each later level clusters the level before's
clumps (their mean descriptions, weighted by their strands), so its clumps are unions of the
earlier ones: fewer and wider, covering what they covered, and the cards do not pop between
levels.
"""

from __future__ import annotations

import zlib

import numpy as np

from hairgen.jit import threads

# Where along each strand (fractions of its points) its description samples it
FRACTIONS = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
# The root's weight in the description: a clump's strands should share where they start
ROOT_WEIGHT = 2.0
# Lloyd's iterations per level
ITERATIONS = 6
# Each point is assigned among the centres whose roots are this many nearest its own (a
# centre far from a strand's root is never its nearest in the whole description)
CANDIDATES = 8


def level_rng(seed: int, level: int) -> np.random.Generator:
    """The clustering stream of `level`, from the config seed and the stage's name."""
    return np.random.default_rng(np.random.SeedSequence(
        seed, spawn_key=(zlib.crc32(b"cards"), level)))


def descriptions(strands) -> np.ndarray:
    """(S, 3·len(FRACTIONS)) float64: each strand's points at FRACTIONS, metres, the root's
    scaled by ROOT_WEIGHT (`strands.Strands`, equal point counts)."""
    k = int(strands.counts[0]) if len(strands.counts) else 1
    p = np.asarray(strands.points).reshape(-1, k, 3)
    at = np.rint(np.asarray(FRACTIONS) * (k - 1)).astype(np.int64)
    x = p[:, at].copy()
    x[:, 0] *= ROOT_WEIGHT
    return x.reshape(len(p), -1)


def _means(x: np.ndarray, w: np.ndarray, labels: np.ndarray, k: int) -> np.ndarray:
    """(k, d) the weighted mean of x (n, d) per label."""
    total = np.bincount(labels, weights=w, minlength=k)
    out = np.stack([np.bincount(labels, weights=w * x[:, j], minlength=k)
                    for j in range(x.shape[1])], axis=1)
    return out / np.where(total > 0, total, 1.0)[:, None]


def _fill_empty(x, labels, dist, centres) -> None:
    """Give every empty cluster the point farthest from its centre among clusters of two or
    more (labels and centres changed in place)."""
    k = len(centres)
    counts = np.bincount(labels, minlength=k)
    empty = np.flatnonzero(counts == 0)
    if not len(empty):
        return
    order = np.argsort(-dist, kind="stable")
    e = 0
    for i in order:
        if e == len(empty):
            break
        if counts[labels[i]] > 1:
            counts[labels[i]] -= 1
            labels[i] = empty[e]
            counts[empty[e]] = 1
            centres[empty[e]] = x[i]
            e += 1


def nearest(x: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance (n,), index (n,) int64) of each point's nearest centre in the whole
    description, among the CANDIDATES centres nearest it by the root (the first 3 columns)."""
    from scipy.spatial import cKDTree

    m = min(CANDIDATES, len(centres))
    near = cKDTree(centres[:, :3]).query(x[:, :3], k=m, workers=threads())[1].reshape(len(x), m)
    diff = centres[near] - x[:, None]
    d2 = np.einsum("nmd,nmd->nm", diff, diff)
    best = np.argmin(d2, axis=1)
    rows = np.arange(len(x))
    return np.sqrt(d2[rows, best]), near[rows, best].astype(np.int64)


def kmeans(x: np.ndarray, w: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """(n,) int64 labels in [0, k) of points x (n, d) with weights w (n,), every label used
    (k <= n): Lloyd's iterations from k points drawn without replacement."""
    n = len(x)
    if k >= n:
        return np.arange(n, dtype=np.int64)
    centres = x[np.sort(rng.choice(n, size=k, replace=False))].copy()
    labels = np.zeros(n, np.int64)
    for _ in range(ITERATIONS):
        dist, labels = nearest(x, centres)
        _fill_empty(x, labels, dist, centres)
        centres = _means(x, w, labels, k)
    dist, labels = nearest(x, centres)
    _fill_empty(x, labels, dist, centres)
    return labels


def clump_levels(strands, lods, seed: int) -> list[np.ndarray]:
    """Each level's clump of every strand: a list of (S,) int64 labels in [0, lods[l]), LOD0
    first, every label used, a later level's clumps unions of the earlier's (`lods` strictly
    descending, lods[0] <= S)."""
    x = descriptions(strands)
    w = np.ones(len(x))
    out = []
    labels = kmeans(x, w, int(lods[0]), level_rng(seed, 0))
    out.append(labels)
    for level, k in enumerate(lods[1:], start=1):
        previous = int(lods[level - 1])
        centres = _means(x, np.ones(len(x)), labels, previous)
        weights = np.bincount(labels, minlength=previous).astype(np.float64)
        merged = kmeans(centres, weights, int(k), level_rng(seed, level))
        labels = merged[labels]
        out.append(labels)
    return out


def flyaway_strands(count: int, strands: int, seed: int) -> np.ndarray:
    """(count,) int64 sorted indices of the strands that get one-strand flyaway cards, drawn
    without replacement from the seed."""
    rng = np.random.default_rng(np.random.SeedSequence(
        seed, spawn_key=(zlib.crc32(b"cards flyaways"),)))
    return np.sort(rng.choice(strands, size=min(count, strands), replace=False)).astype(np.int64)
