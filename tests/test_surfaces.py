"""SPEC §1: the base surfaces, their analytic partials and the sampling grid."""

import numpy as np
import pytest

from hairgen import surfaces
from hairgen.config import Sampling, Shape


from tests.helpers.meshes import vector_frame, vector_points
from tests.helpers.shapes import FLARED, INVERTED, NARROWED, SHAPES


@pytest.mark.parametrize("case,point", vector_points())
def test_frames_match_reference_vectors(case, point):
    f, _ = vector_frame(case, point)
    for key in ("P", "dPdu", "dPdv", "N"):
        np.testing.assert_allclose(getattr(f, key), point[key], rtol=0, atol=1e-12)


def test_cap_by_hand():
    # u = 1/8, v = 1/3, R = 2: sin(πv/2) = 1/2, cos(πv/2) = √3/2, cos(2πu) = sin(2πu) = √2/2.
    f = surfaces.cap(0.125, 1 / 3, 2.0)
    s2 = np.sqrt(2) / 2
    np.testing.assert_allclose(f.P, [2 * 0.5 * s2, 2 * 0.5 * s2, 2 * np.sqrt(3) / 2], atol=1e-15)
    np.testing.assert_allclose(f.dPdu, [-2 * np.pi * 2 * 0.5 * s2, 2 * np.pi * 2 * 0.5 * s2, 0],
                               atol=1e-14)
    np.testing.assert_allclose(f.dPdv, [np.pi * np.sqrt(3) / 2 * s2, np.pi * np.sqrt(3) / 2 * s2,
                                        -np.pi * 0.5], atol=1e-14)


def test_back_by_hand():
    # u = 1/4 (straight behind, +y), v = 0.6, R = 0.1, H = 0.5
    f = surfaces.back(0.25, 0.6, 0.1, 0.5)
    np.testing.assert_allclose(f.P, [0, 0.1, -0.3], atol=1e-15)
    np.testing.assert_allclose(f.dPdu, [-2 * np.pi * 0.1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(f.dPdv, [0, 0, -0.5], atol=1e-15)
    np.testing.assert_allclose(f.N, [0, 1, 0], atol=1e-15)


@pytest.mark.parametrize("factors", [{}, {"cap": {"width": 0.9, "depth": 1.15, "height": 1.1},
                                             "back": {"tip_scale": 1.4}},
                                     {"cap": {"width": 1.3, "depth": 0.7, "height": 0.5},
                                      "back": {"tip_scale": 0.6}}], ids=["paper", "flared",
                                                                          "narrowed"])
def test_partials_are_the_derivatives_and_normal_is_unit_outward(rng, factors):
    u, v, r, h, eps = rng.random(200), rng.random(200) * 0.98 + 0.01, 0.13, 0.4, 1e-6
    shape = Shape.model_validate({"radius": r, "height": h, **factors})
    for part in ("cap", "back"):
        fn = (lambda a, b: surfaces.cap_of(shape, a, b)) if part == "cap" else \
            (lambda a, b: surfaces.back_of(shape, a * 0.5, b))
        f = fn(u, v)
        du = (fn(u + eps, v).P - fn(u - eps, v).P) / (2 * eps)
        if part == "back":
            du = du * 2  # fn's u was halved
        dv = (fn(u, v + eps).P - fn(u, v - eps).P) / (2 * eps)
        np.testing.assert_allclose(f.dPdu, du, atol=1e-7)
        np.testing.assert_allclose(f.dPdv, dv, atol=1e-7)
        np.testing.assert_allclose(np.linalg.norm(f.N, axis=1), 1, atol=1e-14)
        assert np.allclose(np.einsum("ij,ij->i", f.N, f.dPdu), 0, atol=1e-12)
        assert np.allclose(np.einsum("ij,ij->i", f.N, f.dPdv), 0, atol=1e-12)
        radial = f.P if part == "cap" else f.P * [1, 1, 0]
        assert np.all(np.einsum("ij,ij->i", f.N, radial) > 0)
        # outward is dPdv x dPdu, the winding the weld's faces follow: N is it, normalized
        cross = np.cross(f.dPdv, f.dPdu)
        np.testing.assert_allclose(cross / np.linalg.norm(cross, axis=1, keepdims=True), f.N,
                                   atol=1e-12)


def test_partial_lengths():
    r, h, v = 0.1, 0.3, np.linspace(0, 1, 7)
    f = surfaces.cap(0.3, v, r)
    np.testing.assert_allclose(np.linalg.norm(f.dPdu, axis=1), 2 * np.pi * r * np.sin(np.pi * v / 2),
                               atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(f.dPdv, axis=1), np.pi * r / 2, atol=1e-15)
    b = surfaces.back(0.3, v, r, h)
    np.testing.assert_allclose(np.linalg.norm(b.dPdu, axis=1), 2 * np.pi * r, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(b.dPdv, axis=1), h, atol=1e-15)


def test_rims_meet_on_the_joint():
    u = np.linspace(0, 0.5, 11)
    np.testing.assert_allclose(surfaces.cap(u, 1.0, 0.1).P, surfaces.back(u, 0.0, 0.1, 0.3).P,
                               atol=1e-16)
    np.testing.assert_allclose(surfaces.cap(u, 1.0, 0.1).N, surfaces.back(u, 0.0, 0.1, 0.3).N,
                               atol=1e-15)


def test_grid_sizes_and_joint_rings_match():
    g = surfaces.sample(Shape(radius=0.1, height=0.3),
                        Sampling(segments=16, cap_rings=4, back_rings=6))
    assert g.cap.P.shape == (4, 16, 3) and g.back.P.shape == (7, 9, 3) and g.crown.P.shape == (16, 3)
    np.testing.assert_allclose(g.cap.P[-1, :9], g.back.P[0], atol=1e-16)
    np.testing.assert_allclose(g.crown.P, np.tile([0, 0, 0.1], (16, 1)), atol=1e-16)
    assert g.cap_u[-1] < 1 and g.back_u[-1] == 0.5


def test_strand_coordinate_is_arc_length_fraction():
    r, h = 0.1, 0.3
    total = np.pi * r / 2 + h
    s = surfaces.strand_coordinate(np.array([0, 0, 1, 1]), np.array([0.1, 0.2, 0.3, 0.4]),
                                   np.array([0, 1, 0, 1]), Shape(radius=r, height=h))
    np.testing.assert_allclose(s, [0, np.pi * r / 2 / total, np.pi * r / 2 / total, 1])


# --- the widened shapes (SPEC §1, "Beyond the paper's two shapes"), by hand ------------------


def test_elliptic_cap_by_hand():
    # FLARED: A, B, C = 0.09, 0.115, 0.11 m
    a, b, c = 0.09, 0.115, 0.11
    crown = surfaces.cap_of(FLARED, 0.3, 0.0)  # any u: the pole
    np.testing.assert_allclose(crown.P, [0, 0, c], atol=1e-17)
    np.testing.assert_allclose(crown.N, [0, 0, 1], atol=1e-16)
    np.testing.assert_allclose(crown.dPdu, [0, 0, 0], atol=1e-17)
    np.testing.assert_allclose(crown.dPdv, np.pi / 2 * np.array(
        [a * np.cos(0.6 * np.pi), b * np.sin(0.6 * np.pi), 0]), atol=1e-16)
    # the rim at u = 0 (+x) and u = 1/4 (+y): on the ellipse's axes, N along them
    rim = surfaces.cap_of(FLARED, np.array([0.0, 0.25]), 1.0)
    np.testing.assert_allclose(rim.P, [[a, 0, 0], [0, b, 0]], atol=1e-16)
    np.testing.assert_allclose(rim.N, [[1, 0, 0], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(rim.dPdu, [[0, 2 * np.pi * b, 0], [-2 * np.pi * a, 0, 0]],
                               atol=1e-15)
    np.testing.assert_allclose(rim.dPdv, [[0, 0, -np.pi * c / 2]] * 2, atol=1e-16)
    # u = 1/8, v = 1/3: sin(πv/2) = 1/2, cos(πv/2) = √3/2, cos(2πu) = sin(2πu) = √2/2; N along
    # the ellipsoid's gradient (x/A², y/B², z/C²)
    f = surfaces.cap_of(FLARED, 0.125, 1 / 3)
    s2, s3 = np.sqrt(2) / 2, np.sqrt(3) / 2
    P = np.array([a * 0.5 * s2, b * 0.5 * s2, c * s3])
    np.testing.assert_allclose(f.P, P, atol=1e-16)
    grad = P / np.array([a, b, c]) ** 2
    np.testing.assert_allclose(f.N, grad / np.linalg.norm(grad), atol=1e-15)
    np.testing.assert_allclose(f.dPdu, 2 * np.pi * 0.5 * np.array([-a * s2, b * s2, 0]),
                               atol=1e-15)
    np.testing.assert_allclose(f.dPdv, np.pi / 2 * np.array([a * s3 * s2, b * s3 * s2,
                                                             -c * 0.5]), atol=1e-15)


def test_flared_and_narrowed_back_by_hand():
    # r(1/2) = 1 + (t − 1)/2 = (1 + t)/2 and r′(1/2) = 3(t − 1)/2; r(1) = t, r′(1) = 0
    for shape in (FLARED, NARROWED):
        rr, h, t = shape.radius, shape.height, shape.back.tip_scale
        a, b = shape.cap.width * rr, shape.cap.depth * rr
        f = surfaces.back_of(shape, 0.25, 0.5)  # straight behind, half way down
        np.testing.assert_allclose(f.P, [0, b * (1 + t) / 2, -h / 2], atol=1e-16)
        np.testing.assert_allclose(f.dPdu, [-2 * np.pi * a * (1 + t) / 2, 0, 0], atol=1e-15)
        np.testing.assert_allclose(f.dPdv, [0, b * 1.5 * (t - 1), -h], atol=1e-15)
        # dPdv × dPdu = (0, 2π·a·r·h, 2π·a·r·b·r′): N ∝ (0, h, b·r′)
        n = np.array([0, h, b * 1.5 * (t - 1)])
        np.testing.assert_allclose(f.N, n / np.linalg.norm(n), atol=1e-15)
        tips = surfaces.back_of(shape, np.array([0.0, 0.25]), 1.0)
        np.testing.assert_allclose(tips.P, [[a * t, 0, -h], [0, b * t, -h]], atol=1e-16)
        np.testing.assert_allclose(tips.N, [[1, 0, 0], [0, 1, 0]], atol=1e-15)
        np.testing.assert_allclose(tips.dPdv, [[0, 0, -h]] * 2, atol=1e-16)
        # r stays between 1 and tip_scale, so positive: no tip crosses the axis
        r, _ = surfaces.back_scale(np.linspace(0, 1, 101), t)
        assert np.all((r - 1) * (t - 1) >= 0) and np.all((r - t) * (t - 1) <= 0)


@pytest.mark.parametrize("name", SHAPES)
def test_joint_rings_coincide_with_one_normal(name):
    """The cap's rim (A cos 2πu, B sin 2πu, 0) is the back's top (r(0) = 1), with the same
    normal (r′(0) = 0) and the same strand direction: the joint is smooth before any weld."""
    shape = SHAPES[name]
    u = np.linspace(0, 0.5, 41)
    rim, top = surfaces.cap_of(shape, u, 1.0), surfaces.back_of(shape, u, 0.0)
    a, b = shape.cap.width * shape.radius, shape.cap.depth * shape.radius
    expected = np.column_stack([a * np.cos(2 * np.pi * u), b * np.sin(2 * np.pi * u), 0 * u])
    np.testing.assert_allclose(top.P, expected, atol=1e-17)
    np.testing.assert_allclose(rim.P, top.P, atol=1e-16)
    np.testing.assert_allclose(rim.N, top.N, atol=1e-15)
    np.testing.assert_allclose(rim.dPdu, top.dPdu, atol=1e-15)
    down = rim.dPdv / np.linalg.norm(rim.dPdv, axis=1, keepdims=True)
    np.testing.assert_allclose(down, top.dPdv / np.linalg.norm(top.dPdv, axis=1, keepdims=True),
                               atol=1e-15)
    g = surfaces.sample(shape, Sampling(segments=16, cap_rings=4, back_rings=6))
    np.testing.assert_allclose(g.cap.P[-1, :9], g.back.P[0], atol=1e-16)
    np.testing.assert_allclose(g.crown.P, np.tile([0, 0, shape.cap.height * shape.radius],
                                                  (16, 1)), atol=1e-17)


def _speed(frame_of, shape, u, v, key):
    return float(np.linalg.norm(getattr(frame_of(shape, u, v), key)))


@pytest.mark.parametrize("name", ["flared", "narrowed"])
def test_arc_lengths_against_quadrature(name):
    """cap_arc, back_arc, the rim and the strand fraction against scipy's adaptive quad of the
    partials' lengths (|dPdv| along a strand, |dPdu| round the rim)."""
    from scipy.integrate import quad

    shape = SHAPES[name]
    for u, v in ((0.05, 0.3), (0.19, 1.0), (0.4, 0.77), (0.83, 0.5)):
        cap = quad(lambda t: _speed(surfaces.cap_of, shape, u, t, "dPdv"), 0, v,
                   epsabs=1e-14, epsrel=1e-13)[0]
        back = quad(lambda t: _speed(surfaces.back_of, shape, u, t, "dPdv"), 0, v,
                    epsabs=1e-14, epsrel=1e-13)[0]
        assert surfaces.cap_arc(shape, u, v) == pytest.approx(cap, rel=1e-12)
        assert float(surfaces.back_arc(shape, u, v)) == pytest.approx(back, rel=1e-12)
        rim = quad(lambda t: _speed(surfaces.cap_of, shape, t, 1.0, "dPdu"), 0, u,
                   epsabs=1e-14, epsrel=1e-13, limit=200)[0]
        assert float(surfaces.rim_coordinate(u, shape)) * surfaces.rim_length(shape) == \
            pytest.approx(rim, rel=1e-12)
        whole = [quad(lambda t: _speed(at, shape, u, t, "dPdv"), 0, 1, epsabs=1e-14,
                      epsrel=1e-13)[0] for at in (surfaces.cap_of, surfaces.back_of)]
        s = surfaces.strand_coordinate(np.array([0, 1]), np.array([u, u]), np.array([v, v]),
                                       shape)
        np.testing.assert_allclose(s, [cap / sum(whole), (whole[0] + back) / sum(whole)],
                                   rtol=1e-12)
    perimeter = quad(lambda t: _speed(surfaces.cap_of, shape, t, 1.0, "dPdu"), 0, 1,
                     epsabs=1e-14, epsrel=1e-13, limit=200)[0]
    assert surfaces.rim_length(shape) == pytest.approx(perimeter, rel=1e-12)


def test_rim_coordinate_runs_round_like_u():
    u = np.linspace(0, 1, 201)
    U = surfaces.rim_coordinate(u, FLARED)
    assert U[0] == 0 and U[-1] == pytest.approx(1, abs=1e-15) and np.all(np.diff(U) > 0)
    np.testing.assert_allclose(surfaces.rim_coordinate(u[:101] + 0.5, FLARED), U[:101] + 0.5,
                               atol=1e-15)
    assert float(surfaces.rim_coordinate(0.5, FLARED)) == pytest.approx(0.5, abs=1e-15)
    np.testing.assert_array_equal(surfaces.rim_coordinate(u, Shape()), u)  # a round rim: u


def test_mean_strand_length_is_the_mean_over_the_rim():
    u = (np.arange(4000) + 0.5) / 8000  # midpoints of [0, 1/2)
    length = [float(surfaces.cap_arc(FLARED, x, 1.0) + surfaces.back_arc(FLARED, x, 1.0))
              for x in u[::40]]
    weight = [_speed(surfaces.cap_of, FLARED, x, 1.0, "dPdu") for x in u[::40]]
    assert surfaces.mean_strand_length(FLARED) == pytest.approx(
        np.dot(length, weight) / np.sum(weight), rel=1e-9)
    assert surfaces.mean_strand_length(Shape()) == np.pi * 0.1 / 2 + 0.3


# --- the arcs inverted (a point of the flow chart back to (u, v)) ---------------------------


@pytest.mark.parametrize("name", INVERTED)
def test_rim_parameter_inverts_the_rim_coordinate(name):
    """u -> U -> u and U -> u -> U come back to rounding (measured: 4e-16), the quarter turns
    onto themselves; a round rim's U is u itself, both ways."""
    shape = INVERTED[name]
    u = np.concatenate([np.random.default_rng(5).random(5000), np.arange(5) / 4])
    back = surfaces.rim_parameter(surfaces.rim_coordinate(u, shape), shape)
    np.testing.assert_allclose(back, u, rtol=0, atol=1e-12)
    U = np.random.default_rng(6).random(5000)
    np.testing.assert_allclose(surfaces.rim_coordinate(surfaces.rim_parameter(U, shape), shape),
                               U, rtol=0, atol=1e-14)
    assert np.all(np.diff(surfaces.rim_parameter(np.sort(U), shape)) >= 0)
    if shape.cap.width == shape.cap.depth:
        assert np.array_equal(surfaces.rim_parameter(U, shape), U)


@pytest.mark.parametrize("name", INVERTED)
def test_strand_parameter_inverts_the_strand_coordinate(name):
    """(part, u, v) -> s -> (part, v) comes back to rounding (measured: 4e-15 at worst) on the
    cap (the front too) and the back; the crown is v = 0, the joint the cap's v = 1 from either
    side (mesh.py's convention), the tips the back's v = 1."""
    shape = INVERTED[name]
    rng = np.random.default_rng(7)
    n = 4000
    part = rng.integers(0, 2, n).astype(np.int8)
    u = np.where(part == 1, 0.5, 1.0) * rng.random(n)
    v = rng.random(n)
    v[:12] = [0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0]
    part[:12] = [0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1]
    u[:12] = np.repeat([0.0, 0.17, 0.31, 0.5], 3)
    s = surfaces.strand_coordinate(part, u, v, shape)
    got_part, got_v = surfaces.strand_parameter(u, s, shape)
    assert got_part.dtype == np.int8
    np.testing.assert_allclose(surfaces.strand_coordinate(got_part, u, got_v, shape), s,
                               rtol=0, atol=1e-14)
    joint = (part == 1) & (v == 0)  # the back's top is the cap's rim
    assert np.array_equal(got_part[~joint], part[~joint]) and np.all(got_part[joint] == 0)
    np.testing.assert_allclose(got_v[~joint], v[~joint], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_v[joint], 1.0, rtol=0, atol=1e-12)
    assert np.all(got_v[:12:3] == 0.0)  # the crown exactly


@pytest.mark.parametrize("radius, height", [(0.1, 0.3), (0.1, 0.22), (0.07, 0.5)])
def test_strand_parameter_on_the_paper_shapes_is_the_closed_form(radius, height):
    """On the paper's shapes both arcs are linear: (part, v) on the side of the joint s lies on
    (the joint itself CAP, v = 1), with a strand coordinate within two ulps of s."""
    shape = Shape(radius=radius, height=height)
    joint = surfaces.strand_coordinate(np.array([0]), np.zeros(1), np.ones(1), shape)[0]
    assert joint == pytest.approx(np.pi * radius / 2 / (np.pi * radius / 2 + height), rel=1e-15)
    s = np.concatenate([np.random.default_rng(7).random(20000), [0.0, joint, 1.0]])
    u = np.random.default_rng(8).random(len(s))  # (the paper's strands are all alike)
    part, v = surfaces.strand_parameter(u, s, shape)
    back = surfaces.strand_coordinate(part, u, v, shape)
    assert np.all(np.abs(back - s) <= 2 * np.spacing(s))
    assert np.array_equal(part == 0, s <= joint)
    assert v[-3] == 0.0 and v[-2:] == pytest.approx([1.0, 1.0], abs=1e-15)
