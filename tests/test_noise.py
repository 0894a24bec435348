"""hairgen.noise: RenderMan noise() and the 1/f sums of SPEC §2.

The fast numba path is checked against noise_reference (plain numpy), and noise_reference is
checked against the formula: hand-computed values, exact 0.5 at lattice points, the range bound,
continuity. The octave sum is checked against a sum assembled here from noise_reference calls.
"""

import itertools
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from hairgen import noise as hn
from hairgen.config import Noise
from hairgen.errors import BuildError


def rng(seed=0):
    return np.random.default_rng(seed)


def signed_of(v):
    return 2.0 * v - 1.0


# --- the table ----------------------------------------------------------------------------

def test_permutation_is_a_frozen_permutation_of_256():
    assert sorted(hn.PERMUTATION.tolist()) == list(range(256))
    assert hn.PERMUTATION[:4].tolist() == [201, 227, 12, 120]
    assert not hn.PERMUTATION.flags.writeable
    # the doubled table that P[P[P[i] + j] + k] indexes
    assert np.array_equal(hn.TABLE, np.concatenate([hn.PERMUTATION, hn.PERMUTATION]))


def test_gradients_are_the_12_cube_edges_with_zero_mean():
    edges = {tuple(g) for g in itertools.product((-1, 0, 1), repeat=3) if sum(map(abs, g)) == 2}
    assert {tuple(g) for g in hn.GRADIENTS.astype(int).tolist()} == edges
    assert np.array_equal(hn.GRADIENTS.sum(axis=0), [0, 0, 0])


# --- hand-computed values -------------------------------------------------------------------

# p = (0.25, 0.5, 0.75): cell (0, 0, 0), t = p, fade(1/4) = 53/512, fade(1/2) = 1/2,
# fade(3/4) = 459/512 (e.g. (1/4)³·((1/4)(6/4 − 15) + 10) = (1/64)(53/8) = 53/512).
# Hash of corner c: P[P[P[X+cx]+Y+cy]+Z+cz] & 15, e.g. corner 000: P[0] = 201, P[201] = 17,
# P[17] = 138, 138 & 15 = 10 → g = (0, 1, −1). The corners' gradients and g·(t − c):
#   000 g=( 0, 1,-1) d=( .25, .5, .75) → −0.25      001 g=( 0, 1,-1) d=( .25, .5,−.25) →  0.75
#   100 g=(-1, 1, 0) d=(−.75, .5, .75) →  1.25      101 g=( 1,-1, 0) d=(−.75, .5,−.25) → −1.25
#   010 g=( 1,-1, 0) d=( .25,−.5, .75) →  0.75      011 g=( 1, 0,-1) d=( .25,−.5,−.25) →  0.5
#   110 g=( 1, 0,-1) d=(−.75,−.5, .75) → −1.5       111 g=( 1, 1, 0) d=(−.75,−.5,−.25) → −1.25
# x-lerps (·1/512): x00 = −128 + 53·1.5 = −48.5, x10 = 384 − 53·2.25 = 264.75,
#                   x01 = 384 − 53·2 = 278,       x11 = 256 − 53·1.75 = 163.25
# y-lerps (fy = 1/2): y0 = 108.125/512, y1 = 220.625/512
# z-lerp: n = (108.125 + 459·112.5/512)/512 = 208.9794921875/512 = 213995/2¹⁹
# noise = 0.5 + 0.5·n/1.0364 = 0.69691387045480…
#
# p = (−1.75, 2.5, −0.25): cell (−2, 2, −1) ≡ (254, 2, 255) mod 256, the same t and fades:
#   000 g=( 0, 1,-1) → −0.25    100 g=(-1, 0, 1) →  1.5     010 g=(-1, 0, 1) →  0.5
#   110 g=(-1, 0,-1) →  0       001 g=( 0, 1, 1) →  0.25    101 g=( 0,-1, 1) → −0.75
#   011 g=( 1, 0,-1) →  0.5     111 g=(-1, 0,-1) →  1.0
# x00 = −35.25/512, x10 = 229.5/512, x01 = 75/512, x11 = 282.5/512; y0 = 97.125/512,
# y1 = 178.75/512; n = (97.125 + 459·81.625/512)/512 = 174387.75/2¹⁹; noise = 0.66046808015…
HAND = [
    ((0.25, 0.5, 0.75), 213995 / 2**19),
    ((-1.75, 2.5, -0.25), 174387.75 / 2**19),
]


@pytest.mark.parametrize("point, raw", HAND)
def test_hand_computed_values(point, raw):
    expected = 0.5 + 0.5 * raw / 1.0364
    p = np.array([point])
    assert hn.noise_reference(p)[0] == pytest.approx(expected, abs=1e-15)
    assert hn.noise(p)[0] == pytest.approx(expected, abs=1e-15)


def test_hand_values_pin_the_hashes():
    # The corner hashes quoted above, computed the slow way.
    def grad(i, j, k):
        P = hn.PERMUTATION
        return hn.GRADIENTS[P[(P[(P[i % 256] + j) % 256] + k) % 256] & 15].astype(int).tolist()

    assert [grad(cx, cy, cz) for cz in (0, 1) for cy in (0, 1) for cx in (0, 1)] == [
        [0, 1, -1], [-1, 1, 0], [1, -1, 0], [1, 0, -1],
        [0, 1, -1], [1, -1, 0], [1, 0, -1], [1, 1, 0]]
    assert [grad(254 + cx, 2 + cy, 255 + cz) for cz in (0, 1) for cy in (0, 1) for cx in (0, 1)] == [
        [0, 1, -1], [-1, 0, 1], [-1, 0, 1], [-1, 0, -1],
        [0, 1, 1], [0, -1, 1], [1, 0, -1], [-1, 0, -1]]


def test_fade_is_perlins_quintic():
    t = np.linspace(0, 1, 101)
    assert np.allclose(hn.fade(t), 6 * t**5 - 15 * t**4 + 10 * t**3, atol=1e-15)
    assert hn.fade(np.array([0.0, 0.5, 1.0])).tolist() == [0.0, 0.5, 1.0]


# --- lattice, range, continuity --------------------------------------------------------------

def test_exactly_half_at_integer_lattice_points():
    g = np.arange(-20.0, 21.0)
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    big = np.array([[1e6, -3e9, 2.0**40], [-2.0**52, 7.0, -1.0], [1e20, -1e20, 0.0]])
    p = np.concatenate([p, big])
    assert np.all(hn.noise_reference(p) == 0.5)
    assert np.all(hn.noise(p) == 0.5)


def test_period_256_in_each_axis():
    # Coordinates on a 1/1024 grid shift by 256·m exactly, so the values must be equal.
    p = np.round(rng(1).uniform(-8, 8, (2000, 3)) * 1024) / 1024
    base = hn.noise(p)
    for m in (-3, 1, 2**20):
        for axis in range(3):
            q = p.copy()
            q[:, axis] += 256.0 * m
            assert np.array_equal(hn.noise(q), base)


def test_values_in_unit_interval_on_random_points():
    r = rng(2)
    p = np.concatenate([r.uniform(-1, 1, (50_000, 3)), r.uniform(-300, 300, (100_000, 3)),
                        r.uniform(-1e6, 1e6, (50_000, 3))])
    for v in (hn.noise(p), hn.noise_reference(p)):
        assert v.min() >= 0.0 and v.max() <= 1.0
        # nothing beyond the maximum of the bound F (below)
        assert np.abs(signed_of(v)).max() <= 1.03635382 / hn.NOISE_BOUND


# The realised extremes, found by scanning every cell of the period at the mirror images of
# F's maximiser and polishing: the minimum attains the theoretical bound |n| = 1.0363538.
MIN_POINT = (133.64474331, 50.5, 204.51850779)
MAX_POINT = (116.49157484623916, 230.50965291550372, 180.35211159407444)


def test_extremes_reach_the_theoretical_bound_and_stay_in_range():
    lo = hn.noise_reference(np.array([MIN_POINT]))[0]
    hi = hn.noise_reference(np.array([MAX_POINT]))[0]
    assert 0.0 <= lo < 3e-5              # 0.5 − 0.5·1.0363538/1.0364 = 2.228e-5
    assert 0.9997 < hi <= 1.0
    # a dense neighbourhood of each: nothing leaves [0, 1]
    d = np.linspace(-0.02, 0.02, 41)
    cube = np.stack(np.meshgrid(d, d, d, indexing="ij"), -1).reshape(-1, 3)
    for centre in (MIN_POINT, MAX_POINT):
        v = hn.noise(np.array(centre) + cube)
        assert v.min() >= 0.0 and v.max() <= 1.0
    assert hn.noise(np.array(MIN_POINT) + cube).min() == pytest.approx(lo, abs=1e-9)


def _bound_F(p):
    """F(p) = Σ_c w_c(p)·h(p − c): the largest |raw noise| any gradient table gives at p."""
    f = hn.fade(p)
    total = np.zeros(len(p))
    for c in itertools.product((0, 1), repeat=3):
        c = np.array(c)
        w = np.prod(np.where(c == 1, f, 1 - f), axis=1)
        s = np.sort(np.abs(p - c), axis=1)
        total += w * (s[:, 1] + s[:, 2])
    return total


def _prove_bound(bound, max_boxes=2_000_000):
    """Branch and bound: True if F <= bound on the whole cell (the NOISE_BOUND argument).

    F is invariant under t_i -> 1 - t_i and axis permutations, so 0 <= x <= y <= z <= 1/2
    suffices. On a box, h(p - c) <= H_c (h is monotone in each |d_i|) and Σ_c w_c·H_c is
    multilinear in the fade values, so its maximum is at a vertex of the box. Boxes whose bound
    exceeds `bound` are split in 8. With bound = NOISE_BOUND this takes ~50 s (6.7M boxes).
    """
    corners = np.array(list(itertools.product((0, 1), repeat=3)))
    lo, hi = np.zeros((1, 3)), np.full((1, 3), 0.5)
    boxes = 0
    while len(lo):
        meets = (lo[:, 0] <= hi[:, 1]) & (lo[:, 1] <= hi[:, 2])
        lo, hi = lo[meets], hi[meets]
        H = np.stack([np.sort(np.where(c == 1, 1 - lo, hi), axis=1)[:, 1:].sum(1)
                      for c in corners], 1)
        ub = np.full(len(lo), -np.inf)
        for v in corners:
            f = hn.fade(np.where(v == 1, hi, lo))
            w = np.stack([np.prod(np.where(c == 1, f, 1 - f), axis=1) for c in corners], 1)
            ub = np.maximum(ub, (w * H).sum(1))
        lo, hi = lo[ub > bound], hi[ub > bound]
        boxes += len(ub)
        if boxes > max_boxes:
            return False
        mid = (lo + hi) / 2
        lo, hi = (np.concatenate([np.where(c, mid, lo) for c in corners.astype(bool)]),
                  np.concatenate([np.where(c, hi, mid) for c in corners.astype(bool)]))
    return True


@pytest.mark.slow
def test_range_bound_argument():
    # |raw noise| <= F for this table at random points (F is the worst case over all tables) ...
    p = rng(3).uniform(0, 1, (100_000, 3))
    cell = rng(4).integers(0, 256, (100_000, 3))
    raw = (hn.noise_reference(cell + p) - 0.5) / hn.HALF_OVER_BOUND
    assert np.all(np.abs(raw) <= _bound_F(p) + 1e-12)
    # ... F's maximum is 1.0363538 (at (1/2, 0.4815, 0.3553) and mirror images) ...
    star = np.array([[0.5, 0.48149221, 0.35525669]])
    assert _bound_F(star)[0] == pytest.approx(1.0363538112, abs=1e-9)
    assert _bound_F(p).max() < _bound_F(star)[0]
    # ... and the branch and bound behind NOISE_BOUND works (coarser here, to keep this fast).
    assert _prove_bound(1.039)
    assert not _prove_bound(1.0363, max_boxes=200_000)    # below the maximum: never proved


def test_continuity_small_steps_give_small_changes():
    # |∂n/∂x_i| <= 30/16·4 + 1 = 8.5 (fade' <= 1.875, a corner difference <= 2 + 2, Σ w = 1),
    # so |∇ noise| <= 8.5·√3·0.5/1.0364 < 7.2: a step h changes noise by less than 7.2·h.
    r = rng(5)
    p = r.uniform(-50, 50, (100_000, 3))
    e = r.normal(size=(100_000, 3))
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    for h in (1e-3, 1e-6):
        dv = np.abs(hn.noise(p + h * e) - hn.noise(p))
        assert dv.max() <= 7.2 * h
    # across cell faces too (the steps straddle x = k)
    k = np.floor(p)
    q = p.copy()
    q[:, 0] = k[:, 0] - 5e-7
    assert np.abs(hn.noise(q + [1e-6, 0, 0]) - hn.noise(q)).max() <= 7.2e-6


def test_gradient_is_continuous_across_cell_faces():
    # The quintic fade makes noise C²: one-sided slopes at a face agree.
    r = rng(6)
    p = r.uniform(-20, 20, (5000, 3))
    p[:, 1] = np.round(p[:, 1])                       # on a face y = k
    h = 1e-5
    dy = np.array([0, h, 0])
    right = (hn.noise(p + dy) - hn.noise(p)) / h
    left = (hn.noise(p) - hn.noise(p - dy)) / h
    assert np.abs(right - left).max() < 1e-3


# --- fast path = reference -------------------------------------------------------------------

def test_fast_path_matches_reference():
    r = rng(7)
    p = np.concatenate([
        r.uniform(-1, 1, (30_000, 3)),
        r.uniform(-300, 300, (30_000, 3)),
        r.uniform(-1e7, 1e7, (20_000, 3)),
        r.choice([-1, 1], (20_000, 3)) * 10.0 ** r.uniform(0, 20, (20_000, 3)),
    ])
    fast, ref = hn.noise(p), hn.noise_reference(p)
    assert np.abs(fast - ref).max() <= 1e-12 * np.abs(ref).max()


def test_non_finite_points_give_nan_and_leave_the_others_alone():
    p = np.array([[0.3, 0.2, 0.1], [np.inf, 0, 0], [0, np.nan, 0], [0, 0, -np.inf],
                  [1.5, 2.5, 3.5]])
    for v in (hn.noise(p), hn.noise_reference(p)):
        assert np.isnan(v[1:4]).all() and np.isfinite(v[[0, 4]]).all()
    assert hn.noise(p)[0] == hn.noise_reference(p[:1])[0]
    offs = hn.octave_offsets(rng(8), 3)
    assert np.isnan(hn.fractal(p, 1.0, 2.0, 3, True, False, offs)[1:4]).all()


def test_same_bits_for_any_thread_count():
    import numba  # a declared dependency: missing is a failure, not a skip
    p = rng(9).uniform(-5, 5, (200_001, 3))
    offs = hn.octave_offsets(rng(10), 5)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = hn.fractal(p, 0.3, 4.0, 5, True, False, offs)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = hn.fractal(p, 0.3, 4.0, 5, True, False, offs)
    finally:
        numba.set_num_threads(before)
    assert one.tobytes() == many.tobytes()


# --- the 1/f sum ------------------------------------------------------------------------------

def hand_fractal(p, amp, freq, octaves, g, offsets):
    total = np.zeros(len(p))
    for o in range(octaves):
        total += g(hn.noise_reference(freq * 2**o * p + offsets[o])) / 2**o
    return amp * total


MODES = {
    "plain": (False, False, lambda v: v),
    "signed": (True, False, lambda v: 2 * v - 1),
    "turbulence": (False, True, lambda v: np.abs(2 * v - 1)),
    "turbulence wins over signed": (True, True, lambda v: np.abs(2 * v - 1)),
}


@pytest.mark.parametrize("mode", MODES)
def test_octave_sum_matches_hand_assembled_sum(mode):
    signed, turbulence, g = MODES[mode]
    p = rng(11).uniform(-1.5, 1.5, (20_000, 3))
    offs = hn.octave_offsets(rng(12), 6)
    got = hn.fractal(p, 0.37, 3.5, 6, signed, turbulence, offs)
    want = hand_fractal(p, 0.37, 3.5, 6, g, offs)
    assert np.abs(got - want).max() <= 1e-12


def test_fractal_1f_reads_the_config_section():
    cfg = Noise(amp=0.2, freq=5.0, octaves=4, signed=True, turbulence=False)
    p = rng(13).uniform(-1, 1, (1000, 3))
    offs = hn.octave_offsets(rng(14), cfg.octaves)
    assert np.array_equal(hn.fractal_1f(p, cfg, offs), hn.fractal(p, 0.2, 5.0, 4, True, False, offs))


def test_signed_has_zero_mean_turbulence_is_non_negative():
    p = rng(15).uniform(-128, 128, (200_000, 3))
    offs = hn.octave_offsets(rng(16), 5)
    signed = hn.fractal(p, 1.0, 1.0, 5, True, False, offs)
    turb = hn.fractal(p, 1.0, 1.0, 5, False, True, offs)
    plain = hn.fractal(p, 1.0, 1.0, 5, False, False, offs)
    assert abs(signed.mean()) < 0.01 and signed.std() > 0.1
    assert turb.min() >= 0.0 and turb.max() <= 2.0
    assert plain.min() >= 0.0 and plain.max() <= 2.0 and plain.mean() == pytest.approx(1.0 - 1 / 32, abs=0.01)


def test_seed_changes_the_pattern_not_its_statistics():
    p = rng(17).uniform(-64, 64, (200_000, 3))
    stats = []
    values = []
    for seed in (1, 2, 3):
        v = hn.fractal(p, 1.0, 1.0, 5, True, False, hn.octave_offsets(rng(seed), 5))
        values.append(v)
        stats.append((v.mean(), v.std()))
    assert not np.allclose(values[0], values[1])
    means, stds = np.array(stats).T
    assert np.abs(means).max() < 0.01
    assert stds.max() / stds.min() < 1.05


def test_octave_offsets_reproducible_distinct_and_off_lattice():
    a = hn.octave_offsets(rng(42), 8)
    assert a.shape == (8, 3) and a.dtype == np.float64
    assert np.array_equal(a, hn.octave_offsets(rng(42), 8))
    assert not np.array_equal(a, hn.octave_offsets(rng(43), 8))
    assert a.min() >= 0.0 and a.max() < 256.0
    # no two octaves on one lattice: octave o's lattice is 2^o times finer, so octaves o < q
    # align when offset_q ≡ 2^(q-o)·offset_o (mod 1) in every coordinate
    for o, q in itertools.combinations(range(8), 2):
        diff = np.mod(a[q] - 2.0 ** (q - o) * a[o], 1.0)
        assert np.minimum(diff, 1 - diff).max() > 1e-6
    # P = 0 is not a lattice point of any octave
    assert np.all(np.abs(a - np.round(a)) > 1e-9)


def test_bad_arguments_raise_build_error():
    offs = hn.octave_offsets(rng(0), 3)
    with pytest.raises(BuildError, match="shape"):
        hn.noise(np.zeros((4, 2)))
    with pytest.raises(BuildError, match="offsets"):
        hn.fractal(np.zeros((4, 3)), 1.0, 1.0, 5, True, False, offs)
    with pytest.raises(BuildError, match="octaves"):
        hn.octave_offsets(rng(0), 0)
    with pytest.raises(BuildError, match="finite"):
        hn.fractal(np.zeros((4, 3)), np.nan, 1.0, 3, True, False, offs)


def test_empty_input():
    assert hn.noise(np.zeros((0, 3))).shape == (0,)
    assert hn.fractal(np.zeros((0, 3)), 1.0, 1.0, 2, True, False, np.zeros((2, 3))).shape == (0,)


def test_import_does_not_load_numba():
    code = "import sys, hairgen.noise; print('numba' in sys.modules)"
    root = pathlib.Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=root)
    assert out.stdout.strip() == "False"


def test_read_only_points_use_the_same_compiled_kernel():
    # Mesh arrays are read-only (hairgen.mesh); they must not need a second compilation.
    p = rng(18).uniform(-3, 3, (1000, 3))
    want = hn.noise(p)
    p.flags.writeable = False
    assert np.array_equal(hn.noise(p), want)
    assert len(hn._fractal.compiled().signatures) == 1
