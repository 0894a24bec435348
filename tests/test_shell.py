"""hairgen.shell: the one pointwise SPEC §1-§3, run as numpy (the grid stages) and compiled
(the bake's kernels), against the SPEC's reference vectors and tests/spec.py's formulas."""

import numpy as np
import pytest

from hairgen import shell
from hairgen.config import Displacement, Shape
from hairgen.jit import Kernel, prange
from hairgen.shell import (back_frame, back_scale, cap_factors, cap_frame, displaced, ease, sines,
                           turn, welded)
from tests.helpers import spec
from tests.helpers.meshes import vector_points

BARE = {"waves": [], "locks": [], "sway": [], "noise": {"amp": 0.0}}


def frame_and_displaced(part, u, v, k, waves, locks, sway, alpha, flow):
    """(frame (12, ...), D (3, ...)) of shell at arrays or scalars part (one part), u, v."""
    su, cu = turn(u)
    if part == 0:
        f = cap_frame(su, cu, *cap_factors(v), k)
    else:
        r, dr = back_scale(v, k[shell.TIP_SCALE])
        f = back_frame(su, cu, r, dr, v, k)
    d = displaced(f, sines(waves, v) + sines(locks, u), sines(sway, v), 0.0, alpha, flow,
                  sway.shape[0] > 0)
    return f, d


def _compiled_kernel(part, u, v, k, waves, locks, sway, alpha, flow, out):
    """out[i] = the frame (12) and D (3) of shell at (part[i], u[i], v[i]), compiled."""
    for i in prange(u.shape[0]):
        f, d = frame_and_displaced(part[i], u[i], v[i], k, waves, locks, sway, alpha, flow)
        for j in range(12):
            out[i, j] = f[j]
        for j in range(3):
            out[i, 12 + j] = d[j]


_compiled = Kernel(_compiled_kernel, helpers=(
    frame_and_displaced, turn, cap_factors, back_scale, cap_frame, back_frame, shell.unit,
    sines, displaced), parallel=False)


def compiled(part, u, v, k, cfg):
    out = np.empty((len(u), 15))
    _compiled(np.asarray(part, np.int64), np.asarray(u, float), np.asarray(v, float), k,
              *(shell.terms(t) for t in (cfg.waves, cfg.locks, cfg.sway)), float(cfg.alpha),
              bool(cfg.flow), out)
    return out


def numpy_form(part, u, v, k, cfg):
    f, d = frame_and_displaced(part, np.asarray(u, float), np.asarray(v, float), k,
                               *(shell.terms(t) for t in (cfg.waves, cfg.locks, cfg.sway)),
                               cfg.alpha, cfg.flow)
    return np.stack([np.broadcast_to(c, np.shape(u)) for c in (*f, *d)], axis=-1)


def test_the_compiled_shell_gives_the_reference_vectors():
    # SPEC §1-§2's vectors (P, dPdu, dPdv, N, P_v; noise off) by the bake's compiled form
    for case, point in vector_points():
        shape = Shape.model_validate(case["shape"], strict=False)
        cfg = Displacement.model_validate({**BARE, **case["displacement"]}, strict=False)
        part = 0 if point["part"] == "cap" else 1
        got = compiled([part], [point["u"]], [point["v"]], shell.constants_of(shape), cfg)[0]
        for key, at in (("P", 0), ("dPdu", 3), ("dPdv", 6), ("N", 9)):
            np.testing.assert_allclose(got[at:at + 3], point[key], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got[:3] + got[12:], point["P_v"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("shape", [
    {"radius": 0.1, "height": 0.3},
    {"radius": 0.1, "height": 0.3, "cap": {"width": 0.9, "depth": 1.15, "height": 1.1},
     "back": {"tip_scale": 1.4}},
])
def test_the_compiled_shell_is_the_numpy_shell(shape):
    # one evaluation, two arithmetics: the same operations, so equal but for the last bit of a
    # sine (numba's libm against numpy's)
    shape = Shape.model_validate(shape, strict=False)
    cfg = Displacement.model_validate({
        "alpha": 0.03, "flow": True, "waves": [{"freq": 2.5, "amp": -0.3}],
        "locks": [{"freq": 7, "amp": 0.1}, {"freq": 64, "amp": 0.01}],
        "sway": [{"freq": 1, "amp": 1.3}], "noise": {"amp": 0.0}}, strict=False)
    k = shell.constants_of(shape)
    rng = np.random.default_rng(4)
    for part in (0, 1):
        u = rng.uniform(0.0, 1.0 if part == 0 else 0.5, 500)
        v = rng.uniform(0.0, 1.0, 500)
        np.testing.assert_allclose(compiled(np.full(500, part), u, v, k, cfg),
                                   numpy_form(part, u, v, k, cfg), rtol=0, atol=1e-15)


def test_the_shell_is_spec_py_on_the_paper_shapes():
    # the numpy form against tests/spec.py's independent formulas, every term and the weld
    r, h = 0.1, 0.3
    cfg = Displacement.model_validate({
        "alpha": 0.02, "flow": True, "waves": [{"freq": 2.75, "amp": -0.25}],
        "locks": [{"freq": 20, "amp": 0.035}], "sway": [{"freq": 1, "amp": 1.3}],
        "noise": {"amp": 0.0}}, strict=False)
    k = shell.constants(r, h)
    rng = np.random.default_rng(5)
    for part, name in ((0, "cap"), (1, "back")):
        u = rng.uniform(0.0, 1.0 if part == 0 else 0.5, 300)
        v = rng.uniform(0.0, 1.0, 300)
        got = numpy_form(part, u, v, k, cfg)
        ref = spec.cap(u, v, r) if part == 0 else spec.back(u, v, r, h)
        for at, expected in zip((0, 3, 6, 9), ref):
            np.testing.assert_allclose(got[:, at:at + 3], expected, rtol=0, atol=1e-12)
        d = spec.displacement(name, u, v, cfg, r, h, np.zeros((1, 3)))
        np.testing.assert_allclose(got[:, 12:], d, rtol=0, atol=1e-12)
        # the weld's correction (SPEC §3) towards some target and the pole
        blend = 0.15
        target, pole = rng.normal(0, 0.01, (300, 3)), rng.normal(0, 0.01, 3)
        w_joint = ease(1.0 - v, blend) if part == 0 else ease(v, blend)
        w_pole = ease(v, blend) if part == 0 else 0.0 * v
        x = np.stack([welded(got[:, j], got[:, 12 + j], w_joint, target[:, j], w_pole, pole[j])
                      for j in range(3)], axis=1)
        t_joint = (1 - v) / blend if part == 0 else v / blend
        expected = ref[0] + d + spec.ease(t_joint)[:, None] * (target - d)
        if part == 0:
            expected = expected + spec.ease(v / blend)[:, None] * (pole - d)
        np.testing.assert_allclose(x, expected, rtol=0, atol=1e-12)
