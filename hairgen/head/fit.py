"""The cap's half-ellipsoid fitted to a head's scalp (SPEC §11).

The scalp is sampled as the head's face centroids, each weighted by its face's area (so a
densely meshed face does not outweigh the back of the skull). An axis-aligned ellipsoid
a·x² + b·y² + c·z² + d·x + e·y + f·z = 1 is fitted to them by linear least squares
(algebraic distance), the points farthest from it (ears, brows, a nose) trimmed and the fit
repeated:

1. the skull: the full ellipsoid fitted to the top of the head, from the crown to a little
   below the ellipsoid's equator, so that its centre's height, the skull's widest section, is
   held from both sides;
2. the cap: with the rim at that height moved by `rim`, the ellipsoid whose centre lies on the
   rim (f = 0 about it) fitted to the head above the rim, the scalp. Its semi-axes are the
   cap's A, B, C (SPEC §1: width·R, depth·R, height·R).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.errors import ConfigError
from hairgen.head.frame import skull_width
from hairgen.head.read import HeadMesh

# The skull's fit reaches this share of its height C below its centre
BELOW_EQUATOR = 0.3
# Fits per stage (each after trimming), and the residuals kept: within TRIM robust deviations
ROUNDS = 4
TRIM = 2.5


@dataclass(frozen=True)
class CapFit:
    """The cap's half-ellipsoid fitted to a head, in the head's design-frame axes, metres.

    centre     (3,) float64: the cap's centre, on the rim's plane, about the file's origin
    axes       (3,) float64: the semi-axes A (x), B (y), C (z)
    radius     R, the semi-axes' geometric mean
    width, depth, height   A/R, B/R, C/R: the config's shape.cap
    widest     the height (z) of the skull's widest section, the rim's height before `rim`
    scalp      how many of the head's faces lie above the rim
    """

    centre: np.ndarray
    axes: np.ndarray
    radius: float
    width: float
    depth: float
    height: float
    widest: float
    scalp: int

    def __post_init__(self):
        self.centre.setflags(write=False)
        self.axes.setflags(write=False)


def fit_cap(head: HeadMesh, rim: float = 0.0) -> CapFit:
    """The cap fitted to `head`'s scalp, the rim `rim` metres above the skull's widest section.
    ConfigError naming head.mesh where no dome can be fitted at the top (a head with no crown
    along up) or the rim leaves too little of it above."""
    points, weights = centroids(head)
    crown = float(head.vertices[:, 2].max())
    # the first fit reaches a quarter of the skull's half-width past a round skull's equator
    top = crown - 1.25 * skull_width(head.vertices) / 2.0
    skull = None
    for _ in range(ROUNDS):
        chosen = points[:, 2] >= top
        skull = _fit(points[chosen], weights[chosen], None)
        top = skull[0][2] - BELOW_EQUATOR * skull[1][2]
    widest = float(skull[0][2])
    level = widest + rim
    above = points[:, 2] >= level
    if above.sum() < 10 or level >= crown:
        raise ConfigError(f"head.rim: expected a rim below the crown, found it {level - crown:+.3g}"
                          " m from it")
    centre, axes = _fit(points[above], weights[above], level)
    radius = float(np.cbrt(np.prod(axes)))
    return CapFit(centre=centre, axes=axes, radius=radius, width=float(axes[0] / radius),
                  depth=float(axes[1] / radius), height=float(axes[2] / radius), widest=widest,
                  scalp=int(above.sum()))


def centroids(head: HeadMesh) -> tuple[np.ndarray, np.ndarray]:
    """(centroids (F, 3) float64 metres, areas (F,) float64 m²) of the head's faces."""
    tri = head.vertices[head.faces]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return tri.mean(axis=1), areas


def _fit(points: np.ndarray, areas: np.ndarray, level: float | None
         ) -> tuple[np.ndarray, np.ndarray]:
    """(centre (3,), semi-axes (3,)) of the axis-aligned ellipsoid fitted to `points`, trimmed;
    with `level`, its centre's height fixed there."""
    keep = np.ones(len(points), dtype=bool)
    for round_ in range(ROUNDS):
        centre, axes = _solve(points[keep], areas[keep], level)
        if round_ == ROUNDS - 1:
            break  # no further fit would use the last one's trim
        scaled = np.linalg.norm((points - centre) / axes, axis=1)
        gap = (scaled - 1.0) * np.cbrt(np.prod(axes))
        kept = gap[keep]
        middle = np.median(kept)
        spread = np.median(np.abs(kept - middle))
        # 1.4826 · the median absolute deviation: the standard deviation of normal residuals
        keep = np.abs(gap - middle) <= TRIM * 1.4826 * max(spread, 1e-12)
    return centre, axes


def _solve(points: np.ndarray, areas: np.ndarray, level: float | None
           ) -> tuple[np.ndarray, np.ndarray]:
    """One weighted linear least-squares fit of a·x² + b·y² + c·z² + d·x + e·y [+ f·z] = 1 to
    `points` about their mean (an origin inside the ellipsoid, so that 1 is its scale), z about
    `level` where it is given, with no f; as (centre, semi-axes)."""
    shift = points.mean(axis=0)
    if level is not None:
        shift[2] = level
    p = points - shift
    columns = [p[:, 0] ** 2, p[:, 1] ** 2, p[:, 2] ** 2, p[:, 0], p[:, 1]]
    rows = np.stack(columns + ([p[:, 2]] if level is None else []), axis=1)
    # the normal equations of the area-weighted fit: 6 x 6, about the points' mean, so well
    # conditioned, and far cheaper than an SVD of the (n, 6) rows
    weighted = rows * areas[:, None]
    coef = np.linalg.solve(weighted.T @ rows, weighted.sum(axis=0))
    quadratic = coef[:3]
    linear = np.array([coef[3], coef[4], coef[5] if level is None else 0.0])
    if quadratic.min() <= 0:
        raise ConfigError("head.mesh: expected a head whose top is a dome (its crown along up), "
                          "found no ellipsoid fits it")
    centre = -linear / (2.0 * quadratic)
    scale = 1.0 + quadratic @ centre ** 2
    return centre + shift, np.sqrt(scale / quadratic)
