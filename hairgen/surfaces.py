"""The base surfaces (SPEC §1) sampled on the uniform (u, v) grid, and their arc lengths.

The paper's hemisphere and half-cylinder, widened as SPEC §1 allows (`shape.cap`, `shape.back`):
the cap is the half-ellipsoid with semi-axes A = width·R (x), B = depth·R (y), C = height·R (z),
and the back follows the rim's ellipse, scaled by r(v) = 1 + (tip_scale − 1)·(3v² − 2v³) toward
the tips. With every factor 1 they are the paper's surfaces, computed by the very float
operations of the paper's formulas, so the paper's shapes give the same bytes as ever.

Design frame: z up, the cap centred at the origin, the back hanging below its rim on the y >= 0
side. One parameterization runs root -> tip: v = 0 is the crown on the cap and the joint on the
back; u is in the cap's units on both (a full turn is 1).

Arc lengths (for the flow chart, SPEC §5): a meridian of the cap is a quarter of the ellipse with
semi-axes ρ(u) = √(A²cos²2πu + B²sin²2πu) and C, the rim the ellipse (A cos 2πu, B sin 2πu):
incomplete elliptic integrals of the second kind (scipy's `ellipeinc`, exact to rounding). The
flared back's generator, of speed √((ρ(u)·r′(v))² + H²), is integrated by Gauss–Legendre.
Their inverses (`rim_parameter`, `strand_parameter`: a point of the flow chart back to (u, v))
are Newton's method on those arcs, whose derivatives are the speeds themselves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hairgen import shell
from hairgen.shell import TAU

# Gauss-Legendre nodes per panel of the back's arc length, and the most panels it is split into
GAUSS_NODES = 16
MAX_PANELS = 64
# Vertices integrated at once (bounds the (n, nodes) temporaries to a few MB)
CHUNK = 1 << 15
# The arcs' inverses: Newton steps at most, and the step (in u or v) below which they stop
NEWTON_STEPS = 60
NEWTON_TOL = 1e-14


@dataclass(frozen=True)
class Frame:
    """A surface point with RenderMan's un-normalized partials. Arrays (..., 3), metres.

    P the point, dPdu and dPdv the analytic partials, N the unit outward normal.
    """

    P: np.ndarray
    dPdu: np.ndarray
    dPdv: np.ndarray
    N: np.ndarray


def _vectors(shape, *components) -> np.ndarray:
    """Stack three broadcastable components into one (*shape, 3) array."""
    out = np.empty(shape + (3,))
    for k, c in enumerate(components):
        out[..., k] = c
    return out


def _frame(shape, f) -> Frame:
    """The Frame of a `shell` frame tuple f, broadcast to shape."""
    return Frame(*(_vectors(shape, *f[i:i + 3]) for i in (0, 3, 6, 9)))


def cap(u, v, radius: float, *, width: float = 1.0, depth: float = 1.0,
        height: float = 1.0) -> Frame:
    """Half-ellipsoid (A·sin(πv/2)cos(2πu), B·sin(πv/2)sin(2πu), C·cos(πv/2)), (A, B, C) =
    (width, depth, height)·R; u, v broadcastable (`shell.cap_frame`).

    The trigonometry is evaluated on u and v as given and broadcast only in the products, so
    a grid passed as u (1, S), v (C, 1) costs S + C sines, not S·C.
    """
    u, v = np.asarray(u, float), np.asarray(v, float)
    k = shell.constants(radius, width=width, depth=depth, cap_height=height)
    f = shell.cap_frame(*shell.turn(u), *shell.cap_factors(v), k)
    return _frame(np.broadcast_shapes(u.shape, v.shape), f)


def back_scale(v, tip_scale: float):
    """`shell.back_scale` of v, array-like."""
    return shell.back_scale(np.asarray(v, float), tip_scale)


def back(u, v, radius: float, height: float, *, width: float = 1.0, depth: float = 1.0,
         tip_scale: float = 1.0) -> Frame:
    """(A·r(v)·cos(2πu), B·r(v)·sin(2πu), −H·v), u in [0, ½], v = 0 at the joint
    (`shell.back_frame`)."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    k = shell.constants(radius, height, width, depth, tip_scale=tip_scale)
    r, dr = (1.0, 0.0) if tip_scale == 1.0 else shell.back_scale(v, tip_scale)
    f = shell.back_frame(*shell.turn(u), r, dr, v, k)
    return _frame(np.broadcast_shapes(u.shape, v.shape), f)


def cap_of(shape, u, v) -> Frame:
    """`cap` of a `config.Shape`."""
    c = shape.cap
    return cap(u, v, shape.radius, width=c.width, depth=c.depth, height=c.height)


def back_of(shape, u, v) -> Frame:
    """`back` of a `config.Shape`."""
    return back(u, v, shape.radius, shape.height, width=shape.cap.width, depth=shape.cap.depth,
                tip_scale=shape.back.tip_scale)


@dataclass(frozen=True)
class Grid:
    """The sampled surfaces.

    cap_u (S,) = j/S, j < S (u = 1 is u = 0); cap_v (C,) = i/C for rings i = 1..C (the pole,
    v = 0, is one vertex and kept apart); back_u (S/2 + 1,) = j/S, j <= S/2; back_v (B + 1,)
    = k/B, k = 0..B, row 0 being the joint. cap and back are Frames of shape (C, S, 3) and
    (B + 1, S/2 + 1, 3); crown is the cap's limit ring at v = 0, shape (S, 3), every point of it
    the pole.
    """

    radius: float
    height: float
    cap_u: np.ndarray
    cap_v: np.ndarray
    back_u: np.ndarray
    back_v: np.ndarray
    cap: Frame
    back: Frame
    crown: Frame


def sample(shape, sampling) -> Grid:
    """Sample both surfaces on the uniform grid of SPEC §1 (`config.Shape`, `config.Sampling`)."""
    s, c, b = sampling.segments, sampling.cap_rings, sampling.back_rings
    cap_u = np.arange(s) / s
    cap_v = np.arange(1, c + 1) / c
    back_u = np.arange(s // 2 + 1) / s
    back_v = np.arange(b + 1) / b
    return Grid(
        radius=shape.radius, height=shape.height, cap_u=cap_u, cap_v=cap_v, back_u=back_u,
        back_v=back_v,
        cap=cap_of(shape, cap_u[None, :], cap_v[:, None]),
        back=back_of(shape, back_u[None, :], back_v[:, None]),
        crown=cap_of(shape, cap_u, np.zeros(s)),
    )


# --- arc lengths ---------------------------------------------------------------------------


def _axes(shape) -> tuple[float, float, float]:
    c = shape.cap
    return c.width * shape.radius, c.depth * shape.radius, c.height * shape.radius


def _ellipse_arc(a, b, phi):
    """∫_0^φ √(a²cos²t + b²sin²t) dt, the arc of the ellipse (a sin t, b cos t) from t = 0,
    elementwise (broadcastable); a·E(φ | 1 − b²/a²)."""
    from scipy.special import ellipeinc

    a = np.asarray(a, float)
    return a * ellipeinc(phi, 1.0 - (b / a) ** 2)


def _meridian_radius(shape, u) -> np.ndarray:
    """ρ(u) = √(A²cos²2πu + B²sin²2πu): the cap's rim, and the back's top, at azimuth u (m)."""
    a, b, _ = _axes(shape)
    return np.hypot(a * np.cos(TAU * u), b * np.sin(TAU * u))


def cap_arc(shape, u, v) -> np.ndarray:
    """Arc length (m) of the cap's meridian at azimuth u from the crown to v, ∫_0^v |dPdv| dv:
    v·πR/2 on the paper's hemisphere."""
    a, b, c = _axes(shape)
    v = np.asarray(v, float)
    if a == b == c:
        return v * (0.5 * np.pi * c)
    return _ellipse_arc(_meridian_radius(shape, u), c, 0.5 * np.pi * v)


def back_arc(shape, u, v) -> np.ndarray:
    """Arc length (m) of the back's generator at azimuth u from the joint to v, ∫_0^v |dPdv| dv,
    |dPdv| = √((ρ(u)·r′(v))² + H²): v·H on a cylinder, else Gauss–Legendre.

    The integrand is analytic but for the complex roots of ρr′ = ±iH, t(1 − t) = ±iε with
    ε = H/(6|tip_scale − 1|·ρ): at |Im t| = |Im √(1 − 4iε)|/2. Panels no wider than twice that
    distance keep the 16-point rule's error near rounding (its convergence factor is then at
    least 1 + √2 per node pair), up to MAX_PANELS: a back shorter than ~5 % of its flare's
    width, which folds under any displacement along N (`config._check_folds`), gets less.
    """
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    h, k = shape.height, shape.back.tip_scale - 1.0
    if k == 0.0:
        return v * h
    a, b, _ = _axes(shape)
    eps = h / (6.0 * abs(k) * max(a, b))
    reach = abs((complex(1.0, -4.0 * eps) ** 0.5).imag) / 2.0
    panels = min(MAX_PANELS, max(1, math.ceil(0.5 / reach)))
    x, w = np.polynomial.legendre.leggauss(GAUSS_NODES)
    x = ((np.arange(panels)[:, None] + 0.5 * (x[None, :] + 1.0)) / panels).ravel()  # on [0, 1]
    w = np.tile(w / (2.0 * panels), panels)
    rho, v = _meridian_radius(shape, u).ravel(), v.ravel()
    out = np.empty(v.shape)
    for lo in range(0, len(v), CHUNK):
        t = v[lo:lo + CHUNK, None] * x[None, :]
        slope = (6.0 * k) * rho[lo:lo + CHUNK, None] * t * (1.0 - t)
        out[lo:lo + CHUNK] = v[lo:lo + CHUNK] * (np.sqrt(slope * slope + h * h) @ w)
    return out.reshape(u.shape)


def strand_coordinate(part: np.ndarray, u: np.ndarray, v: np.ndarray, shape) -> np.ndarray:
    """Arc length along a strand from the crown, as a fraction of the whole strand, (n,) in [0, 1].

    The strand at azimuth u runs crown -> joint (the cap's meridian, `cap_arc`) -> tips (the back's
    generator, `back_arc`); on the open front (u in (½, 1)), which has no back, the fraction is
    of the same length as at u − ½ (the shell is symmetric under u -> u + ½ but for the back), so
    the chart runs on continuously across u = ½ and u = 0. On the paper's shapes a meridian is
    πR/2 long and the back H. part (n,) is 0 on the cap (`mesh.CAP`).
    """
    part, u, v = np.asarray(part), np.asarray(u, float), np.asarray(v, float)
    a, b, c = _axes(shape)
    h, flared = shape.height, shape.back.tip_scale != 1.0
    on_cap = part == 0
    if a == b == c and not flared:  # both arcs are linear in v
        cap_len = 0.5 * np.pi * c
        return np.where(on_cap, v * cap_len, cap_len + v * h) / (cap_len + h)
    cap_len, back_len = _strand_lengths(shape, u)
    arc = np.empty(u.shape)
    arc[on_cap] = cap_arc(shape, u[on_cap], v[on_cap])
    arc[~on_cap] = cap_len[~on_cap] + back_arc(shape, u[~on_cap], v[~on_cap])
    return arc / (cap_len + back_len)


def _strand_lengths(shape, u: np.ndarray):
    """The lengths (m) of the cap's meridian, (n,), and of the back's generator, (n,) or H, at
    azimuths u (n,): the strands' lengths depend on u alone, so once per distinct u (a grid has
    S of them)."""
    column, which = np.unique(u, return_inverse=True)
    cap_len = np.broadcast_to(cap_arc(shape, column, np.ones_like(column)), column.shape)[which]
    if shape.back.tip_scale == 1.0:
        return cap_len, shape.height
    return cap_len, back_arc(shape, column, np.ones_like(column))[which]


def rim_coordinate(u: np.ndarray, shape) -> np.ndarray:
    """U: the arc length round the rim from u = 0 as a fraction of its perimeter, (n,) — u
    itself on a circular rim. Strictly increasing, U(u + ½) = U(u) + ½ (the ellipse's symmetry),
    so U(0) = 0, U(½) = ½ and U(1) = 1 as for u."""
    a, b, _ = _axes(shape)
    u = np.asarray(u, float)
    if a == b:
        return u
    # the rim (a cos φ, b sin φ) has speed √(a²sin²φ + b²cos²φ) = the arc of (b, a) in _ellipse_arc
    return _ellipse_arc(b, a, TAU * u) / rim_length(shape)


def rim_length(shape) -> float:
    """The rim ellipse's perimeter (m): 2πR on the paper's hemisphere."""
    a, b, _ = _axes(shape)
    if a == b:
        return 2.0 * np.pi * a
    return float(_ellipse_arc(b, a, TAU))


def mean_strand_length(shape, nodes: int = 256) -> float:
    """The mean length (m) of the strands that reach the tips (cap meridian + back generator),
    averaged over `rim_coordinate` (the chart's U): πR/2 + H on the paper's shapes.

    The length is a smooth function of u of period ½ (`strand_coordinate`), and so is the weight
    dU/du: the midpoint rule on [0, ½) converges geometrically; `nodes` gives rounding.
    """
    a, b, c = _axes(shape)
    if a == b:  # every strand has the same length
        cap_len = 0.5 * np.pi * c if a == c else float(cap_arc(shape, 0.0, 1.0))
        back_len = shape.height if shape.back.tip_scale == 1.0 else float(back_arc(shape, 0.0,
                                                                                   1.0))
        return cap_len + back_len
    u = (np.arange(nodes) + 0.5) / (2 * nodes)
    length = cap_arc(shape, u, np.ones(nodes)) + back_arc(shape, u, np.ones(nodes))
    weight = _rim_speed(a, b, u)
    return float(np.sum(length * weight) / np.sum(weight))


def _rim_speed(a: float, b: float, u) -> np.ndarray:
    """|dP/dφ| of the rim (a cos φ, b sin φ) at φ = 2πu: √(a²sin²φ + b²cos²φ) (m per radian)."""
    return np.hypot(a * np.sin(TAU * u), b * np.cos(TAU * u))


# --- the arcs inverted: a point of the flow chart back to (part, u, v) ---------------------


def rim_parameter(U, shape) -> np.ndarray:
    """u (n,) at rim coordinates U (n,): `rim_coordinate` inverted, U itself on a round rim.

    U(u) is the rim's arc from u = 0 over its perimeter P, increasing with dU/du = 2π·speed/P
    (`_rim_speed`), and U(k/4) = k/4 (the ellipse's quadrants are of equal length): Newton from
    u = U within the quarter turn holding U. rim_coordinate(u) is U to rounding.
    """
    a, b, _ = _axes(shape)
    U = np.asarray(U, float)
    if a == b:
        return U
    perimeter = rim_length(shape)
    quarter = np.floor(4.0 * U) / 4.0
    return _increasing_root(lambda u: rim_coordinate(u, shape),
                            lambda u: (TAU / perimeter) * _rim_speed(a, b, u),
                            U, quarter, quarter + 0.25, U)


def strand_parameter(u, s, shape) -> tuple[np.ndarray, np.ndarray]:
    """part (n,) int8 and v (n,) at strand coordinates s (n,) on the strands at azimuths u (n,):
    `strand_coordinate` inverted. s up to the joint's is on the cap, the joint itself the cap's
    v = 1 (mesh.py's convention); beyond it, the back (part 1).

    On the paper's shapes both arcs are linear in v: the closed form, whose strand coordinate
    is s to within two ulps. Else Newton on the arc from the crown (`cap_arc`) or the joint
    (`back_arc`), whose derivative is |dPdv|, from the linear guess within v in [0, 1]:
    strand_coordinate(part, u, v) is s to rounding.
    """
    u, s = np.asarray(u, float), np.asarray(s, float)
    a, b, c = _axes(shape)
    h, tip_scale = shape.height, shape.back.tip_scale
    if a == b == c and tip_scale == 1.0:
        cap_len = 0.5 * np.pi * c
        total = cap_len + h
        on_cap = s <= cap_len / total
        arc = s * total
        v = np.where(on_cap, arc / cap_len, (arc - cap_len) / h)
        return np.where(on_cap, 0, 1).astype(np.int8), v
    cap_len, back_len = _strand_lengths(shape, u)
    back_len = np.broadcast_to(back_len, u.shape)
    total = cap_len + back_len
    on_cap = s <= cap_len / total  # the joint's strand coordinate, as strand_coordinate has it
    arc = s * total
    v = np.empty(s.shape)
    uc, rho = u[on_cap], _meridian_radius(shape, u[on_cap])
    v[on_cap] = _increasing_root(
        lambda t: cap_arc(shape, uc, t),
        lambda t: (0.5 * np.pi) * np.hypot(rho * np.cos(0.5 * np.pi * t),
                                           c * np.sin(0.5 * np.pi * t)),
        arc[on_cap], 0.0, 1.0, np.clip(arc[on_cap] / cap_len[on_cap], 0.0, 1.0))
    ub, rho = u[~on_cap], _meridian_radius(shape, u[~on_cap])
    beyond = arc[~on_cap] - cap_len[~on_cap]
    v[~on_cap] = _increasing_root(
        lambda t: back_arc(shape, ub, t),
        lambda t: np.hypot(rho * back_scale(t, tip_scale)[1], h),
        beyond, 0.0, 1.0, np.clip(beyond / back_len[~on_cap], 0.0, 1.0))
    return np.where(on_cap, 0, 1).astype(np.int8), v


def _increasing_root(f, df, target, lo, hi, x):
    """x (n,) in [lo, hi] with f(x) = target (n,), for f increasing there with derivative df > 0:
    Newton from x (n,), a step that leaves the bracket replaced by its midpoint (the bracket
    closing in by f's sign at each step), until a step is under NEWTON_TOL."""
    x = np.array(x, float)
    lo, hi = np.broadcast_to(lo, x.shape), np.broadcast_to(hi, x.shape)
    for _ in range(NEWTON_STEPS):
        r = f(x) - target
        lo, hi = np.where(r < 0, x, lo), np.where(r > 0, x, hi)
        step = x - r / df(x)
        step = np.where((step >= lo) & (step <= hi), step, 0.5 * (lo + hi))
        done = np.abs(step - x) <= NEWTON_TOL
        x = step
        if done.all():
            break
    return x
