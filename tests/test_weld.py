"""SPEC §3: the joint, the meridian and the pole closed into one disk, without step or crease."""

import numpy as np
import pytest

from hairgen import displace, surfaces, weld
from hairgen.mesh import BACK, CAP, face_normals, is_disk, topology
from tests.helpers.meshes import WAVY, small_config, welded

CONFIGS = {
    "plain": {},
    "wavy": {"displacement": WAVY},
    "no-flow-sharp-weld": {"displacement": {**WAVY, "flow": False}, "seam": {"blend": 0.0}},
    "wide-blend": {"displacement": WAVY, "seam": {"blend": 0.5}},
    "coarse": {"displacement": WAVY, "sampling": {"segments": 8, "cap_rings": 2, "back_rings": 1}},
    "turbulent": {"displacement": {**WAVY, "noise": {"amp": 0.5, "turbulence": True}}},
}
# SPEC §1's widened shapes: an elliptic cap over a flared back and over a narrowed one
ELLIPTIC = {"width": 0.9, "depth": 1.15, "height": 1.1}
SHAPES = {
    "flared": {"cap": ELLIPTIC, "back": {"tip_scale": 1.5}},
    "narrowed": {"cap": ELLIPTIC, "back": {"tip_scale": 0.6}},
    "flat-wide-cap": {"cap": {"width": 1.2, "depth": 0.8, "height": 0.6}},
}
CONFIGS.update({f"shape-{name}": {"displacement": WAVY, "shape": shape}
                for name, shape in SHAPES.items()})


@pytest.mark.parametrize("name", CONFIGS)
def test_welded_mesh_is_a_disk(name):
    cfg = small_config(**CONFIGS[name])
    mesh, report, *_ = welded(cfg)
    stats = topology(mesh)
    assert is_disk(stats), stats
    s, c, b = cfg.sampling.segments, cfg.sampling.cap_rings, cfg.sampling.back_rings
    assert stats["vertices"] == 1 + c * s + b * (s // 2 + 1)
    assert stats["faces"] == s + 2 * s * (c - 1) + s * b
    assert (stats["components"], stats["boundary_loops"], stats["euler"]) == (1, 1, 1)
    assert report["gap_m"] == pytest.approx(rim_mismatch(cfg), rel=1e-9)


def rim_mismatch(cfg) -> float:
    """The raw gap of SPEC §3 by hand: at the joint (cap v = 1, back v = 0, same u) the points,
    N, the locks and the noise agree; what differs is α·(dPdv_cap − dPdv_back) = α·(0, 0,
    H − πC/2) (with flow; C = cap.height·R, r′(0) = 0 on the back), α·N·Σ b·sin(2π·a) (the waves;
    sin 0 on the back) and α·dPdu·Σ f·sin(2π·e) (the sway, |dPdu| = 2π·√(A²sin²2πu + B²cos²2πu)
    on the rim's ellipse): three orthogonal directions; the largest over the joint's vertices."""
    d, r, h = cfg.displacement, cfg.shape.radius, cfg.shape.height
    a, b, c = (r * f for f in (cfg.shape.cap.width, cfg.shape.cap.depth, cfg.shape.cap.height))
    u = np.arange(cfg.sampling.segments // 2 + 1) / cfg.sampling.segments
    flow = (h - np.pi * c / 2) if d.flow else 0.0
    waves = sum(t.amp * np.sin(2 * np.pi * t.freq) for t in d.waves)
    speed = 2 * np.pi * np.sqrt((a * np.sin(2 * np.pi * u)) ** 2 + (b * np.cos(2 * np.pi * u)) ** 2)
    sway = speed * sum(t.amp * np.sin(2 * np.pi * t.freq) for t in d.sway)
    return float(abs(d.alpha) * np.sqrt(flow**2 + waves**2 + sway**2).max())


def test_normals_face_outward_and_are_unit(wavy_config):
    mesh, *_ = welded(wavy_config)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1, atol=1e-12)
    radial = np.where(mesh.part[:, None] == CAP, mesh.vertices, mesh.vertices * [1, 1, 0])
    assert np.all(np.einsum("ij,ij->i", mesh.normals, radial) > 0)


def test_joint_vertex_is_the_mean_of_both_sides_and_gap_is_reported(wavy_config):
    mesh, report, grid, field = welded(wavy_config)
    s, c = wavy_config.sampling.segments, wavy_config.sampling.cap_rings
    h = s // 2
    rim, top = field.cap[-1, : h + 1], field.back[0]
    joint_ids = 1 + (c - 1) * s + np.arange(h + 1)
    np.testing.assert_allclose(mesh.vertices[joint_ids], grid.back.P[0] + 0.5 * (rim + top),
                               atol=1e-15)
    assert report["gap_m"] == pytest.approx(np.linalg.norm(rim - top, axis=1).max(), rel=1e-12)
    # the joint vertices are the ones both parts' faces use: shared, not coincident copies
    back_faces = mesh.faces[np.any(mesh.part[mesh.faces] == BACK, axis=1)]
    assert set(joint_ids) <= set(back_faces.ravel().tolist())
    assert topology(mesh)["duplicate_vertices"] == 0


def test_outside_the_blend_bands_points_are_the_raw_displacement(wavy_config):
    mesh, _, grid, field = welded(wavy_config)
    s, c = wavy_config.sampling.segments, wavy_config.sampling.cap_rings
    blend = wavy_config.seam.blend
    cap_ids = 1 + np.arange(c * s).reshape(c, s)
    free = (grid.cap_v > blend) & (grid.cap_v < 1 - blend)
    np.testing.assert_allclose(mesh.vertices[cap_ids[free]], (grid.cap.P + field.cap)[free],
                               atol=1e-15)
    h, b = s // 2, len(grid.back_v) - 1
    back_ids = 1 + c * s + np.arange(b * (h + 1)).reshape(b, h + 1)
    free = grid.back_v[1:] > blend
    np.testing.assert_allclose(mesh.vertices[back_ids[free]],
                               (grid.back.P[1:] + field.back[1:])[free], atol=1e-15)


def test_pole_is_one_vertex_with_the_mean_of_its_ring_limit(wavy_config):
    mesh, _, grid, field = welded(wavy_config)
    np.testing.assert_allclose(mesh.vertices[0], [0, 0, wavy_config.shape.radius]
                               + field.crown.mean(axis=0), atol=1e-15)
    fan = mesh.faces[np.any(mesh.faces == 0, axis=1)]
    assert len(fan) == wavy_config.sampling.segments


def test_meridian_is_shared(wavy_config):
    mesh, *_ = welded(wavy_config)
    # every cap edge across u = 0 ≡ 1 joins column S-1 to column 0: no crack, no copies
    s = wavy_config.sampling.segments
    cap_cols = (np.arange(len(mesh.vertices)) - 1) % s
    on_cap = np.all(mesh.part[mesh.faces] == CAP, axis=1) & np.all(mesh.faces > 0, axis=1)
    cols = cap_cols[mesh.faces[on_cap]]
    wrapping = np.any(cols == 0, axis=1) & np.any(cols == s - 1, axis=1)
    assert wrapping.sum() == 2 * (wavy_config.sampling.cap_rings - 1)


def test_ease_is_c1():
    b = 0.1
    t = np.linspace(0, b, 101)
    w = weld.ease(t, b)
    assert w[0] == 1 and w[-1] == 0 and np.all(np.diff(w) <= 0)
    eps = 1e-7
    slope0 = (weld.ease(eps, b) - 1) / eps
    slope1 = (weld.ease(b - eps, b) - 0) / eps
    assert abs(slope0) < 1e-4 and abs(slope1) < 1e-4
    assert weld.ease(b * 2, b) == 0 and weld.ease(0.0, 0.0) == 1 and weld.ease(0.01, 0.0) == 0


def _kink_across_joint(blend, shape=None):
    """Largest turn of the displaced meridian polylines where they cross the joint (radians)."""
    cfg = small_config(displacement={**WAVY, "noise": {"amp": 0.0}},
                       sampling={"segments": 16, "cap_rings": 64, "back_rings": 96},
                       seam={"blend": blend}, **({"shape": shape} if shape else {}))
    mesh, _, grid, _ = welded(cfg)
    s, c = 16, 64
    h = s // 2
    worst = 0.0
    for j in range(h + 1):
        above = mesh.vertices[1 + (c - 2) * s + j]
        at = mesh.vertices[1 + (c - 1) * s + j]
        below = mesh.vertices[1 + c * s + j]
        a, b = at - above, below - at
        worst = max(worst, np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
    return worst


def test_blend_removes_the_crease_at_the_joint():
    # measured: 0.78 rad for the plain C⁰ weld, 0.055 rad with a 0.1 blend (the meridian's
    # own turn between rings is up to ~0.3 rad with these waves)
    sharp, smooth = _kink_across_joint(0.0), _kink_across_joint(0.1)
    assert sharp > 0.5  # the plain C⁰ weld bends visibly at the joint
    assert smooth < 0.1 and smooth < sharp / 5  # the C¹ blend carries the meridian through it


def _base_normals(cfg, mesh) -> np.ndarray:
    """SPEC §1's N of the undisplaced shell at every vertex's (part, u, v)."""
    return np.where((mesh.part == CAP)[:, None], surfaces.cap_of(cfg.shape, mesh.u, mesh.v).N,
                    surfaces.back_of(cfg.shape, mesh.u, mesh.v).N)


@pytest.mark.parametrize("name", SHAPES)
def test_widened_shells_face_outward_and_close_the_joint(name):
    """On the widened shapes the welded normals stay within a few tens of degrees of SPEC §1's
    outward N, the joint ring is still one set of shared vertices on the shell's joint, and the
    pole is the crown (0, 0, C) moved by the mean of its ring's limit."""
    cfg = small_config(displacement=WAVY, shape=SHAPES[name])
    mesh, report, grid, field = welded(cfg)
    assert np.einsum("ij,ij->i", mesh.normals, _base_normals(cfg, mesh)).min() > 0.5
    s, c = cfg.sampling.segments, cfg.sampling.cap_rings
    h = s // 2
    a, b = cfg.shape.cap.width * cfg.shape.radius, cfg.shape.cap.depth * cfg.shape.radius
    u = np.arange(h + 1) / s
    rim = np.column_stack([a * np.cos(2 * np.pi * u), b * np.sin(2 * np.pi * u), 0 * u])
    joint_ids = 1 + (c - 1) * s + np.arange(h + 1)
    mean = 0.5 * (field.cap[-1, : h + 1] + field.back[0])
    np.testing.assert_allclose(mesh.vertices[joint_ids], rim + mean, atol=1e-15)
    crown = [0, 0, cfg.shape.cap.height * cfg.shape.radius]
    np.testing.assert_allclose(mesh.vertices[0], crown + field.crown.mean(axis=0), atol=1e-15)
    assert report["gap_m"] == pytest.approx(
        np.linalg.norm(field.cap[-1, : h + 1] - field.back[0], axis=1).max(), rel=1e-12)


@pytest.mark.parametrize("name", ["flared", "narrowed"])
def test_blend_removes_the_crease_on_a_widened_shell(name):
    """The flared and narrowed back meet the elliptic cap without a crease, as the paper's do:
    the joint's G¹ (r′(0) = 0) survives the weld's C¹ blend."""
    shape = SHAPES[name]
    assert _kink_across_joint(0.1, shape) < 0.1 < 0.5 < _kink_across_joint(0.0, shape)


@pytest.mark.parametrize("key, limit", [("height", 0.2449), ("width", 0.2792)])
def test_the_fold_check_limits_are_where_the_shell_folds(key, limit):
    """A cap whose rim the displacement pushes inward by 6 mm (waves 0.3·sin(πv/2) against N,
    α = 0.02): 25 % inside the config check's limit (R·min²/max > 6 mm: height > √0.06 = 0.245
    under width 1; width > √(0.06·1.3) = 0.279 under height 1.3) the welded shell has folded
    faces, facing into the head; 10 % outside it none."""
    from hairgen.config.folds import first_fold

    extra = {"height": 1.3} if key == "width" else {}
    disp = {"alpha": 0.02, "flow": False, "waves": [{"freq": 0.25, "amp": -0.3}], "locks": [],
            "sway": [], "noise": {"amp": 0.0}}
    sampling = {"segments": 256, "cap_rings": 128, "back_rings": 32}

    def folded(value):
        cfg = small_config(displacement=disp, sampling=sampling,
                           shape={"cap": {key: value, **extra}})
        mesh, *_ = welded(cfg)
        normals = face_normals(mesh.vertices, mesh.faces)
        base = _base_normals(cfg, mesh)[mesh.faces[:, 1]]  # corner 1: never the pole
        return first_fold(cfg) is not None, int(np.sum(np.einsum("ij,ij->i", normals, base) < 0))

    refused, flipped = folded(0.75 * limit)
    assert refused and flipped > 100
    refused, flipped = folded(1.1 * limit)
    assert not refused and flipped == 0


@pytest.mark.parametrize("blend", [0.25, 0.5])
def test_inside_the_blend_bands_each_side_eases_into_the_shared_value(blend):
    """SPEC §3 from tests/spec.py: a joint vertex is P + the mean of both sides' raw
    displacements; within `blend` (a fraction of each part's v) a vertex is P + D + w·(J − D)
    with the C¹ weight w of its distance from the joint, and likewise toward the pole's mean
    of its ring's limit; beyond the bands, P + D. (The cap's open front, u > 1/2, is left out:
    its rim carries the joint's end corrections instead.)"""
    from hairgen import noise
    from hairgen.pipeline import stage_rng
    from tests.helpers import spec

    cfg = small_config(displacement=WAVY, seam={"blend": blend},
                       sampling={"segments": 16, "cap_rings": 20, "back_rings": 20})
    mesh = welded(cfg)[0]
    d, r, h = cfg.displacement, cfg.shape.radius, cfg.shape.height
    offsets = noise.octave_offsets(stage_rng(cfg.seed, "displace"), d.noise.octaves)
    u, v = mesh.u, mesh.v

    def raw(part, u, v):
        return spec.displacement(part, u, v, d, r, h, offsets)

    joint = 0.5 * (raw("cap", u, np.ones_like(u)) + raw("back", u, np.zeros_like(u)))
    s = cfg.sampling.segments
    pole = raw("cap", np.arange(s) / s, np.zeros(s)).mean(axis=0)

    cap = (mesh.part == CAP) & (u <= 0.5) & (v > 0)
    D = raw("cap", u[cap], v[cap])
    w_joint = spec.ease((1 - v[cap]) / blend)[:, None]
    w_pole = spec.ease(v[cap] / blend)[:, None]
    expected = spec.cap(u[cap], v[cap], r)[0] + D + w_joint * (joint[cap] - D) \
        + w_pole * (pole - D)
    np.testing.assert_allclose(mesh.vertices[cap], expected, rtol=0, atol=1e-12)
    back = mesh.part == BACK
    D = raw("back", u[back], v[back])
    w = spec.ease(v[back] / blend)[:, None]
    expected = spec.back(u[back], v[back], r, h)[0] + D + w * (joint[back] - D)
    np.testing.assert_allclose(mesh.vertices[back], expected, rtol=0, atol=1e-12)
    # The bands are really exercised: several rings on each side, the joint displacement
    # visibly different from either side's own.
    assert np.count_nonzero((w_joint > 0) & (w_joint < 1)) >= 3 * (s // 2 + 1)
    assert np.count_nonzero((w > 0) & (w < 1)) >= 3 * (s // 2 + 1)
    assert np.abs(raw("cap", u, np.ones_like(u)) - joint).max() > 1e-3
