"""RenderMan noise() and the paper's 1/f sums (SPEC §2).

noise() is 3-D improved Perlin gradient noise (Perlin 2002: quintic fade, the 12 cube-edge
gradients picked by ``hash & 15``) mapped to [0, 1] with exactly 0.5 at integer lattice points,
as RenderMan's noise() is. The 1/f sum is

    noise_1/f(P) = amp · Σ_{o=0}^{octaves-1} g(noise(freq·2^o·P/R + offset_o)) / 2^o

with g(x) = x, 2x − 1 (``signed``) or |2x − 1| (``turbulence``).

Two implementations that must agree (tests/test_noise.py holds them to 1e-9; they perform the
same IEEE operations in the same order, so in practice they agree bit for bit):

- ``noise_reference``: plain numpy, written to be read against the formula.
- ``noise`` / ``fractal``: one numba kernel (a ``hairgen.jit.Kernel``), parallel over points,
  all octaves fused in one pass per point. numba is imported on first use only, so
  ``import hairgen.noise`` costs numpy alone; the compiled kernel is cached on disk.

Determinism: every output element depends on its own point only (no reduction across points or
threads), so results are bit-identical for any thread count.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen.errors import BuildError
from hairgen.jit import Kernel, prange

# The permutation: numpy.random.Generator(numpy.random.PCG64(1999)).permutation(256), generated
# once with numpy 2.4 and frozen here, because numpy does not promise that Generator streams stay
# the same across versions and SPEC §6 promises byte-identical assets for a config and seed.
# (1999: the year of the paper.) Changing one entry changes every asset; tests pin values.
PERMUTATION = np.array([
    201, 227, 12, 120, 40, 84, 212, 94, 14, 184, 20, 93, 56, 109, 158, 140, 10, 138, 58, 248,
    149, 123, 30, 95, 180, 235, 54, 187, 52, 175, 250, 146, 160, 108, 0, 32, 39, 192, 247, 11,
    177, 161, 100, 128, 226, 133, 209, 64, 51, 167, 97, 151, 45, 66, 148, 190, 13, 121, 117, 77,
    61, 4, 69, 214, 48, 3, 96, 57, 86, 204, 219, 202, 22, 157, 114, 239, 200, 225, 53, 152, 240,
    59, 249, 246, 125, 216, 122, 222, 41, 46, 129, 65, 236, 101, 111, 164, 24, 82, 112, 2, 137,
    7, 142, 29, 210, 104, 18, 255, 16, 21, 34, 43, 28, 242, 31, 113, 8, 243, 27, 119, 155, 80,
    183, 238, 5, 26, 237, 23, 37, 205, 197, 224, 67, 42, 251, 165, 245, 217, 35, 253, 199, 185,
    135, 198, 25, 176, 9, 118, 144, 74, 172, 6, 141, 159, 181, 231, 15, 170, 232, 244, 70, 105,
    228, 131, 62, 115, 106, 88, 196, 127, 44, 87, 174, 38, 221, 233, 213, 75, 98, 230, 171, 89,
    139, 33, 71, 211, 195, 220, 85, 215, 134, 241, 178, 68, 206, 78, 132, 194, 150, 154, 153, 17,
    229, 166, 169, 147, 173, 60, 49, 182, 186, 223, 116, 162, 81, 189, 143, 126, 124, 208, 90,
    145, 47, 218, 76, 110, 168, 191, 63, 50, 102, 179, 83, 136, 252, 36, 19, 203, 73, 254, 1,
    207, 107, 99, 188, 91, 163, 156, 55, 103, 130, 72, 193, 92, 234, 79,
], dtype=np.int64)
PERMUTATION.flags.writeable = False

# Doubled so that P[P[P[i] + j] + k] needs no wrap for i, j, k in 0..256 (Perlin's trick);
# uint8 keeps the kernel's table in 8 cache lines.
TABLE = np.concatenate([PERMUTATION, PERMUTATION]).astype(np.uint8)
TABLE.flags.writeable = False

# Perlin's 16 gradients: the 12 cube edges (±1, ±1, 0), (±1, 0, ±1), (0, ±1, ±1) in the order
# his grad(hash & 15) uses, then four repeated to fill 16 slots. The four extras sum to zero, so
# the mean gradient, and with it the mean of the signed noise, is still zero.
GRADIENTS = np.array([
    [1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0],
    [1, 0, 1], [-1, 0, 1], [1, 0, -1], [-1, 0, -1],
    [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1],
    [1, 1, 0], [0, -1, 1], [-1, 1, 0], [0, -1, -1],
], dtype=np.float64)
GRADIENTS.flags.writeable = False
GX, GY, GZ = (np.ascontiguousarray(GRADIENTS[:, k]) for k in range(3))

# The range bound. Raw noise is n(p) = Σ_c w_c(p)·(g_c·(p − c)) over the cell's 8 corners c, with
# fade-weighted trilinear weights w_c ≥ 0, Σ w_c = 1. Whatever gradient the permutation gives a
# corner, |g·d| ≤ h(d) := the sum of the two largest |d_i| (the best of the 12 edge gradients),
# so |n(p)| ≤ F(p) := Σ_c w_c(p)·h(p − c) for every permutation table. F's maximum over the cell
# is 1.0363538112… (numerical optimisation; at (1/2, 0.4815, 0.3553) and its mirror images: the
# ~1.036 usually quoted for improved noise). A branch-and-bound over boxes proves F ≤ 1.0364 on
# the whole cell (on a box, h ≤ its corner-wise maximum H_c, and Σ_c w_c·H_c is multilinear in
# the three fade values, so its maximum is at one of the box's vertices; 6.7M boxes down to width
# 6e-5; tests/test_noise.py carries the procedure). So |n| ≤ 1.0364, a margin of 4.6e-5 that no
# float rounding (≈1e-15) can use up, and noise = 0.5 + n·0.5/NOISE_BOUND ∈ [2.2e-5, 1 − 2.2e-5]
# ⊂ [0, 1] with no clipping. The bound is tight for this table: a scan of all 256³ cells finds
# n = −1.0363538 at (133.6447, 50.5, 204.5185), noise 2.23e-5 (the largest is 0.99971).
NOISE_BOUND = 1.0364
HALF_OVER_BOUND = 0.5 / NOISE_BOUND

MODE_PLAIN, MODE_SIGNED, MODE_TURBULENCE = 0, 1, 2


def fade(t: np.ndarray) -> np.ndarray:
    """Perlin's quintic 6t⁵ − 15t⁴ + 10t³ (C² at t = 0, 1), written as Horner's form."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _points(p, what: str = "p") -> np.ndarray:
    a = np.ascontiguousarray(p, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise BuildError(f"noise: {what} must have shape (n, 3), found {a.shape}")
    return a


def noise_reference(p) -> np.ndarray:
    """Improved Perlin noise in [0, 1], 0.5 at integer points: the plain reference.

    p: (n, 3) float64, lattice units. Returns (n,) float64. A point with a non-finite
    coordinate gives NaN. Same arithmetic as the fast kernel, step by step.
    """
    p = _points(p)
    finite = np.isfinite(p).all(axis=1)
    p = np.where(finite[:, None], p, 0.0)
    cell = np.floor(p)
    t = p - cell                                       # position in the cell, [0, 1)
    # The lattice index mod 256 (the noise's period), taken in floating point where it is exact
    # for every finite cell (int64 could not hold a cell of 1e20; the kernel computes it as
    # c − 256·floor(c/256), the same exact number).
    i = np.mod(cell, 256.0).astype(np.int64)
    f = fade(t)

    def corner(cx, cy, cz):
        h = TABLE[TABLE[TABLE[i[:, 0] + cx] + i[:, 1] + cy] + i[:, 2] + cz] & 15
        g = GRADIENTS[h]
        d = t - np.array([cx, cy, cz], dtype=np.float64)
        return g[:, 0] * d[:, 0] + g[:, 1] * d[:, 1] + g[:, 2] * d[:, 2]

    def lerp(w, a, b):
        return a + w * (b - a)

    fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
    x00 = lerp(fx, corner(0, 0, 0), corner(1, 0, 0))
    x10 = lerp(fx, corner(0, 1, 0), corner(1, 1, 0))
    x01 = lerp(fx, corner(0, 0, 1), corner(1, 0, 1))
    x11 = lerp(fx, corner(0, 1, 1), corner(1, 1, 1))
    n = lerp(fz, lerp(fy, x00, x10), lerp(fy, x01, x11))
    out = 0.5 + n * HALF_OVER_BOUND
    out[~finite] = np.nan
    return out


def noise_at(x, y, z, perm, gx, gy, gz, half_over_bound):
    """noise() at one finite lattice point (x, y, z): the body of noise_reference for one point,
    in the same operation order. A helper of the compiled kernels (`_fractal_kernel`, and the
    bake's surface through `fractal_at`, which evaluates the noise at points of its own).

    Indices are uint64 so that numba emits no negative-index wraparound tests (a hot loop); the
    constants `one` and `m` are uint64 because numba, like numpy, turns uint64 + int64 into
    float64.
    """
    one = np.uint64(1)
    m = np.uint64(15)
    # np.floor, not math.floor: in numba math.floor returns int64, which overflows.
    cx = np.floor(x)
    cy = np.floor(y)
    cz = np.floor(z)
    tx = x - cx
    ty = y - cy
    tz = z - cz
    ix = np.uint64(cx - 256.0 * np.floor(cx * 0.00390625))     # cell mod 256, exact
    iy = np.uint64(cy - 256.0 * np.floor(cy * 0.00390625))
    iz = np.uint64(cz - 256.0 * np.floor(cz * 0.00390625))
    fx = tx * tx * tx * (tx * (tx * 6.0 - 15.0) + 10.0)
    fy = ty * ty * ty * (ty * (ty * 6.0 - 15.0) + 10.0)
    fz = tz * tz * tz * (tz * (tz * 6.0 - 15.0) + 10.0)
    a = np.uint64(perm[ix]) + iy
    b = np.uint64(perm[ix + one]) + iy
    aa = np.uint64(perm[a]) + iz
    ab = np.uint64(perm[a + one]) + iz
    ba = np.uint64(perm[b]) + iz
    bb = np.uint64(perm[b + one]) + iz
    ux = tx - 1.0
    uy = ty - 1.0
    uz = tz - 1.0
    h = np.uint64(perm[aa]) & m
    g000 = gx[h] * tx + gy[h] * ty + gz[h] * tz
    h = np.uint64(perm[ba]) & m
    g100 = gx[h] * ux + gy[h] * ty + gz[h] * tz
    h = np.uint64(perm[ab]) & m
    g010 = gx[h] * tx + gy[h] * uy + gz[h] * tz
    h = np.uint64(perm[bb]) & m
    g110 = gx[h] * ux + gy[h] * uy + gz[h] * tz
    h = np.uint64(perm[aa + one]) & m
    g001 = gx[h] * tx + gy[h] * ty + gz[h] * uz
    h = np.uint64(perm[ba + one]) & m
    g101 = gx[h] * ux + gy[h] * ty + gz[h] * uz
    h = np.uint64(perm[ab + one]) & m
    g011 = gx[h] * tx + gy[h] * uy + gz[h] * uz
    h = np.uint64(perm[bb + one]) & m
    g111 = gx[h] * ux + gy[h] * uy + gz[h] * uz
    x00 = g000 + fx * (g100 - g000)
    x10 = g010 + fx * (g110 - g010)
    x01 = g001 + fx * (g101 - g001)
    x11 = g011 + fx * (g111 - g011)
    y0 = x00 + fy * (x10 - x00)
    y1 = x01 + fy * (x11 - x01)
    return 0.5 + (y0 + fz * (y1 - y0)) * half_over_bound


def fractal_at(px, py, pz, scales, weights, offsets, mode, amp, perm, gx, gy, gz,
                half_over_bound):
    """amp · Σ_o weights[o]·g(noise(scales[o]·p + offsets[o])) at one point p; NaN where a
    coordinate (or its scaling) is not finite. See fractal()."""
    total = 0.0
    for o in range(scales.shape[0]):
        x = px * scales[o] + offsets[o, 0]
        y = py * scales[o] + offsets[o, 1]
        z = pz * scales[o] + offsets[o, 2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            total = math.nan                       # non-finite point (or overflow)
            break
        v = noise_at(x, y, z, perm, gx, gy, gz, half_over_bound)
        if mode == MODE_TURBULENCE:
            v = abs(2.0 * v - 1.0)
        elif mode == MODE_SIGNED:
            v = 2.0 * v - 1.0
        total += v * weights[o]
    return amp * total


def _fractal_kernel(p, scales, weights, offsets, mode, amp, perm, gx, gy, gz, half_over_bound,
                    out):
    """out[i] = amp · Σ_o weights[o]·g(noise(scales[o]·p[i] + offsets[o])); see fractal().
    The octave loop of `fractal_at`, written out here because a parallel loop runs it faster
    than one calling that helper, inlined or not."""
    n_octaves = scales.shape[0]
    for i in prange(p.shape[0]):  # parallel over points once compiled
        total = 0.0
        for o in range(n_octaves):
            x = p[i, 0] * scales[o] + offsets[o, 0]
            y = p[i, 1] * scales[o] + offsets[o, 1]
            z = p[i, 2] * scales[o] + offsets[o, 2]
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
                total = math.nan                       # non-finite point (or overflow)
                break
            v = noise_at(x, y, z, perm, gx, gy, gz, half_over_bound)
            if mode == MODE_TURBULENCE:
                v = abs(2.0 * v - 1.0)
            elif mode == MODE_SIGNED:
                v = 2.0 * v - 1.0
            total += v * weights[o]
        out[i] = amp * total


# the helpers of every kernel that evaluates the 1/f noise (hairgen.jit.Kernel's helpers)
FRACTAL_HELPERS = (fractal_at, noise_at)


def _signature(t):
    """One explicit signature with read-only inputs: writable arrays convert to it, so the
    read-only arrays of a Mesh (hairgen.mesh) do not trigger a second multi-second compile, and
    the kernel compiles (or loads from the cache) when first needed, not mid-call."""
    points = t.Array(t.float64, 2, "C", readonly=True)
    f8 = t.Array(t.float64, 1, "C", readonly=True)
    return t.void(points, f8, f8, points, t.int64, t.float64,
                  t.Array(t.uint8, 1, "C", readonly=True), f8, f8, f8, t.float64,
                  t.Array(t.float64, 1, "C"))


_fractal = Kernel(_fractal_kernel, _signature, helpers=FRACTAL_HELPERS, parallel=True,
                  fastmath=False, nogil=True)


def _run(p, scales, weights, offsets, mode, amp) -> np.ndarray:
    out = np.empty(p.shape[0], dtype=np.float64)
    _fractal(p, scales, weights, offsets, mode, float(amp), TABLE, GX, GY, GZ, HALF_OVER_BOUND,
             out)  # a parallel Kernel: its call holds jit.parallel_launch
    return out


_ONE = np.ones(1)
_ZERO_OFFSET = np.zeros((1, 3))


def noise(p) -> np.ndarray:
    """Improved Perlin noise in [0, 1], 0.5 at integer points: the fast path.

    p: (n, 3) float64, lattice units. Returns (n,) float64; NaN where a coordinate is not
    finite. Equal to noise_reference(p) (same operations in the same order).
    """
    return _run(_points(p), _ONE, _ONE, _ZERO_OFFSET, MODE_PLAIN, 1.0)


def octave_offsets(rng: np.random.Generator, octaves: int) -> np.ndarray:
    """Per-octave lattice offsets offset_o of SPEC §2, (octaves, 3) float64, lattice units.

    Uniform in [0, 256)³: 256 is the noise's period, so an offset is a uniformly random window
    onto the same stationary field and the seed changes the pattern, never its statistics. With
    continuous offsets no two octaves share a lattice (that needs offset_o ≡ 2^o·offset_0 mod 1
    in every coordinate: probability zero), and P = 0 is not a lattice point of any octave.
    """
    if not isinstance(octaves, (int, np.integer)) or octaves < 1:
        raise BuildError(f"noise: octaves must be a whole number >= 1, found {octaves!r}")
    return rng.uniform(0.0, 256.0, size=(int(octaves), 3))


def fractal(p_over_r, amp: float, freq: float, octaves: int, signed: bool, turbulence: bool,
            offsets) -> np.ndarray:
    """noise_1/f of SPEC §2: amp · Σ_{o<octaves} g(noise(freq·2^o·p + offsets[o])) / 2^o.

    p_over_r: (n, 3) float64, the undisplaced points in units of R. offsets: (≥ octaves, 3)
    from octave_offsets. g(x) = |2x − 1| if turbulence (it wins over signed: turbulence is the
    absolute value of the signed noise), else 2x − 1 if signed, else x. Returns (n,) float64 in
    the units of amp; NaN where a point is not finite.
    """
    p = _points(p_over_r, "p_over_r")
    offsets = np.ascontiguousarray(offsets, dtype=np.float64)
    if not isinstance(octaves, (int, np.integer)) or octaves < 1:
        raise BuildError(f"noise: octaves must be a whole number >= 1, found {octaves!r}")
    if offsets.ndim != 2 or offsets.shape[1] != 3 or offsets.shape[0] < octaves:
        raise BuildError(f"noise: offsets must have shape ({octaves}, 3), found {offsets.shape}")
    if not (math.isfinite(amp) and math.isfinite(freq) and np.isfinite(offsets).all()):
        raise BuildError("noise: amp, freq and offsets must be finite")
    scales, weights, offsets, mode, amp = _octaves(amp, freq, octaves, signed, turbulence,
                                                   offsets)
    return _run(p, scales, weights, offsets, mode, amp)


def _octaves(amp, freq, octaves, signed, turbulence, offsets):
    """(scales, weights, offsets, mode, amp) of the octave loop: freq·2^o, 2^−o, offsets[:octaves]
    contiguous, the mode of g and amp as a float."""
    o = np.arange(octaves, dtype=np.float64)
    scales = freq * 2.0**o                             # exact: powers of two
    weights = 0.5**o
    mode = MODE_TURBULENCE if turbulence else MODE_SIGNED if signed else MODE_PLAIN
    return scales, weights, np.ascontiguousarray(offsets[:octaves], np.float64), mode, float(amp)


def fractal_args(noise_cfg, offsets) -> tuple:
    """The arguments `fractal_at` (and `noise_gradient.fractal_grad_at`) take after the point,
    for `displacement.noise` (hairgen.config.Noise) and its offsets: (scales, weights, offsets,
    mode, amp, the permutation table, the gradients' x, y, z, HALF_OVER_BOUND)."""
    n = noise_cfg
    return (*_octaves(n.amp, n.freq, n.octaves, n.signed, n.turbulence, offsets), TABLE, GX,
            GY, GZ, HALF_OVER_BOUND)


def fractal_1f(p_over_r, noise_cfg, offsets) -> np.ndarray:
    """fractal() with the SPEC §2 config section `displacement.noise` (hairgen.config.Noise)."""
    return fractal(p_over_r, noise_cfg.amp, noise_cfg.freq, noise_cfg.octaves,
                   noise_cfg.signed, noise_cfg.turbulence, offsets)
