"""SPEC §2: P_v = P + α·(dPdv + V_w + N·noise_1/f(P)), term for term."""

import numpy as np
import pytest

from hairgen import displace, noise, surfaces
from hairgen.config import Displacement
from tests.helpers.meshes import vector_frame, vector_points

NO_NOISE = np.zeros((5, 3))
# The built-in defaults are default.yaml's look; these cases name every term they use.
BARE = {"waves": [], "locks": [], "sway": [], "noise": {"amp": 0.0}}


def bare(**terms) -> Displacement:
    """A Displacement with only the given terms (no default waves, locks, sway or noise)."""
    return Displacement.model_validate({**BARE, **terms}, strict=False)


@pytest.mark.parametrize("case,point", vector_points())
def test_matches_reference_vectors(case, point):
    cfg = bare(**case["displacement"])
    f, shape = vector_frame(case, point)
    d = displace.displacement(f, point["u"], point["v"], cfg, shape.radius, NO_NOISE)
    np.testing.assert_allclose(f.P + d, point["P_v"], rtol=0, atol=1e-12)


def test_back_point_by_hand():
    # back, u = 1/4, v = 1/2, R = 0.1, H = 0.2, α = 0.1:
    #   P = (0, 0.1, −0.1), N = (0, 1, 0), dPdv = (0, 0, −0.2), dPdu = 2πR·(−1, 0, 0)
    #   waves  sin(2π·½·½)·0.2 = 0.2         (along N)
    #   locks  sin(2π·¼·1)·0.1 = 0.1         (along N)
    #   sway   sin(2π·½·¼)·0.3 = 0.3·√2/2    (along dPdu)
    #   P_v = P + 0.1·((0, 0, −0.2) + (0, 0.3, 0) + (−0.2π·0.3·√2/2, 0, 0))
    cfg = bare(alpha=0.1, waves=[{"freq": 0.5, "amp": 0.2}], locks=[{"freq": 1, "amp": 0.1}],
               sway=[{"freq": 0.25, "amp": 0.3}])
    f = surfaces.back(0.25, 0.5, 0.1, 0.2)
    p_v = f.P + displace.displacement(f, 0.25, 0.5, cfg, 0.1, NO_NOISE)
    np.testing.assert_allclose(p_v, [-0.1 * 0.2 * np.pi * 0.3 * np.sqrt(2) / 2, 0.13, -0.12],
                               atol=1e-15)


def test_cap_point_by_hand_without_flow():
    # cap, u = 0, v = 1/3, R = 1, α = 0.5, flow off, one wave freq 0.75 amp 0.4:
    #   N = (sin(π/6), 0, cos(π/6)) = (½, 0, √3/2); sin(2π·⅓·0.75) = sin(π/2) = 1
    #   P_v = N + 0.5·0.4·N = 1.2·N
    cfg = bare(alpha=0.5, flow=False, waves=[{"freq": 0.75, "amp": 0.4}])
    f = surfaces.cap(0.0, 1 / 3, 1.0)
    p_v = f.P + displace.displacement(f, 0.0, 1 / 3, cfg, 1.0, NO_NOISE)
    np.testing.assert_allclose(p_v, [0.6, 0, 1.2 * np.sqrt(3) / 2], atol=1e-15)


def test_flow_switches_only_the_dpdv_term(rng):
    u, v = rng.random(50), rng.random(50)
    f = surfaces.cap(u, v, 0.1)
    on = bare(alpha=0.03, flow=True, locks=[{"freq": 4, "amp": 0.2}])
    off = on.model_copy(update={"flow": False})
    diff = displace.displacement(f, u, v, on, 0.1, NO_NOISE) - \
        displace.displacement(f, u, v, off, 0.1, NO_NOISE)
    np.testing.assert_allclose(diff, 0.03 * f.dPdv, atol=1e-16)


def test_noise_term_is_along_n_on_the_undisplaced_point_in_units_of_r(rng):
    cfg = bare(alpha=0.05, flow=False,
               noise={"amp": 0.3, "freq": 2.0, "octaves": 3, "signed": True})
    offsets = noise.octave_offsets(rng, 3)
    u, v = rng.random(64), rng.random(64)
    for r in (0.1, 0.37):
        f = surfaces.back(u * 0.5, v, r, 0.3)
        d = displace.displacement(f, u * 0.5, v, cfg, r, offsets)
        expected = 0.05 * f.N * noise.fractal(f.P / r, 0.3, 2.0, 3, True, False, offsets)[:, None]
        np.testing.assert_allclose(d, expected, atol=1e-15)
    # in units of R: the same (u, v) on a scaled shell sees the same noise value
    small = surfaces.cap(u, v, 0.1)
    large = surfaces.cap(u, v, 0.4)
    n_small = displace.displacement(small, u, v, cfg, 0.1, offsets)
    n_large = displace.displacement(large, u, v, cfg, 0.4, offsets)
    np.testing.assert_allclose(n_small, n_large, atol=1e-15)


def test_seed_changes_the_noise_pattern_not_its_statistics():
    from hairgen.config import Sampling, Shape
    from hairgen.pipeline import stage_rng

    grid = surfaces.sample(Shape(), Sampling(segments=64, cap_rings=16, back_rings=32))
    cfg = bare(alpha=0.02, flow=False, noise={"amp": 0.5, "octaves": 4})
    a = displace.displace(grid, cfg, stage_rng(1, "displace")).back
    b = displace.displace(grid, cfg, stage_rng(2, "displace")).back
    again = displace.displace(grid, cfg, stage_rng(1, "displace")).back
    assert np.array_equal(a, again)
    assert not np.allclose(a, b)
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    assert abs(na.std() - nb.std()) < 0.25 * na.std()


def _stage_field(cfg):
    """(grid, field, offsets) as the pipeline makes them for a Config: the sampled grid, the
    displace stage's field and the noise offsets drawn from that stage's stream."""
    from hairgen.pipeline import stage_rng

    grid = surfaces.sample(cfg.shape, cfg.sampling)
    field = displace.displace(grid, cfg.displacement, stage_rng(cfg.seed, "displace"))
    offsets = noise.octave_offsets(stage_rng(cfg.seed, "displace"), cfg.displacement.noise.octaves)
    return grid, field, offsets


@pytest.mark.parametrize("noisy", [False, True], ids=["noise-off", "noise-on"])
def test_field_at_random_grid_points_is_the_spec_formula(noisy, rng):
    """SPEC §1-§2 recomputed in tests/spec.py at random samples of the SPEC's uniform grid
    (cap ring i = 1..C at v = i/C, u = j/S; back row k = 0..B at v = k/B, u = j/S, j <= S/2)."""
    from tests.helpers import spec
    from tests.helpers.meshes import WAVY, small_config

    terms = WAVY if noisy else {**WAVY, "noise": {"amp": 0.0}}
    cfg = small_config(displacement={**terms, "sway": [{"freq": 2, "amp": 0.02},
                                                        {"freq": 0.5, "amp": 0.1}]})
    grid, field, offsets = _stage_field(cfg)
    s, c, b = cfg.sampling.segments, cfg.sampling.cap_rings, cfg.sampling.back_rings
    r, h = cfg.shape.radius, cfg.shape.height
    i, j = rng.integers(1, c + 1, 40), rng.integers(0, s, 40)
    expected = spec.displacement("cap", j / s, i / c, cfg.displacement, r, h, offsets)
    np.testing.assert_allclose(field.cap[i - 1, j], expected, rtol=0, atol=1e-12)
    k, j = rng.integers(0, b + 1, 40), rng.integers(0, s // 2 + 1, 40)
    expected = spec.displacement("back", j / s, k / b, cfg.displacement, r, h, offsets)
    np.testing.assert_allclose(field.back[k, j], expected, rtol=0, atol=1e-12)
    # The crown ring: the cap's limit at v = 0 for every u = j/S.
    j = np.arange(s)
    expected = spec.displacement("cap", j / s, np.zeros(s), cfg.displacement, r, h, offsets)
    np.testing.assert_allclose(field.crown, expected, rtol=0, atol=1e-12)


def test_noise_term_is_the_same_on_the_caps_rim_and_the_backs_top_row():
    """The rim (cap v = 1, u <= 1/2) and the back's top row (v = 0) are the same undisplaced
    points with the same N: before the weld their noise terms agree, whatever the other terms
    (which differ there, SPEC §3)."""
    from tests.helpers import spec
    from tests.helpers.meshes import WAVY, small_config

    cfg = small_config(displacement=WAVY)
    grid, field, offsets = _stage_field(cfg)
    s, r, h = cfg.sampling.segments, cfg.shape.radius, cfg.shape.height
    u = np.arange(s // 2 + 1) / s
    bare = cfg.displacement.model_copy(update={"noise": cfg.displacement.noise.model_copy(
        update={"amp": 0.0})})
    # The noise term: the field less the SPEC's noise-free terms, on each side of the joint.
    rim = field.cap[-1, : s // 2 + 1] - spec.displacement("cap", u, np.ones_like(u), bare, r, h,
                                                          offsets)
    top = field.back[0] - spec.displacement("back", u, np.zeros_like(u), bare, r, h, offsets)
    np.testing.assert_allclose(rim, top, rtol=0, atol=1e-15)
    # ... and it is the 1/f noise of the rim's points along their (horizontal) normal.
    P, _, _, N = spec.back(u, np.zeros_like(u), r, h)
    value = spec.noise_1f(P / r, cfg.displacement.noise, offsets)
    np.testing.assert_allclose(top, cfg.displacement.alpha * value[:, None] * N, rtol=0,
                               atol=1e-15)
    assert np.ptp(value) > 0.05  # a real pattern along the joint, not a constant
