"""SPEC §5: the flow chart's plane, which decimation unfolds in and the flow chart lays out --
its coordinates from (part, u, v) and back."""

import numpy as np
import pytest

from hairgen import chart, surfaces
from hairgen.config import Shape
from hairgen.mesh import BACK, CAP
from tests.helpers.shapes import INVERTED


def test_the_plane_of_the_paper_shapes():
    """W = 2πR (the rim), L = πR/2 + H (a strand); x = W·U, y = −L·s and back."""
    shape = Shape(radius=0.1, height=0.3)
    plane = chart.FlowPlane.of(shape)
    assert (plane.width, plane.length) == (2 * np.pi * 0.1, np.pi * 0.1 / 2 + 0.3)
    U, s = np.array([[0.0, 0.25], [1.0, 0.5]]), np.array([[0.0, 1.0], [0.3, 0.7]])
    xy = plane.xy(U, s)
    assert xy.shape == (2, 2, 2)
    np.testing.assert_array_equal(xy[..., 0], plane.width * U)
    np.testing.assert_array_equal(xy[..., 1], -plane.length * s)
    back_U, back_s = plane.coordinates(xy)
    np.testing.assert_allclose(back_U, U, rtol=1e-15)
    np.testing.assert_allclose(back_s, s, rtol=1e-15)


def random_points(n, seed):
    rng = np.random.default_rng(seed)
    part = rng.integers(0, 2, n).astype(np.int8)
    u = np.where(part == BACK, 0.5, 1.0) * rng.random(n)
    return part, u, rng.random(n)


@pytest.mark.parametrize("name", INVERTED)
def test_flow_parameters_invert_flow_coordinates(name):
    """(part, u, v) -> (U, s) -> (part, u, v) on every shape, to rounding; the coordinates are
    the rim's and the strand's arc-length fractions (surfaces.py)."""
    shape = INVERTED[name]
    part, u, v = random_points(3000, 1)
    U, s = chart.flow_coordinates(part, u, v, shape)
    np.testing.assert_array_equal(U, surfaces.rim_coordinate(u, shape))
    np.testing.assert_array_equal(s, surfaces.strand_coordinate(part, u, v, shape))
    got_part, got_u, got_v = chart.flow_parameters(U, s, shape)
    assert np.array_equal(got_part, part)
    np.testing.assert_allclose(got_u, u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_v, v, rtol=0, atol=1e-12)
    assert np.all((got_u[got_part == CAP] >= 0) & (got_u[got_part == CAP] < 1))


@pytest.mark.parametrize("name", INVERTED)
def test_flow_parameters_keep_what_reads_right(name):
    """Given the points' old parameters, only the moved points change: a point moved along its
    strand keeps its u, and one left where it was keeps all three exactly; the moved points'
    new parameters read as their new (U, s)."""
    shape = INVERTED[name]
    part, u, v = random_points(2000, 2)
    U, s = chart.flow_coordinates(part, u, v, shape)
    U, s = U.copy(), s.copy()
    across, along = np.arange(0, 200), np.arange(200, 400)
    U[across] = np.mod(U[across] + 0.003, 1.0)
    s[along] = np.clip(s[along] + 0.004, 0.0, 1.0)
    got_part, got_u, got_v = chart.flow_parameters(U, s, shape, near=(part, u, v))
    still = np.arange(400, 2000)
    assert np.array_equal(got_part[still], part[still])
    assert np.array_equal(got_u[still], u[still]) and np.array_equal(got_v[still], v[still])
    assert np.array_equal(got_u[along], u[along])
    assert np.all(got_u[across] != u[across]) and np.all(got_v[along] != v[along])
    back_U, back_s = chart.flow_coordinates(got_part, got_u, got_v, shape)
    np.testing.assert_allclose(back_U[:400], U[:400], rtol=0, atol=1e-14)
    np.testing.assert_allclose(back_s[:400], s[:400], rtol=0, atol=1e-14)
