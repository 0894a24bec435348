"""The hair shell of SPEC §1-§3 at a point: the one evaluation of the base surfaces, the paper's
displacement and the weld's correction that the grid stages and the bake share.

Every function here is plain arithmetic on its arguments, written so that it runs two ways with
the same operations in the same order: on numpy arrays (broadcastable; `surfaces.sample`,
`displace.displace` and `weld.weld` evaluate it on the (u, v) grid), and on float64 scalars
compiled by numba as helpers of a `hairgen.jit.Kernel` (`bake.surface` evaluates it at texels).

A frame is a 12-tuple (P, dPdu, dPdv, N), three components each, metres: RenderMan's
un-normalized partials and the unit outward normal (SPEC §1). The shape constants `k` are the
(11,) float64 array of `constants`, indexed by the names below.
"""

from __future__ import annotations

import numpy as np

TAU = 2.0 * np.pi

# indices into the shape constants (`constants`)
RADIUS, AXIS_A, AXIS_B, AXIS_C, LENGTH, WIDTH, DEPTH, HEIGHT, TIP_SCALE, SPHERE, ROUND_BACK = \
    range(11)


def constants(radius: float, height: float = 0.0, width: float = 1.0, depth: float = 1.0,
              cap_height: float = 1.0, tip_scale: float = 1.0) -> np.ndarray:
    """(11,) float64: R, the cap's semi-axes A = width·R, B = depth·R, C = cap_height·R, the
    back's length H, the three factors, tip_scale, and whether the cap is a sphere and the back
    round (1.0 or 0.0), which pick the paper's own formulas."""
    return np.array([radius, width * radius, depth * radius, cap_height * radius, height, width,
                     depth, cap_height, tip_scale, float(width == depth == cap_height),
                     float(width == depth)])


def constants_of(shape) -> np.ndarray:
    """`constants` of a `config.Shape`."""
    c = shape.cap
    return constants(shape.radius, shape.height, c.width, c.depth, c.height,
                     shape.back.tip_scale)


def terms(config_terms) -> np.ndarray:
    """(k, 2) float64 (freq, amp) of config terms (`displacement.waves`, `locks`, `sway`)."""
    return np.array([[t.freq, t.amp] for t in config_terms], float).reshape(-1, 2)


def turn(u):
    """(sin 2πu, cos 2πu): the azimuth's factors of both parts."""
    return np.sin(TAU * u), np.cos(TAU * u)


def cap_factors(v):
    """(sin πv/2, cos πv/2): the cap's factors in v."""
    return np.sin(0.5 * np.pi * v), np.cos(0.5 * np.pi * v)


def back_scale(v, tip_scale):
    """r(v) = 1 + (tip_scale − 1)·(3v² − 2v³) and r′(v) = 6·(tip_scale − 1)·v(1 − v): the back's
    width relative to the rim, 1 at the joint (with r′(0) = 0: no crease) and tip_scale at the
    tips. Between 1 and tip_scale, so positive for tip_scale > 0."""
    k = tip_scale - 1.0
    return 1.0 + k * (v * v * (3.0 - 2.0 * v)), (6.0 * k) * v * (1.0 - v)


def unit(x, y, z):
    """(x, y, z) / |(x, y, z)|, the squares summed in the order numpy's einsum sums them."""
    length = np.sqrt((x * x + z * z) + y * y)
    return x / length, y / length, z / length


def cap_frame(su, cu, sv, cv, k):
    """The cap's frame: (A·sin(πv/2)cos(2πu), B·sin(πv/2)sin(2πu), C·cos(πv/2)) and its partials
    from su, cu = `turn(u)` and sv, cv = `cap_factors(v)`.

    N is dPdv × dPdu normalized: that cross product is (π²/2)·ABC·sin(πv/2) times
    (sin(πv/2)cos(2πu)/A, sin(πv/2)sin(2πu)/B, cos(πv/2)/C), the ellipsoid's gradient, whose
    direction stays defined at the pole. On a sphere it is the unit point itself.
    """
    a, b, c = k[AXIS_A], k[AXIS_B], k[AXIS_C]
    nx, ny, nz = sv * cu, sv * su, cv
    if k[SPHERE] != 0.0:
        normal = (nx, ny, nz)
    else:
        normal = unit(sv * cu / k[WIDTH], sv * su / k[DEPTH], cv / k[HEIGHT])
    return (nx * a, ny * b, nz * c,
            (-TAU * a) * sv * su, (TAU * b) * sv * cu, 0.0,
            (0.5 * np.pi * a) * cv * cu, (0.5 * np.pi * b) * cv * su, (-0.5 * np.pi * c) * sv,
            ) + normal


def back_frame(su, cu, r, dr, v, k):
    """The back's frame: (A·r(v)·cos(2πu), B·r(v)·sin(2πu), −H·v) and its partials from su, cu =
    `turn(u)` and r, dr = `back_scale(v)` (unused on the paper's cylinder, tip_scale 1).

    N is dPdv × dPdu normalized: 2π·r·ABH times (cos(2πu)/A, sin(2πu)/B, r′(v)/H), away from the
    axis; on a circular cylinder the unit (cos 2πu, sin 2πu, 0).
    """
    a, b, h = k[AXIS_A], k[AXIS_B], k[LENGTH]
    if k[TIP_SCALE] == 1.0:
        if k[ROUND_BACK] != 0.0:
            normal = (cu, su, 0.0)
        else:
            normal = unit(cu / k[WIDTH], su / k[DEPTH], 0.0)
        return (a * cu, b * su, -h * v, (-TAU * a) * su, (TAU * b) * cu, 0.0,
                0.0, 0.0, -h) + normal
    return (a * r * cu, b * r * su, -h * v, (-TAU * a) * r * su, (TAU * b) * r * cu, 0.0,
            a * dr * cu, b * dr * su, -h) + unit(cu / k[WIDTH], su / k[DEPTH],
                                                 k[RADIUS] * dr / h)


def sines(freq_amp, t):
    """Σ sin(2π·freq·t)·amp over the rows (freq, amp) of freq_amp (k, 2) (`terms`)."""
    total = 0.0
    for i in range(freq_amp.shape[0]):
        total = total + np.sin(TAU * freq_amp[i, 0] * t) * freq_amp[i, 1]
    return total


def displaced(f, along, sway, noise_value, alpha, flow, swayed):
    """D = α·(dPdv [flow] + V_w + N·noise_1/f(P)) of SPEC §2 at the frame f, as (x, y, z):
    along = waves(v) + locks(u), sway = sway(v) (used where swayed), noise_value the 1/f noise
    at the undisplaced point (0.0 without noise)."""
    n = alpha * (along + noise_value)
    dx, dy, dz = n * f[9], n * f[10], n * f[11]
    if swayed:
        s = alpha * sway
        dx, dy, dz = dx + s * f[3], dy + s * f[4], dz + s * f[5]
    if flow:
        dx, dy, dz = dx + alpha * f[6], dy + alpha * f[7], dz + alpha * f[8]
    return dx, dy, dz


def ease(distance, blend):
    """The weld's C¹ weight (SPEC §3): 1 at distance 0, 0 from distance `blend` on, w(t) =
    1 − (3t² − 2t³) at t = distance/blend; 1 only at 0 when blend = 0."""
    if blend <= 0.0:
        return 1.0 * (distance <= 0.0)
    t = np.minimum(np.maximum(distance / blend, 0.0), 1.0)
    return 1.0 - t * t * (3.0 - 2.0 * t)


def welded(p, d, w_joint, target, w_pole, pole):
    """One coordinate of the welded point X = P + D + w_joint·(target − D) + w_pole·(pole − D)
    (SPEC §3): the displacement eased into the joint's shared value and the pole's."""
    return p + d + w_joint * (target - d) + w_pole * (pole - d)


def rim_target(rim, joint_half, joint_zero, u, blend):
    """One coordinate of the cap's weld target at its rim and its reach, (target, reach): the
    joint's shared value on u <= ½; on the open front (u in (½, 1)) the rim's own displacement
    plus the two end corrections (joint − rim at u = ½ and u = 0) fading out over blend/4, the
    same arc length as the v-band (the rim being 4x longer than a meridian)."""
    fa, fb = ease(u - 0.5, blend / 4.0), ease(1.0 - u, blend / 4.0)
    return rim + (fa * joint_half + fb * joint_zero), fa + fb


# --- the conform (SPEC §11): the base surface lifted off a character's head -----------------
#
# The conformed point is P' = P + g(P)·E(P): g >= 0 a tensor-product cubic B-spline on a lattice
# of 3-D space (so one smooth function of the point, whatever part, meridian, joint or pole it
# lies on) and E a C¹ outward field, the ellipsoid's unit gradient above the rim fading into the
# back's horizontal one below it. P -> P' is then a C¹ map of space, so the conformed shell is
# as smooth as the base one, its partials (I + J)·dPdu and (I + J)·dPdv with J the Jacobian of
# g·E, and its normal the cofactor of I + J applied to N (what dP'dv × dP'du is, defined at
# the pole too).

# indices into a conform's lattice constants (`hairgen.head.conform.Lift.lattice`)
LIFTED, ORIGIN_X, ORIGIN_Y, ORIGIN_Z, PER_STEP, LIFT_A, LIFT_B, LIFT_C, FADE = range(9)


def bspline(t):
    """The uniform cubic B-spline's four weights at t in [0, 1) of a cell, and their
    derivatives in t: the nodes below, at, after and two after the cell's first corner."""
    s = 1.0 - t
    t2 = t * t
    return ((s * s * s / 6.0, (3.0 * t2 * t - 6.0 * t2 + 4.0) / 6.0,
             (-3.0 * t2 * t + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t2 * t / 6.0),
            (-0.5 * s * s, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2))


def lattice_cell(x, origin, per_step, n):
    """(first node's index, the fraction within the cell) of coordinate x on a lattice axis of
    n nodes, clamped to the cells whose four nodes exist."""
    t = (x - origin) * per_step
    i = np.minimum(np.maximum(np.floor(t), 1.0), n - 3.0)
    return np.int64(i) - 1, t - i


def lift(x, y, z, coef, lattice):
    """(g, ∂g/∂x, ∂g/∂y, ∂g/∂z) at the points (x, y, z), metres: the cubic B-spline of the
    coefficients coef (nx, ny, nz) on the lattice of `lattice` (origin, nodes per metre)."""
    per = lattice[PER_STEP]
    i, fx = lattice_cell(x, lattice[ORIGIN_X], per, coef.shape[0])
    j, fy = lattice_cell(y, lattice[ORIGIN_Y], per, coef.shape[1])
    k, fz = lattice_cell(z, lattice[ORIGIN_Z], per, coef.shape[2])
    wx, dx = bspline(fx)
    wy, dy = bspline(fy)
    wz, dz = bspline(fz)
    g = gx = gy = gz = 0.0
    for a in range(4):
        for b in range(4):
            w, wdx, wdy = wx[a] * wy[b], dx[a] * wy[b], wx[a] * dy[b]
            for c in range(4):
                q = coef[i + a, j + b, k + c]
                g = g + (w * wz[c]) * q
                gx = gx + (wdx * wz[c]) * q
                gy = gy + (wdy * wz[c]) * q
                gz = gz + (w * dz[c]) * q
    return g, gx * per, gy * per, gz * per


def outward(x, y, z, lattice):
    """(E, d, |m|): the conform's direction E = m/|m| at (x, y, z), m = (x/A², y/B², ζ(z)) with
    ζ = z/C² above the rim fading C¹ to 0 a distance `FADE` below it, and d = ∂m/∂(x, y, z),
    the diagonal of m's Jacobian (so E's is (I − E·Eᵀ)·diag(d)/|m|)."""
    a, b, c, fade = lattice[LIFT_A], lattice[LIFT_B], lattice[LIFT_C], lattice[FADE]
    # s = 1 above the rim, so there ζ = z/C² and ζ′ = 1/C² exactly
    s = np.minimum(np.maximum(1.0 + z / fade, 0.0), 1.0)
    zeta = z / (c * c) * (s * s)
    dzeta = s * (3.0 * s - 2.0) / (c * c)
    mx, my = x / (a * a), y / (b * b)
    length = np.sqrt(mx * mx + my * my + zeta * zeta)
    return (mx / length, my / length, zeta / length), (1.0 / (a * a), 1.0 / (b * b), dzeta), \
        length


def lifted(t0, t1, t2, e, d, gl, grad):
    """(I + J)·t for a tangent t of the base surface, J the Jacobian of g·E:
    t + E·(∇g·t) + (g/|m|)·(d∘t − E·(E·(d∘t)))."""
    s0, s1, s2 = d[0] * t0, d[1] * t1, d[2] * t2
    along = grad[0] * t0 + grad[1] * t1 + grad[2] * t2
    across = e[0] * s0 + e[1] * s1 + e[2] * s2
    return (t0 + e[0] * along + gl * (s0 - e[0] * across),
            t1 + e[1] * along + gl * (s1 - e[1] * across),
            t2 + e[2] * along + gl * (s2 - e[2] * across))


def conformed(f, g, gx, gy, gz, lattice):
    """The conformed frame (P', dP'du, dP'dv, N') of the base frame f where the lift is g with
    gradient (gx, gy, gz) at f's point (`lift`). Where g and its gradient are all 0 the caller
    keeps f itself, so a shell far from the head is exactly the unconformed one."""
    e, d, length = outward(f[0], f[1], f[2], lattice)
    gl, grad = g / length, (gx, gy, gz)
    du = lifted(f[3], f[4], f[5], e, d, gl, grad)
    dv = lifted(f[6], f[7], f[8], e, d, gl, grad)
    # the columns of I + J, whose cofactor takes N to the normal of the lifted surface
    c0 = lifted(1.0, 0.0, 0.0, e, d, gl, grad)
    c1 = lifted(0.0, 1.0, 0.0, e, d, gl, grad)
    c2 = lifted(0.0, 0.0, 1.0, e, d, gl, grad)
    n0, n1, n2 = f[9], f[10], f[11]
    nx = (n0 * (c1[1] * c2[2] - c1[2] * c2[1]) + n1 * (c2[1] * c0[2] - c2[2] * c0[1])
          + n2 * (c0[1] * c1[2] - c0[2] * c1[1]))
    ny = (n0 * (c1[2] * c2[0] - c1[0] * c2[2]) + n1 * (c2[2] * c0[0] - c2[0] * c0[2])
          + n2 * (c0[2] * c1[0] - c0[0] * c1[2]))
    nz = (n0 * (c1[0] * c2[1] - c1[1] * c2[0]) + n1 * (c2[0] * c0[1] - c2[1] * c0[0])
          + n2 * (c0[0] * c1[1] - c0[1] * c1[0]))
    return (f[0] + g * e[0], f[1] + g * e[1], f[2] + g * e[2]) + du + dv + unit(nx, ny, nz)
