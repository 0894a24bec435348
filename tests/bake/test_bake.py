"""hairgen/bake against SPEC §10: the exact surface, the chart's inverse, and the maps of a real
build checked the way their users use them: the normal map decoded in the GLB's own tangent
frames (within 2° of the surface's normal), the displacement map displacing a finely subdivided
copy of the light mesh onto the full-resolution surface, a pyrender render of the light mesh with
its normal map against the full-resolution mesh without one, and the files wired into the GLB,
MTL and USD by their names."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hairgen import surfaces
from hairgen.bake import Surface, file_name
from hairgen.bake.chart import rim_azimuth, strand_point, texel_chart
from hairgen.bake.images import read_exr_rgb
from hairgen.config import Config
from hairgen.mesh import to_export_frame
from hairgen.pipeline import build, stage_rng
from hairgen.uv.layout import FlowLayout
from tests.helpers import ROOT
from tests.helpers.glb import accessor, read_glb
from tests.helpers.gltf_validator import validate_bytes
from tests.helpers.meshes import WAVY, small_config, welded
from tests.helpers.png_reader import read_png
from tests.helpers.usd_validator import findings

ELLIPTIC = {"width": 0.9, "depth": 1.15, "height": 1.1}
SURFACES = {
    "default": {},
    "wavy": {"displacement": WAVY},
    "sharp-weld": {"displacement": {**WAVY, "flow": False}, "seam": {"blend": 0.0}},
    "wide-blend": {"displacement": WAVY, "seam": {"blend": 0.5}},
    "turbulent": {"displacement": {**WAVY, "noise": {"amp": 0.5, "turbulence": True}}},
    "flared": {"displacement": WAVY, "shape": {"cap": ELLIPTIC, "back": {"tip_scale": 1.5}}},
    "narrowed": {"displacement": WAVY, "shape": {"cap": ELLIPTIC, "back": {"tip_scale": 0.6}}},
}


def surface_of(cfg: Config) -> Surface:
    return Surface(cfg.shape, cfg.displacement, cfg.seam, cfg.sampling,
                   stage_rng(cfg.seed, "displace"))


def export(a):
    return np.stack([a[:, 0], a[:, 2], -a[:, 1]], axis=1)


def unit(a):
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def degrees_between(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", unit(a), unit(b)), -1, 1)))


# --- the exact surface --------------------------------------------------------------------


@pytest.mark.parametrize("name", SURFACES)
def test_the_surface_is_the_welded_grid_at_its_vertices(name):
    # SPEC §1-§3 evaluated anywhere must be the pipeline's welded vertices where it sampled
    cfg = small_config(**SURFACES[name])
    mesh, *_ = welded(cfg)
    points, normals = surface_of(cfg).at(mesh.part, mesh.u, mesh.v)
    assert np.abs(points - mesh.vertices).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    # outward, as the welded mesh's own normals (a coarse grid: within a wide cone)
    assert np.einsum("ij,ij->i", normals, mesh.normals).min() > 0.3


@pytest.mark.parametrize("name", ["wavy", "flared"])
def test_the_surface_normal_is_the_cross_product_of_its_partials(name):
    # central differences taken here, step 1e-5, against the kernel's own: the normal is the
    # surface's, X_v × X_u (outward), to far better than the maps need
    cfg = small_config(**SURFACES[name])
    surface = surface_of(cfg)
    rng = np.random.default_rng(5)
    n = 400
    part = (rng.random(n) < 0.5).astype(np.int8)
    u = np.where(part == 0, rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 0.5, n))
    v = rng.uniform(0.02, 0.98, n)
    h = 1e-5
    _, normals = surface.at(part, u, v)
    xu = surface.at(part, u + h, v)[0] - surface.at(part, u - h, v)[0]
    xv = surface.at(part, u, v + h)[0] - surface.at(part, u, v - h)[0]
    assert degrees_between(normals, np.cross(xv, xu)).max() < 1e-3


@pytest.mark.parametrize("mode", ["plain", "signed", "turbulence"])
def test_the_noise_gradient_is_the_derivative_of_the_noise(mode):
    # the surface extrapolates the 1/f noise by its analytic gradient
    # (noise_gradient.fractal_grad_at, run here as plain Python): its value is noise.fractal's,
    # its gradient the central difference of noise.fractal
    from hairgen import noise, noise_gradient

    rng = np.random.default_rng(8)
    offsets = noise.octave_offsets(rng, 4)
    points = rng.uniform(-2.0, 2.0, (40, 3))
    flags = {"plain": (False, False), "signed": (True, False), "turbulence": (False, True)}[mode]
    kind = {"plain": noise.MODE_PLAIN, "signed": noise.MODE_SIGNED,
            "turbulence": noise.MODE_TURBULENCE}[mode]
    scales, weights = 3.0 * 2.0 ** np.arange(4), 0.5 ** np.arange(4)
    h = 1e-6
    for p in points:
        value, *grad = noise_gradient.fractal_grad_at(*p, scales, weights, offsets, kind, 0.7,
                                                      noise.TABLE, noise.GX, noise.GY, noise.GZ,
                                                      noise.HALF_OVER_BOUND)
        assert value == pytest.approx(noise.fractal(p[None], 0.7, 3.0, 4, *flags, offsets)[0],
                                      abs=1e-12)
        steps = np.eye(3) * h
        central = (noise.fractal(p + steps, 0.7, 3.0, 4, *flags, offsets)
                   - noise.fractal(p - steps, 0.7, 3.0, 4, *flags, offsets)) / (2 * h)
        np.testing.assert_allclose(grad, central, atol=1e-6 * max(1.0, np.abs(central).max()))


@pytest.mark.parametrize("mode", ["plain", "signed", "turbulence"])
def test_the_noise_gradient_along_a_row_is_the_noise_gradient(mode):
    # the surface's kernel takes the noise a row of texels at a time
    # (noise_gradient.fractal_grad_row, its cells' columns kept while the row stays in them): the
    # same value and gradient as noise_gradient.fractal_grad_at to rounding, on rows that share
    # z, cross cells, and alternate with other rows (a texel row holds points of two parts, and
    # of both charts of `packed`)
    from hairgen import noise, noise_gradient

    rng = np.random.default_rng(9)
    offsets = noise.octave_offsets(rng, 4)
    kind = {"plain": noise.MODE_PLAIN, "signed": noise.MODE_SIGNED,
            "turbulence": noise.MODE_TURBULENCE}[mode]
    scales, weights = 3.0 * 2.0 ** np.arange(4), 0.5 ** np.arange(4)
    tables = (noise.TABLE, noise.GX, noise.GY, noise.GZ, noise.HALF_OVER_BOUND)
    cells = np.full(4 * noise_gradient.ROW_CACHE, np.nan)
    rows = [(z, rng.uniform(-2.0, 2.0, 2)) for z in rng.uniform(-2.0, 2.0, 6)]
    for step in range(60):
        z, start = rows[step % 3 if step < 30 else 3 + step % 3]
        p = (start[0] + 0.013 * step, start[1] - 0.007 * step, z)  # ~2.5 cells at scale 24
        row = noise_gradient.fractal_grad_row(*p, scales, weights, offsets, kind, 0.7, *tables,
                                              cells)
        at = noise_gradient.fractal_grad_at(*p, scales, weights, offsets, kind, 0.7, *tables)
        np.testing.assert_allclose(row, at, rtol=1e-12, atol=1e-12)
    assert cells.reshape(4, -1)[:, 2].tolist() == (rows[5][0] * scales + offsets[:, 2]).tolist()


def test_the_surface_is_as_fine_as_a_dense_grid_says():
    # the welded mesh's normals converge to the exact ones as the grid refines (four times
    # finer: about eight times closer)
    spread = []
    for segments in (128, 512):
        cfg = small_config(sampling={"segments": segments, "cap_rings": segments // 4,
                                     "back_rings": segments // 2})
        mesh, *_ = welded(cfg)
        _, normals = surface_of(cfg).at(mesh.part, mesh.u, mesh.v)
        spread.append(np.median(degrees_between(normals, mesh.normals)))
    assert spread[1] < spread[0] / 6


# --- the chart's inverse ------------------------------------------------------------------


@pytest.mark.parametrize("shape", [{}, {"cap": ELLIPTIC}, {"cap": ELLIPTIC,
                                                            "back": {"tip_scale": 1.5}},
                                   {"cap": {"width": 1.0, "depth": 1.0, "height": 0.6},
                                    "back": {"tip_scale": 0.7}}])
def test_texels_map_back_to_the_surface_coordinates_they_came_from(shape):
    cfg = small_config(shape=shape)
    rng = np.random.default_rng(2)
    n = 500
    part = (rng.random(n) < 0.5).astype(np.int8)
    u = np.where(part == 0, rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 0.5, n))
    v = rng.uniform(0.0, 1.0, n)
    s = surfaces.strand_coordinate(part, u, v, cfg.shape)
    back_part, back_v = strand_point(cfg.shape, u, s)
    assert (back_part == part).all()
    # the table's first guess and two Newton steps on the exact arc length: to rounding
    assert np.abs(back_v - v).max() < 1e-12
    # points sharing an azimuth, given once per group (texels of one column)
    groups = np.array([0.1, 0.3, 0.45])
    key = rng.integers(0, 3, n)
    part = (rng.random(n) < 0.5).astype(np.int8)
    s = surfaces.strand_coordinate(part, groups[key], v, cfg.shape)
    back_part, back_v = strand_point(cfg.shape, groups, s, key)
    assert (back_part == part).all() and np.abs(back_v - v).max() < 1e-12
    U = surfaces.rim_coordinate(u, cfg.shape)
    assert np.abs(rim_azimuth(U, cfg.shape) - u).max() < 1e-12
    assert np.abs(rim_azimuth(U + 1.0, cfg.shape) - (u + 1.0)).max() < 1e-12


def test_texel_centres_follow_the_layout():
    # U = (x − 0.1)/0.8, s = 1 − (y − 0.2)/0.6 on 10 texels: column 1's centre x = 0.15 is
    # U = 1/16; row 2's centre y = 0.75 is s = 1/12, on the cap of the paper's shape (the cap
    # is (π/2)·R of the strand's (π/2)·R + H), row 8's y = 0.15 below the tips (clipped to s = 1)
    cfg = small_config()
    layout = FlowLayout("l-shape", 1.0, 0.1, 0.2, 0.8, 0.6)
    part, key, v, azimuths = texel_chart(layout, cfg.shape, 10, np.array([21, 81]))
    np.testing.assert_allclose(azimuths[key], [0.0625, 0.0625])
    cap = 0.5 * np.pi * cfg.shape.radius
    np.testing.assert_allclose(v, [(cap + cfg.shape.height) / 12 / cap, 1.0])
    assert list(part) == [0, 1]


@pytest.mark.parametrize("shape", [{}, {"cap": ELLIPTIC, "back": {"tip_scale": 1.5}}])
def test_texels_computed_a_block_at_a_time_are_the_ones_computed_at_once(shape):
    """`Texels` locates and computes its texels a block at a time: the surface and the texture
    set's values are those of one block holding them all, to the bit (blocks of 1000 texels,
    the last one short; on the paper's shape and off it, where the inverse of the arc length
    starts from a table over every group of texels)."""
    from hairgen.bake import Strands, Texels

    cfg = small_config(shape=shape, displacement=WAVY)
    layout = FlowLayout("l-shape", 1.0, 0.1, 0.2, 0.8, 0.6)
    n = 96
    index = np.flatnonzero(np.random.default_rng(4).random(n * n) < 0.7).astype(np.int32)
    assert len(index) > 3000 and len(index) % 1000
    texset = Strands(cfg.material, cfg.displacement.locks, cfg.seed)
    baked = []
    for block in (1000, len(index)):
        texels = Texels(surface_of(cfg), layout, cfg.shape, n, texset=texset, block=block)
        baked.append({k: a[index] for k, a in texels.texset_at(index).items()})
    for k in baked[0]:
        assert np.array_equal(baked[0][k], baked[1][k]), k
    points, normals = texels.surface_at(index[::7])
    assert np.array_equal(points, baked[1]["points"][::7])
    assert np.array_equal(normals, baked[1]["normals"][::7])


def test_a_packed_layout_is_rebuilt_from_its_report():
    """The baker's layout (FlowLayout.of_report of the manifest's uv.layout) is the uv stage's:
    every texel lands in the same chart at the same (U, s)."""
    from hairgen import decimate, uv
    from hairgen.uv import flow_chart
    from hairgen.uv.layout import fit_layout

    cfg = small_config(uv={"layout": "packed"}, decimate={"target_faces": 1500})
    mesh, _ = decimate.decimate(welded(cfg)[0], cfg.decimate, cfg.shape,
                                stage_rng(cfg.seed, "decimate"))
    _, report = uv.unwrap(mesh, cfg.uv, cfg.shape)
    rebuilt = FlowLayout.of_report(report["layout"], cfg.shape)
    fitted = fit_layout(cfg.shape, cfg.uv, [flow_chart(mesh, cfg.shape)])
    assert rebuilt.kind == fitted.kind == "packed" and rebuilt.side == fitted.side
    assert rebuilt.cuts == fitted.cuts and rebuilt.greedy == fitted.greedy
    n = 256
    centres = np.stack(np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n),
                       axis=-1).reshape(-1, 2)
    (U, s, second), (U2, s2, second2) = rebuilt.locate(centres), fitted.locate(centres)
    assert second.any() and np.array_equal(second, second2)
    assert np.abs(U - U2).max() < 1e-12 and np.abs(s - s2).max() < 1e-12


def test_the_maps_files_do_not_depend_on_the_encoders_threads():
    """The 16-bit PNG is deflated in pieces by zlib-ng: one zlib stream, which inflates back
    to the filtered rows and is the very one the standard zlib module writes for those pieces
    (level 6, run-length). The EXR's bytes are the same whatever OpenEXR's thread pool
    (`exr_rgb` gives it one thread per core)."""
    import struct
    import zlib

    import OpenEXR

    from hairgen.bake.images import PIECES, exr_rgb, png_image

    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 65535, (64, 48, 3)).astype(np.uint16)
    data = png_image(rgb)
    length = struct.unpack(">I", data[33:37])[0]  # after the signature and IHDR
    assert data[37:41] == b"IDAT"
    stream = data[41:41 + length]
    rows = zlib.decompress(stream)
    filtered = np.frombuffer(rows, np.uint8).reshape(64, -1)
    raw = np.cumsum(filtered[:, 1:], axis=0, dtype=np.uint8)  # undo the Up filter
    assert np.array_equal(raw.view(">u2").reshape(64, 48, 3), rgb)
    pieces = np.array_split(filtered, PIECES)
    body = b""
    for k, piece in enumerate(pieces):
        packer = zlib.compressobj(6, zlib.DEFLATED, -15, 9, zlib.Z_RLE)
        body += packer.compress(piece.tobytes()) + packer.flush(
            zlib.Z_FINISH if k == len(pieces) - 1 else zlib.Z_SYNC_FLUSH)
    assert stream == b"\x78\x01" + body + struct.pack(">I", zlib.adler32(rows))

    image = rng.normal(0, 1e-3, (40, 40, 3)).astype(np.float32)
    before = OpenEXR.global_thread_count()
    try:
        first = exr_rgb(image)
        OpenEXR.set_global_thread_count(max(8, before))
        assert exr_rgb(image) == first
    finally:
        OpenEXR.set_global_thread_count(before)
    assert np.array_equal(read_exr_rgb(first), image)


def test_the_fill_past_the_chart_takes_the_nearest_chart_texel():
    """SPEC §10: the maps are dilated past the chart's edge. Every texel outside the chart holds
    the value of a chart texel at the least chessboard distance from it (texels inside keep
    theirs), so a mipmap of the chart's edge mixes only chart values."""
    from hairgen.bake.raster import fill_outside

    rng = np.random.default_rng(5)
    n = 24
    inside = np.zeros((n, n), bool)
    inside[5:11, 3:9] = True  # two charts and a stray texel
    inside[14:20, 12:22] = True
    inside[2, 20] = True
    image = rng.integers(0, 65535, (n, n, 3)).astype(np.uint16)
    filled = fill_outside(image.copy(), inside)
    assert np.array_equal(filled[inside], image[inside])
    rows, cols = np.nonzero(inside)
    for r in range(n):
        for c in range(n):
            if inside[r, c]:
                continue
            distance = np.maximum(np.abs(rows - r), np.abs(cols - c))
            nearest = distance == distance.min()
            assert any(np.array_equal(filled[r, c], image[i, j])
                       for i, j in zip(rows[nearest], cols[nearest])), (r, c)


# --- a real build -------------------------------------------------------------------------

SMOOTH = {**WAVY, "noise": {"amp": 0.2, "freq": 2.0, "octaves": 2, "signed": True,
                            "turbulence": False}}
BAKED = {"name": "baked-hair", "seed": 3,
         "sampling": {"segments": 256, "cap_rings": 64, "back_rings": 128},
         "displacement": SMOOTH, "decimate": {"target_faces": 1500},
         "uv": {"resolution": 256, "padding": 4},
         "bake": {"resolution": 256, "maps": ["normal", "displacement"]},
         "preview": {"enabled": False}}


@pytest.fixture(scope="module", params=["l-shape", "packed"])
def baked(request, tmp_path_factory):
    """(config, result) of a small build with both maps, on either flow layout."""
    cfg = Config.model_validate({**BAKED, "uv": {**BAKED["uv"], "layout": request.param}},
                                strict=False)
    return cfg, build(cfg, tmp_path_factory.mktemp("baked"))


def glb_frames(data: bytes):
    """POSITION, NORMAL, TANGENT, TEXCOORD_0 (V up) and the faces, read from GLB bytes."""
    doc, binary = read_glb(data)
    prim = doc["meshes"][0]["primitives"][0]
    attrs = {k: accessor(doc, binary, i) for k, i in prim["attributes"].items()}
    faces = accessor(doc, binary, prim["indices"]).reshape(-1, 3).astype(np.int64)
    uv = np.column_stack([attrs["TEXCOORD_0"][:, 0], 1.0 - attrs["TEXCOORD_0"][:, 1]])
    return doc, binary, attrs, uv, faces


def locate(uv, faces, points):
    """(face, barycentric weights) of each 2-D point in the UV triangles (brute force)."""
    a, b, c = (uv[faces[:, k]] for k in range(3))
    found, weights = np.full(len(points), -1), np.zeros((len(points), 3))
    for i, p in enumerate(points):
        det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
        w1 = ((p[0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (p[1] - a[:, 1])) / det
        w2 = ((b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (p[0] - a[:, 0]) * (b[:, 1] - a[:, 1])) / det
        hit = np.flatnonzero((w1 >= 0) & (w2 >= 0) & (w1 + w2 <= 1))
        if len(hit):
            found[i] = hit[0]
            weights[i] = [1 - w1[hit[0]] - w2[hit[0]], w1[hit[0]], w2[hit[0]]]
    return found, weights


def texel_surface(cfg, result, rows, cols, n=None):
    """The exact surface (points, normals; export frame) at texel centres of an n² map (None:
    cfg.bake.resolution), by the chart's inverse of the build's own layout."""
    n = n or cfg.bake.resolution
    layout = FlowLayout.of_report(result.manifest["uv"]["layout"], cfg.shape)
    part, key, v, azimuths = texel_chart(layout, cfg.shape, n, rows * n + cols)
    u = np.where(part == 0, np.mod(azimuths[key], 1.0), azimuths[key])
    points, normals = surface_of(cfg).at(part, u, v)
    return export(points), export(normals)


def sampled_texels(uv, faces, n, count, seed):
    """(rows, cols, face, weights) of `count` random texels inside the GLB's chart."""
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(0, n, 6 * count), rng.integers(0, n, 6 * count)
    centres = np.column_stack([(cols + 0.5) / n, 1.0 - (rows + 0.5) / n])
    face, weights = locate(uv, faces, centres)
    keep = np.flatnonzero(face >= 0)[:count]
    assert len(keep) == count
    return rows[keep], cols[keep], face[keep], weights[keep]


def normal_map_error(cfg, result, png: str, glb: str, count: int = 300, seed: int = 11):
    """(degrees between the normal decoded from the map in the GLB's own frame and the exact
    surface's at sampled texels, the same for the level's interpolated normal)."""
    image = read_png(result.files[png])
    top = float(np.iinfo(image.dtype).max)
    image = image.astype(np.float64)
    n = image.shape[0]
    assert image.shape == (n, n, 3)
    _, _, attrs, uv, faces = glb_frames(result.files[glb])
    rows, cols, face, weights = sampled_texels(uv, faces, n, count, seed=seed)
    tri = faces[face]

    def lerp(values):
        return np.einsum("ij,ijk->ik", weights, values[tri])

    normal, tangent = attrs["NORMAL"].astype(np.float64), attrs["TANGENT"].astype(np.float64)
    bitangent = np.cross(normal, tangent[:, :3]) * tangent[:, 3:]
    t, b, nn = unit(lerp(tangent[:, :3])), unit(lerp(bitangent)), unit(lerp(normal))
    stored = image[rows, cols] / top * 2.0 - 1.0
    decoded = stored[:, :1] * t + stored[:, 1:2] * b + stored[:, 2:] * nn
    _, exact = texel_surface(cfg, result, rows, cols, n)
    return degrees_between(decoded, exact), degrees_between(nn, exact)


def test_the_normal_map_gives_the_surface_normal_within_2_degrees(baked):
    # SPEC §10: decoded in the GLB's own frame (TANGENT, B = cross(N, T)·w per vertex,
    # interpolated, normalised per fragment; green up), the map gives the exact surface's
    # normal; the level's own interpolated normal does not
    cfg, result = baked
    error, interpolated = normal_map_error(cfg, result, "baked-hair_normal.png",
                                           "baked-hair.glb")
    assert error.max() < 2.0, error.max()
    assert interpolated.max() > 5.0
    report = result.manifest["bake"]["level"]["normal"]
    assert report["max_angle_deg"] < 0.01 and report["convention"] == "opengl"
    assert report["per_fragment_mean_angle_deg"] < 2.0


def test_an_8_bit_normal_map_gives_the_surface_normal_within_2_degrees(tmp_path):
    # SPEC §10: `bake.bits: 8`, what games ship: an 8-bit PNG, decoded as v/255·2 − 1, still
    # the exact surface's normal within the quantisation's half a degree or so
    cfg = Config.model_validate({**BAKED, "bake": {"resolution": 256, "maps": ["normal"],
                                                   "bits": 8}}, strict=False)
    result = build(cfg, tmp_path)
    data = result.files["baked-hair_normal.png"]
    assert data[24] == 8 and read_png(data).dtype == np.uint8  # IHDR's bit depth
    error, interpolated = normal_map_error(cfg, result, "baked-hair_normal.png",
                                           "baked-hair.glb")
    assert error.max() < 2.0 and interpolated.max() > 5.0, (error.max(), interpolated.max())
    report = result.manifest["bake"]["level"]["normal"]
    assert report["bits"] == 8 and 0.05 < report["max_angle_deg"] < 1.0


CHAIN = {**BAKED, "name": "baked-chain", "decimate": {"lods": [1500, 400]},
         "uv": {**BAKED["uv"], "layout": "packed"}, "bake": {"resolution": [256, 128],
                                                             "maps": ["normal"]}}


@pytest.mark.slow
def test_each_level_of_a_lod_chain_has_its_own_map_of_the_one_surface(tmp_path):
    """SPEC §4, §10: `<name>_LOD<n>_normal.png` per level at that level's own resolution, each
    within 2° in its own level's GLB frame, wired into that level's GLB and MTL; the one USD
    binds each variant's Mesh to a material of its own that reads its level's map."""
    from pxr import Usd, UsdShade

    cfg = Config.model_validate(CHAIN, strict=False)
    result = build(cfg, tmp_path)
    for k, level in enumerate(result.manifest["lods"]):
        stem = f"baked-chain_LOD{k}"
        png = file_name("baked-chain", "normal", k)
        assert png == f"{stem}_normal.png" and png in level["files"]
        n = cfg.bake.resolution[k]
        assert read_png(result.files[png]).shape == (n, n, 3)
        assert result.manifest["bake"][f"LOD{k}"]["resolution"] == n
        error, _ = normal_map_error(cfg, result, png, f"{stem}.glb")
        assert error.max() < 2.0, (k, error.max())
        assert f"norm {png}\n" in result.files[f"{stem}.mtl"].decode()
        doc, *_ = glb_frames(result.files[f"{stem}.glb"])
        assert doc["images"][0]["name"] == png
        report = validate_bytes(result.files[f"{stem}.glb"], f"{stem}.glb")["issues"]
        assert (report["numErrors"], report["numWarnings"]) == (0, 0), report["messages"]
    usd = result.folder / "baked-chain.usda"
    assert findings(usd) == {"errors": [], "warnings": []}
    stage = Usd.Stage.Open(str(usd))
    variants = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("LOD")
    for k in range(len(cfg.decimate.lods)):
        variants.SetVariantSelection(f"LOD{k}")
        mesh = stage.GetPrimAtPath("/baked_chain/geo/hair")
        material, _ = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial()
        assert material.GetPath() == f"/baked_chain/mtl/plastic_LOD{k}"
        texture = UsdShade.Shader(stage.GetPrimAtPath(f"{material.GetPath()}/normal_map"))
        assert texture.GetInput("file").Get().path == f"baked-chain_LOD{k}_normal.png"


def subdivide(points, uv, faces, k):
    """Each triangle split linearly into k² (the barycentric grid): (points, uv), a vertex per
    grid point of every triangle (shared ones repeated: the check needs only points)."""
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    keep = i + j <= k
    w = np.column_stack([(k - i - j)[keep], i[keep], j[keep]]) / k
    return (np.einsum("gj,fjk->fgk", w, points[faces]).reshape(-1, 3),
            np.einsum("gj,fjk->fgk", w, uv[faces]).reshape(-1, 2))


def distance_to_surface(surface, shape, layout, points, uv, steps=4, h=1e-7):
    """(m,) distance of points (export frame) to the exact surface: from the chart's point of
    their UV (m, 2), Gauss-Newton steps along the surface to the foot of the perpendicular."""
    U, strand, _ = layout.locate(uv)
    u = rim_azimuth(U, shape)
    part, v = strand_point(shape, u, np.clip(strand, 0, 1))
    u = np.where(part == 0, np.mod(u, 1.0), u)
    for _ in range(steps):
        x = export(surface.at(part, u, v)[0])
        xu = (export(surface.at(part, u + h, v)[0]) - x) / h
        hv = np.where(v + h > 1.0, -h, h)
        xv = (export(surface.at(part, u, v + hv)[0]) - x) / hv[:, None]
        r = points - x
        a, b, c = (np.einsum("ij,ij->i", p, q) for p, q in ((xu, xu), (xu, xv), (xv, xv)))
        ru, rv = np.einsum("ij,ij->i", r, xu), np.einsum("ij,ij->i", r, xv)
        det = a * c - b * b
        ok = det > 1e-12 * a * c  # at the crown X_u vanishes: the point stays
        det = np.where(ok, det, 1.0)
        u = u + np.where(ok, (c * ru - b * rv) / det, 0.0)
        v = np.clip(v + np.where(ok, (a * rv - b * ru) / det, 0.0), 0.0, 1.0)
        u = np.where(part == 0, np.mod(u, 1.0), u)
    return np.linalg.norm(points - export(surface.at(part, u, v)[0]), axis=1)


def distance_to_mesh(points, vertices, faces, near=12):
    """(m,) distance of each point to the triangle mesh: exact point-triangle distances to the
    faces round its `near` nearest vertices (plenty on a mesh this even)."""
    from scipy.spatial import cKDTree

    from hairgen.mesh import faces_round

    start, face_of = faces_round(faces, len(vertices))
    _, nearest = cKDTree(vertices).query(points, near)
    best = np.full(len(points), np.inf)
    for k in range(near):
        v = nearest[:, k]
        most = int((start[v + 1] - start[v]).max())
        for j in range(most):
            has = start[v] + j < start[v + 1]
            f = face_of[np.minimum(start[v] + j, len(face_of) - 1)]
            d = point_triangle(points, *(vertices[faces[f, i]] for i in range(3)))
            best = np.where(has, np.minimum(best, d), best)
    return best


def point_triangle(p, a, b, c):
    """(m,) distances of points p to triangles (a, b, c), rows of (m, 3): the plane's foot
    where it falls inside, else the nearest of the three edges."""
    n = unit(np.cross(b - a, c - a))
    foot = p - np.einsum("ij,ij->i", p - a, n)[:, None] * n
    inside = np.ones(len(p), bool)
    for x, y in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(y - x, foot - x), n) >= 0

    def segment(x, y):
        t = np.clip(np.einsum("ij,ij->i", p - x, y - x) / np.einsum("ij,ij->i", y - x, y - x),
                    0, 1)
        return np.linalg.norm(p - (x + t[:, None] * (y - x)), axis=1)

    edges = np.minimum(np.minimum(segment(a, b), segment(b, c)), segment(c, a))
    return np.where(inside, np.linalg.norm(p - foot, axis=1), edges)


def bilinear(image, uv):
    """Sample (n, n, 3) texels at UV (m, 2) (V up, texel centres at (c + ½)/n), clamped."""
    n = image.shape[0]
    x = np.clip(uv[:, 0] * n - 0.5, 0, n - 1)
    y = np.clip((1.0 - uv[:, 1]) * n - 0.5, 0, n - 1)
    x0, y0 = np.minimum(np.floor(x).astype(int), n - 2), np.minimum(np.floor(y).astype(int), n - 2)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    return ((1 - fx) * (1 - fy) * image[y0, x0] + fx * (1 - fy) * image[y0, x0 + 1]
            + (1 - fx) * fy * image[y0 + 1, x0] + fx * fy * image[y0 + 1, x0 + 1])


@pytest.mark.slow
def test_the_displacement_map_recovers_the_full_resolution_surface(baked):
    # SPEC §10, as a film renderer uses it: the light mesh subdivided linearly (Simple), each
    # point moved by the map sampled bilinearly at its UV, lands on the full-resolution surface.
    # Inside the light mesh's triangles the map's error is second order in the texel; on their
    # edges, where the flat surface folds, bilinear filtering mixes texels of both sides: first
    # order (a finer map halves it)
    cfg, result = baked
    folder = result.folder
    image = read_exr_rgb((folder / "baked-hair_displacement.exr").read_bytes())
    assert image.dtype == np.float32 and image.shape == (256, 256, 3)
    _, _, attrs, uv, faces = glb_frames((folder / "baked-hair.glb").read_bytes())
    k = 6
    points, fine_uv = subdivide(attrs["POSITION"].astype(np.float64), uv, faces, k)
    moved = points + bilinear(image.astype(np.float64), fine_uv)
    surface, layout = surface_of(cfg), FlowLayout.of_report(result.manifest["uv"]["layout"],
                                                            cfg.shape)
    before = distance_to_surface(surface, cfg.shape, layout, points, fine_uv)
    after = distance_to_surface(surface, cfg.shape, layout, moved, fine_uv)
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    keep = i + j <= k
    inside = np.tile(np.minimum(np.minimum((k - i - j)[keep], i[keep]), j[keep]) > 0, len(faces))

    def rms(d):
        return float(np.sqrt(np.mean(d**2)))

    print(f"light mesh to the full surface: max {before.max() * 1e3:.3f} mm, RMS "
          f"{rms(before) * 1e3:.3f} mm; displaced by the map: max {after.max() * 1e3:.3f} mm, "
          f"RMS {rms(after) * 1e3:.3f} mm (inside the triangles: max "
          f"{after[inside].max() * 1e3:.3f} mm, RMS {rms(after[inside]) * 1e3:.3f} mm)")
    assert rms(after) < rms(before) / 2
    assert rms(after[inside]) < rms(before) / 5
    # at the texel centres the map is exact: the level's point plus the texel is the surface's
    n = cfg.bake.resolution
    rows, cols, face, weights = sampled_texels(uv, faces, n, 500, seed=4)
    level = np.einsum("ij,ijk->ik", weights, attrs["POSITION"].astype(np.float64)[faces[face]])
    exact, _ = texel_surface(cfg, result, rows, cols)
    assert np.abs(level + image[rows, cols] - exact).max() < 1e-6
    report = result.manifest["bake"]["level"]["displacement"]
    assert report["max_m"] == pytest.approx(np.abs(image).max(), rel=0.8)


@pytest.mark.slow
def test_a_render_of_the_light_mesh_with_its_map_looks_like_the_full_mesh(baked, tmp_path):
    # pyrender, the preview's view and lights: the decimated mesh with its normal map against
    # the full-resolution mesh without one; the same decimated mesh without the map is far off
    cfg, result = baked
    folder = result.folder
    _, _, attrs, uv, faces = glb_frames((folder / "baked-hair.glb").read_bytes())
    image = read_png((folder / "baked-hair_normal.png").read_bytes())
    full = to_export_frame(welded(cfg)[0])
    coarse = {"positions": attrs["POSITION"], "normals": attrs["NORMAL"], "faces": faces}
    size = int(os.environ.get("HAIRGEN_RENDER_SIZE", "256"))
    given = {"width": size, "height": size, "frame": full.vertices,
             "positions_0": full.vertices, "normals_0": full.normals, "faces_0": full.faces,
             **{f"{k}_1": a for k, a in coarse.items()},
             **{f"{k}_2": a for k, a in coarse.items()},
             "tangents_2": attrs["TANGENT"], "texcoord_2": uv,
             "normal_map_2": (image / 65535.0).astype(np.float32)}
    np.savez(tmp_path / "in.npz", **given)
    done = subprocess.run([sys.executable, "-m", "tests.helpers.render_maps",
                           str(tmp_path / "in.npz"),
                           str(tmp_path / "out.npz")], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    with np.load(tmp_path / "out.npz") as out:
        fine, plain, mapped = (out[f"image_{k}"].astype(np.float64) for k in range(3))
    if os.environ.get("HAIRGEN_KEEP_RENDERS"):
        from hairgen.preview.png import encode_png

        for label, img in (("fine", fine), ("plain", plain), ("mapped", mapped)):
            Path(os.environ["HAIRGEN_KEEP_RENDERS"], f"{label}.png").write_bytes(
                encode_png(img.astype(np.uint8)))
    seen = (np.abs(fine - fine[0, 0]).sum(axis=2) > 0) | (np.abs(plain - plain[0, 0]).sum(
        axis=2) > 0)
    off_plain = np.abs(plain - fine)[seen].mean()
    off_mapped = np.abs(mapped - fine)[seen].mean()
    print(f"mean |difference| from the full mesh: without the map {off_plain:.2f}, "
          f"with it {off_mapped:.2f} (of 255)")
    assert off_mapped < 0.4 * off_plain


def test_maps_are_wired_into_every_format_by_their_names(baked):
    cfg, result = baked
    folder = result.folder
    normal, displacement = (file_name("baked-hair", m) for m in ("normal", "displacement"))
    assert (normal, displacement) == ("baked-hair_normal.png", "baked-hair_displacement.exr")
    assert {normal, displacement} <= set(result.manifest["files"])
    assert sorted(result.manifest["bake"]["level"]["files"]) == sorted([normal, displacement])
    # MTL: norm
    assert f"norm {normal}\n" in (folder / "baked-hair.mtl").read_text()
    # GLB: normalTexture, the PNG embedded, byte for byte the file; the validator clean
    data = (folder / "baked-hair.glb").read_bytes()
    doc, binary, *_ = glb_frames(data)
    material = doc["materials"][0]
    image = doc["images"][doc["textures"][material["normalTexture"]["index"]]["source"]]
    assert image["mimeType"] == "image/png" and image["name"] == normal
    view = doc["bufferViews"][image["bufferView"]]
    embedded = bytes(binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]])
    assert embedded == (folder / normal).read_bytes()
    report = validate_bytes(data, "baked-hair.glb")["issues"]
    assert (report["numErrors"], report["numWarnings"]) == (0, 0), report["messages"]
    # USD: UsdPreviewSurface normal <- UsdUVTexture(file, st <- primvar reader); the
    # displacement map read by a texture of its own; every validator clean
    from pxr import Usd, UsdShade

    usd = folder / "baked-hair.usda"
    assert findings(usd) == {"errors": [], "warnings": []}
    stage = Usd.Stage.Open(str(usd))
    surface = UsdShade.Shader(stage.GetPrimAtPath("/baked_hair/mtl/plastic/surface"))
    (source, *_), = [surface.GetInput("normal").GetConnectedSources()[0]]
    texture = UsdShade.Shader(source.source.GetPrim())
    assert texture.GetShaderId() == "UsdUVTexture"
    assert texture.GetInput("file").Get().path == normal
    assert texture.GetInput("sourceColorSpace").Get() == "raw"
    assert tuple(texture.GetInput("scale").Get()) == (2, 2, 2, 1)
    assert tuple(texture.GetInput("bias").Get()) == (-1, -1, -1, 0)
    reader = UsdShade.Shader(texture.GetInput("st").GetConnectedSources()[0][0].source.GetPrim())
    assert (reader.GetShaderId(), reader.GetInput("varname").Get()) == (
        "UsdPrimvarReader_float2", "st")
    vector = UsdShade.Shader(stage.GetPrimAtPath("/baked_hair/mtl/plastic/displacement_map"))
    assert vector.GetInput("file").Get().path == displacement
    for shader in (texture, vector):  # the references resolve to files of the folder
        assert Path(shader.GetInput("file").Get().resolvedPath).parent == folder.resolve()


def test_maps_are_byte_identical_on_rebuild(baked, tmp_path):
    cfg, result = baked
    again = build(cfg, tmp_path)
    names = [n for n in result.files if n != "manifest.json"]
    assert any(n.endswith(".exr") for n in names) and any(n.endswith(".png") for n in names)
    for name in names:
        assert again.files[name] == result.files[name], name


@pytest.mark.slow
def test_a_chain_baked_two_levels_at_once_writes_the_bytes_of_one_at_a_time(tmp_path,
                                                                           monkeypatch):
    """A LOD chain's levels are baked on two threads (`bake.levels.bake_levels`), sharing the surface's
    texels and taking turns at the parallel kernels, the texture set beside the later levels:
    every file (maps and what references them) is the same as a rebuild's and as a bake of
    one task after the other."""
    from concurrent.futures import ThreadPoolExecutor

    from hairgen.bake import levels

    cfg = Config.model_validate({**CHAIN, "bake": {"resolution": [256, 128], "maps": [
        "normal", "displacement", "color", "occlusion", "root", "id", "depth"]}}, strict=False)
    first, again = build(cfg, tmp_path / "first"), build(cfg, tmp_path / "again")
    pools = []

    def one_thread(max_workers=None, **kw):
        pools.append(max_workers)
        return ThreadPoolExecutor(max_workers=1, **kw)

    monkeypatch.setattr(levels, "ThreadPoolExecutor", one_thread)
    serial = build(cfg, tmp_path / "serial")
    assert pools == [2]  # the serial build went through the one-thread pool
    names = [n for n in first.files if n != "manifest.json"]
    assert sum(n.endswith("_normal.png") for n in names) == len(cfg.decimate.lods)
    assert {"baked-chain_color.png", "baked-chain_occlusion.png"} <= set(names)
    for name in names:
        assert again.files[name] == first.files[name] == serial.files[name], name


@pytest.mark.slow
def test_a_level_that_fails_fails_the_bake_with_the_texture_set_waiting_on_it(tmp_path,
                                                                             monkeypatch):
    """The texture set waits for the levels' bakes: where LOD0's fails, the build reports
    that level's error (nothing written) rather than the texture set waiting for ever."""
    import threading

    from hairgen.bake import levels
    from hairgen.errors import BuildError

    cfg = Config.model_validate({**CHAIN, "bake": {"resolution": [256, 128], "maps": [
        "normal", "color", "occlusion"]}}, strict=False)
    real = levels.maps

    def lod0_fails(level, texels, *args):
        if texels.resolution == 256:
            raise BuildError("bake: LOD0 failed")
        return real(level, texels, *args)

    monkeypatch.setattr(levels, "maps", lod0_fails)
    raised = []

    def run():
        try:
            build(cfg, tmp_path)
        except BuildError as exc:
            raised.append(str(exc))

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(timeout=300)  # a bound on a hang, not a timing: the build takes seconds
    assert not thread.is_alive()
    assert raised == ["bake: LOD0 failed"]
    assert not (tmp_path / "baked-chain").exists()


def test_directx_flips_green_in_the_file_only(baked, tmp_path):
    cfg, result = baked
    flipped = build(cfg.model_copy(update={"bake": cfg.bake.model_copy(
        update={"normal_convention": "directx", "maps": ("normal",)})}), tmp_path)
    opengl = read_png(result.files["baked-hair_normal.png"]).astype(np.int64)
    directx = read_png(flipped.files["baked-hair_normal.png"]).astype(np.int64)
    assert (directx[:, :, 1] == 65535 - opengl[:, :, 1]).all()
    assert (directx[:, :, [0, 2]] == opengl[:, :, [0, 2]]).all()
    # the GLB still embeds glTF's convention; USD flips green back on reading
    doc, binary, *_ = glb_frames(flipped.files["baked-hair.glb"])
    view = doc["bufferViews"][doc["images"][0]["bufferView"]]
    assert bytes(binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]) == \
        result.files["baked-hair_normal.png"]
    from pxr import Sdf

    mtl = tmp_path / "baked-hair_mtl.usdc"
    mtl.write_bytes(flipped.files["baked-hair_mtl.usdc"])
    text = Sdf.Layer.OpenAsAnonymous(str(mtl)).ExportToString()
    assert "float4 inputs:scale = (2, -2, 2, 1)" in text
    assert "float4 inputs:bias = (-1, 1, -1, 0)" in text
    assert "baked-hair_displacement.exr" not in flipped.files


def test_a_usdz_package_holds_its_maps(baked, tmp_path):
    import zipfile

    cfg, _ = baked
    result = build(cfg.model_copy(update={"export": cfg.export.model_copy(
        update={"usd_format": "usdz"})}), tmp_path)
    path = result.folder / "baked-hair.usdz"
    with zipfile.ZipFile(path) as z:
        assert z.namelist() == ["baked-hair.usdc", "baked-hair_payload.usdc",
                                "baked-hair_geo.usdc", "baked-hair_mtl.usdc",
                                "baked-hair_normal.png", "baked-hair_displacement.exr"]
        assert z.read("baked-hair_normal.png") == result.files["baked-hair_normal.png"]
    assert findings(path)["errors"] == []


def test_without_maps_nothing_is_baked(tmp_path):
    cfg = Config.model_validate({**BAKED, "bake": {"resolution": 256}}, strict=False)
    result = build(cfg, tmp_path)
    assert "bake" not in result.manifest and "bake" not in result.manifest["stages"]
    assert not any(n.endswith((".png", ".exr")) for n in result.files)
    assert b"norm " not in result.files["baked-hair.mtl"]
    assert b"normalTexture" not in result.files["baked-hair.glb"]
    assert b"UsdUVTexture" not in result.files["baked-hair_mtl.usdc"]
    assert json.loads(json.dumps(result.manifest["config"]["bake"]))["maps"] == []
