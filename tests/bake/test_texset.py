"""The texture set for engines (SPEC §10, hairgen/bake/texset): colour, occlusion, root, id and
depth of a real build, decoded from their PNGs and held to their formulas at texels located on
the surface by the test's own inverse of the flow chart (SPEC §5: U across the strands, V root
to tip) and evaluated from SPEC §1-§2's equations here, not through the baker's code."""

from __future__ import annotations

import io
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hairgen import noise
from hairgen.config import Config
from hairgen.pipeline import build, stage_rng

TAU = 2.0 * np.pi
N = 256
TEXSET = {"name": "texset-hair", "seed": 5,
          "sampling": {"segments": 256, "cap_rings": 64, "back_rings": 128},
          "decimate": {"lods": [3000, 800]},
          "uv": {"resolution": N, "padding": 4},
          "material": {"root_color": [0.05, 0.03, 0.02], "tip_color": [0.45, 0.3, 0.15],
                       "variation": {"hue": 0.05, "value": 0.25}},
          "bake": {"resolution": N, "maps": ["normal", "color", "occlusion", "root", "id",
                                             "depth"]},
          "export": {"formats": ["glb"]}, "preview": {"enabled": False}}
MAPS = ("color", "occlusion", "root", "id", "depth")


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """(config, result) of a small LOD chain with the whole texture set, default.yaml's look."""
    cfg = Config.model_validate(TEXSET, strict=False)
    return cfg, build(cfg, tmp_path_factory.mktemp("texset"))


def image_of(result, name: str) -> np.ndarray:
    """The map's texels (n, n) or (n, n, 3) uint8, read by Pillow."""
    return np.asarray(Image.open(io.BytesIO(result.files[f"texset-hair_{name}.png"])))


def chart_of(cfg, result):
    """Every texel's place on the paper's shape by the layout's affine map (SPEC §5), and the
    chart as the test sees it: (U (n,) per column, s (n,) per row, tip (n,) per column: where
    the column's strand ends in s, u (n,) the azimuth U mod 1)."""
    layout = result.manifest["uv"]["layout"]
    centre = (np.arange(N) + 0.5) / N
    U = (centre - layout["u_min"]) / (layout["u_max"] - layout["u_min"])
    s = (layout["root_v"] - (1.0 - centre)) / (layout["root_v"] - layout["tip_v"])
    cap, h = 0.5 * np.pi * cfg.shape.radius, cfg.shape.height
    u = np.mod(U, 1.0)
    tip = np.where(u <= 0.5, 1.0, cap / (cap + h))
    return U, s, tip, u


def inside_chart(cfg, result, margin: float = 0.02):
    """(rows, cols) of the texels of the levels' chart (`chart_texels`) well inside the
    surface's (margin of U and s from its edges)."""
    U, s, tip, u = chart_of(cfg, result)
    S, C = np.meshgrid(s, np.arange(N), indexing="ij")
    keep = ((U[C] > margin) & (U[C] < 1 - margin) & (S > margin)
            & (S < tip[C] - margin) & (np.abs(u[C] - 0.5) > margin))
    return np.nonzero(keep & chart_texels(result))


def surface_point(cfg, s, u):
    """(part, v) of strand coordinate s at azimuth u on the paper's shape (arc length linear in
    v on each part, SPEC §1)."""
    cap, h = 0.5 * np.pi * cfg.shape.radius, cfg.shape.height
    arc = s * (cap + h)
    on_cap = arc <= cap
    return np.where(on_cap, 0, 1), np.where(on_cap, arc / cap, (arc - cap) / h)


def lock_sum(locks, u):
    return sum(t.amp * np.sin(TAU * t.freq * u) for t in locks)


def grooves_of(terms, samples=1 << 18):
    """The minima in u of Σ d·sin(2πuc) on a dense grid: the test's own (SPEC §2)."""
    u = np.arange(samples) / samples
    f = lock_sum(terms, u)
    low = (f < np.roll(f, 1)) & (f <= np.roll(f, -1))
    return u[low]


def band_of(grooves, u):
    return (np.searchsorted(grooves, u, side="right") - 1) % len(grooves)


def draws(seed, count, what):
    """The documented per-band draws (hairgen/bake/texset/strand.py)."""
    key = zlib.crc32(f"texset {what}".encode())
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,))).random(count)


def srgb(c):
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def test_the_set_is_one_8_bit_png_per_map_for_every_level(baked):
    cfg, result = baked
    names = {f for f in result.files if f.endswith(tuple(f"_{m}.png" for m in MAPS))}
    assert names == {f"texset-hair_{m}.png" for m in MAPS}  # no _LOD<n>: one set serves all
    report = result.manifest["bake"]["texture_set"]
    assert sorted(report["files"]) == sorted(names)
    for m in MAPS:
        im = Image.open(io.BytesIO(result.files[f"texset-hair_{m}.png"]))
        assert im.size == (N, N) and im.mode == ("RGB" if m == "color" else "L")
        assert report[m]["color_space"] == ("srgb" if m == "color" else "linear")
    assert result.files["texset-hair_color.png"][37:41] == b"sRGB"  # right after IHDR
    assert b"sRGB" not in result.files["texset-hair_root.png"][:64]


def test_root_runs_from_0_at_the_root_to_1_at_the_tip_of_every_strand(baked):
    cfg, result = baked
    root = image_of(result, "root").astype(float) / 255.0
    U, s, tip, u = chart_of(cfg, result)
    rows, cols = inside_chart(cfg, result)
    # SPEC §10: the strand's arc length from its root over its own length (the fringe's strands
    # end at the rim); the undisplaced strand's, by §5's chart
    expected = np.minimum(s[rows] / tip[cols], 1.0)
    assert np.abs(root[rows, cols] - expected).max() <= 1.0 / 255
    for c in np.unique(cols)[::7]:  # monotone down every strand, 0 near its root, 1 at its tip
        column = root[rows[cols == c], c]
        assert np.all(np.diff(column) >= 0) and column[0] < 0.1 and column[-1] > 0.9


def test_id_is_constant_along_a_strand_and_differs_across(baked):
    cfg, result = baked
    ids = image_of(result, "id").astype(int)
    U, s, tip, u = chart_of(cfg, result)
    grooves = grooves_of(cfg.displacement.locks)
    assert result.manifest["bake"]["texture_set"]["id"]["strands"] == len(grooves)
    rows, cols = inside_chart(cfg, result)
    # away from a groove by more than a texel: the test's grooves and the baker's agree there
    gap = np.min(np.abs(((u[cols][:, None] - grooves[None, :]) + 0.5) % 1.0 - 0.5), axis=1)
    clear = gap > 1.5 * (U[1] - U[0])
    band = band_of(grooves, u[cols])
    expected = np.floor(255 * draws(cfg.seed, len(grooves), "id") + 0.5).astype(int)[band]
    assert np.array_equal(ids[rows, cols][clear], expected[clear])
    per_band = {}
    for b, value in zip(band[clear], ids[rows, cols][clear]):
        per_band.setdefault(b, set()).add(value)
    assert all(len(v) == 1 for v in per_band.values())  # constant along each strand
    values = [per_band[b].pop() for b in sorted(per_band)]
    assert np.mean(np.diff(values) != 0) > 0.9 and len(set(values)) > 0.6 * len(values)


def test_the_colour_is_the_formula_and_varies_across_strands_by_the_spread(baked):
    cfg, result = baked
    image = image_of(result, "color").astype(int)
    U, s, tip, u = chart_of(cfg, result)
    rows, cols = inside_chart(cfg, result)
    strands = grooves_of(cfg.displacement.locks)
    broadest = min(cfg.displacement.locks, key=lambda t: abs(t.freq))
    locks = grooves_of([broadest])
    clear = np.min(np.abs(((u[cols][:, None] - np.concatenate([strands, locks])[None, :])
                           + 0.5) % 1.0 - 0.5), axis=1) > 1.5 * (U[1] - U[0])
    rows, cols = rows[clear], cols[clear]
    lock, band = band_of(locks, u[cols]), band_of(strands, u[cols])
    signed = {w: 2 * draws(cfg.seed, len(g), w) - 1 for w, g in (
        ("lock hue", locks), ("lock value", locks), ("strand hue", strands),
        ("strand value", strands))}
    var = cfg.material.variation
    t = np.minimum(s[rows] / tip[cols], 1.0)
    root, tips = np.array(cfg.material.root_color), np.array(cfg.material.tip_color)
    base = root + t[:, None] * (tips - root)
    angle = TAU * var.hue * 0.5 * (signed["lock hue"][lock] + signed["strand hue"][band])
    k = np.ones(3) / np.sqrt(3)  # Rodrigues about the grey axis
    turned = (base * np.cos(angle)[:, None] + np.cross(k, base) * np.sin(angle)[:, None]
              + np.outer(1 - np.cos(angle), k) * (base @ k)[:, None])
    offsets = draws(cfg.seed, 3, "streak") * 256.0
    radius = 256.0 / TAU
    points = np.column_stack([radius * np.cos(TAU * u[cols]) + offsets[0],
                              radius * np.sin(TAU * u[cols]) + offsets[1],
                              s[rows] / 0.08 + offsets[2]])
    xi = 2.0 * noise.noise_reference(points) - 1.0
    m = 1.0 + var.value * (0.4 * signed["lock value"][lock] + 0.3 * signed["strand value"][band]
                           + 0.3 * xi)
    expected = np.floor(255 * srgb(m[:, None] * turned) + 0.5)
    assert np.abs(image[rows, cols] - expected).max() <= 1
    # the spread: the value's factor m over the strands of a row on the back spans most of
    # 1 ± value, and no strand's leaves it
    assert m.min() >= 1 - var.value - 1e-12 and m.max() <= 1 + var.value + 1e-12
    back = rows == rows[np.argmax(s[rows] > 0.6)]
    linear = (image[rows[back], cols[back]] / 255.0) ** 2.2
    brightness = linear.sum(axis=1)
    assert brightness.max() / brightness.min() > 1 + var.value  # about (1 + v)/(1 − v)


def test_depth_is_the_displacement_along_the_normal_with_its_range_in_metres(baked):
    cfg, result = baked
    entry = result.manifest["bake"]["texture_set"]["depth"]
    lo, hi = entry["range_m"]
    depth = lo + (hi - lo) * image_of(result, "depth").astype(float) / 255.0
    U, s, tip, u = chart_of(cfg, result)
    rows, cols = inside_chart(cfg, result)
    part, v = surface_point(cfg, s[rows], u[cols])
    blend = cfg.seam.blend  # outside the weld's bands the point is P + D (SPEC §3)
    keep = np.where(part == 0, (v > blend + 0.02) & (v < 1 - blend - 0.02), v > blend + 0.02)
    rows, cols, part, v, uu = rows[keep], cols[keep], part[keep], v[keep], u[cols][keep]
    d, r = cfg.displacement, cfg.shape.radius
    # the undisplaced point P (SPEC §1, the paper's shape) and N·D = α(waves + locks + noise)
    p = np.where((part == 0)[:, None],
                 r * np.column_stack([np.sin(np.pi * v / 2) * np.cos(TAU * uu),
                                      np.sin(np.pi * v / 2) * np.sin(TAU * uu),
                                      np.cos(np.pi * v / 2)]),
                 np.column_stack([r * np.cos(TAU * uu), r * np.sin(TAU * uu),
                                  -cfg.shape.height * v]))
    offsets = noise.octave_offsets(stage_rng(cfg.seed, "displace"), d.noise.octaves)
    octaves = sum((2 * noise.noise_reference(d.noise.freq * 2**o * p / r + offsets[o]) - 1) / 2**o
                  for o in range(d.noise.octaves))
    expected = d.alpha * (sum(t.amp * np.sin(TAU * t.freq * v) for t in d.waves)
                          + lock_sum(d.locks, uu) + d.noise.amp * octaves)
    assert np.abs(depth[rows, cols] - expected).max() <= (hi - lo) / 255
    assert lo < expected.min() < 0 < expected.max() < hi


def test_occlusion_is_darker_in_the_grooves_and_troughs(baked):
    cfg, result = baked
    ao = image_of(result, "occlusion").astype(float) / 255.0
    lo, hi = result.manifest["bake"]["texture_set"]["depth"]["range_m"]
    depth = lo + (hi - lo) * image_of(result, "depth").astype(float) / 255.0
    rows, cols = inside_chart(cfg, result, margin=0.06)
    # deeper texels (grooves, troughs) see less of the sky
    assert np.corrcoef(ao[rows, cols], depth[rows, cols])[0, 1] > 0.4
    U, s, tip, u = chart_of(cfg, result)
    locks = lock_sum(cfg.displacement.locks, u[cols])
    low, high = locks < np.quantile(locks, 0.2), locks > np.quantile(locks, 0.8)
    assert ao[rows, cols][low].mean() < ao[rows, cols][high].mean() - 0.005
    assert ao[rows, cols].min() < 0.95 and ao[rows, cols].max() == 1.0


def test_the_occlusion_kernel_is_its_numpy_reference_and_converges(baked):
    """The compiled horizons equal the numpy twin's; against 4x the directions and every texel
    along each ray the map differs by under 2 of 255 on the mean (the module docstring)."""
    from hairgen.bake import Surface, Texels
    from hairgen.bake.texset import occlusion as occ
    from hairgen.uv.layout import FlowLayout

    cfg, result = baked
    layout = FlowLayout.of_report(result.manifest["uv"]["layout"], cfg.shape)
    surface = Surface(cfg.shape, cfg.displacement, cfg.seam, cfg.sampling,
                      stage_rng(cfg.seed, "displace"))
    texels = Texels(surface, layout, cfg.shape, N)
    rows, cols = inside_chart(cfg, result, margin=0.0)
    index = (rows * N + cols).astype(np.int32)
    points, normals = texels.at(index)
    inside = np.zeros((N, N), bool)
    inside[rows, cols] = True
    radius = occ.RADIUS * cfg.shape.radius / texels.texel_m
    ao = np.empty(N * N)
    occ.horizons(points, normals, inside, index, radius, texels.texel_m, ao)
    reference = occ.horizons_reference(points, normals, inside, index, radius, texels.texel_m)
    assert np.abs(ao[index] - reference).max() < 1e-12
    angles = np.arange(32) * TAU / 32
    many = np.column_stack([np.sin(angles), np.cos(angles)])
    dense = []
    for direction in many:  # a ray at any angle: its texels by rounding, every one up to ρ
        steps = np.arange(1, int(radius) + 1)
        d = np.rint(np.outer(steps, direction)).astype(np.int64)
        _, first = np.unique(d, axis=0, return_index=True)
        dense.append(d[np.sort(first)])
    best = np.zeros(len(index))
    r, c = index // N, index % N
    for ray in dense:
        going = np.ones(len(index), bool)
        top = np.zeros(len(index))
        for dr, dc in ray:
            rr, cc = r + dr, c + dc
            going &= (rr >= 0) & (rr < N) & (cc >= 0) & (cc < N)
            q = np.where(going, rr * N + cc, 0)
            going &= inside.reshape(-1)[q]
            v = points[np.where(going, q, index)] - points[index]
            rise = np.einsum("ij,ij->i", v, normals[index])
            length2 = np.where(going, np.einsum("ij,ij->i", v, v), 1.0)
            sin2 = np.where(going & (rise > 0), rise**2 / length2, 0.0)
            top = np.maximum(top, sin2)
        best += top
    refined = 1.0 - best / len(dense)
    assert np.abs(ao[index] - refined).mean() < 2 / 255
    assert np.abs(ao[index] - refined).max() < 16 / 255


def chart_texels(result) -> np.ndarray:
    """(n, n) bool: the texels whose centres lie in a triangle of either level (their GLBs' UVs,
    rasterised as the baker does), the texels the fill never writes."""
    from hairgen.bake.raster import rasterise
    from tests.helpers.glb import accessor, read_glb

    inside = np.zeros(N * N, bool)
    for level in (0, 1):
        doc, binary = read_glb(result.files[f"texset-hair_LOD{level}.glb"])
        prim = doc["meshes"][0]["primitives"][0]
        uv = accessor(doc, binary, prim["attributes"]["TEXCOORD_0"]).astype(np.float64)
        uv[:, 1] = 1.0 - uv[:, 1]  # glTF's V down to hairgen's V up
        faces = accessor(doc, binary, prim["indices"]).reshape(-1, 3).astype(np.int64)
        inside[rasterise(uv, faces, N)[0]] = True
    return inside.reshape(N, N)


def test_every_map_is_dilated_so_that_its_mipmaps_mix_only_chart_texels(baked):
    """SPEC §10: dilated past the chart's edge so mipmaps do not bleed. Every texel outside the
    chart holds the value of the nearest chart texel, so each block of a box-filtered mip
    level that holds a chart texel averages values of chart texels near it: within their range
    (blocks of 2^L texels, L = 1..5); and no texel keeps a background."""
    cfg, result = baked
    inside = chart_texels(result)
    assert inside.sum() == result.manifest["bake"]["texture_set"]["texels"]
    for name in MAPS:
        image = image_of(result, name).astype(float).reshape(N, N, -1)
        for level in range(1, 6):
            b = 2**level
            mip = image.reshape(N // b, b, N // b, b, -1).mean(axis=(1, 3))
            holds = inside.reshape(N // b, b, N // b, b).any(axis=(1, 3))
            for i, j in zip(*np.nonzero(holds)):
                window = (slice(max(0, (i - 1) * b), (i + 2) * b),
                          slice(max(0, (j - 1) * b), (j + 2) * b))
                values = image[window][inside[window]]
                assert np.all(mip[i, j] >= values.min(axis=0) - 1e-9), (name, level, i, j)
                assert np.all(mip[i, j] <= values.max(axis=0) + 1e-9), (name, level, i, j)
        # outside, each texel is some chart texel's value: the nearest's (chessboard)
        rows, cols = np.nonzero(inside)
        rng = np.random.default_rng(1)
        outside = np.argwhere(~inside)[rng.choice(int((~inside).sum()), 40, replace=False)]
        for r, c in outside:
            distance = np.maximum(np.abs(rows - r), np.abs(cols - c))
            nearest = distance == distance.min()
            assert any(np.array_equal(image[r, c], image[i, j])
                       for i, j in zip(rows[nearest], cols[nearest])), (name, r, c)


def test_the_texture_set_is_byte_identical_on_rebuild(baked, tmp_path):
    cfg, result = baked
    again = build(cfg, tmp_path)
    for m in MAPS:
        name = f"texset-hair_{m}.png"
        assert again.files[name] == result.files[name], name


def test_the_occlusion_lattice_blends_to_what_every_texel_finds():
    """Where texels lie closer than LATTICE_M, the horizons are found on a lattice of every q-th
    texel and blended: on a rippled plane (a groove every 40 texels, q = 3) the blend is the
    texels' own to a byte or two, and a texel with no lattice node round it gets its own."""
    from hairgen.bake.texset import occlusion as occ

    n, texel_m = 160, occ.LATTICE_M / 3
    r, c = np.mgrid[0:n, 0:n]
    depth = 0.001 * np.sin(TAU * c / 40.0)
    points = np.stack([c * texel_m, r * texel_m, depth], axis=-1).reshape(-1, 3)
    slope = 0.001 * TAU / (40.0 * texel_m) * np.cos(TAU * c / 40.0)
    normals = np.stack([-slope, np.zeros_like(slope), np.ones_like(slope)], axis=-1)
    normals = (normals / np.linalg.norm(normals, axis=-1, keepdims=True)).reshape(-1, 3)
    inside = np.zeros((n, n), bool)
    inside[5:150, 4:157] = True
    inside[60:64, 70] = False  # a hole: texels round it have no lattice node on one side
    index = np.flatnonzero(inside).astype(np.int32)
    assert occ.spacing(texel_m) == 3
    out = np.zeros(n * n, np.uint8)
    occ.occlusion_texels(points, normals, inside, index, 0.01, texel_m, out)
    own = occ.horizons_reference(points, normals, inside, index, 0.01 / texel_m, texel_m)
    difference = np.abs(out[index].astype(float) - np.floor(255 * own + 0.5))
    assert difference.mean() < 1.0 and difference.max() <= 12
    grooves = np.abs(np.sin(TAU * (index % n) / 40.0) + 1) < 0.05
    ridges = np.abs(np.sin(TAU * (index % n) / 40.0) - 1) < 0.05
    assert out[index][grooves].mean() < out[index][ridges].mean() - 10


def test_the_set_from_the_lattices_points_is_the_one_from_every_texels():
    """`Texels(lattice=True)` keeps the points at the occlusion's lattice only (and, once
    released, the normals too), and has those on the rays of a texel with no lattice node round
    it computed when they are read: the maps are the ones from every texel's points and
    normals, to the byte, on a chart with such texels (a line one texel wide off its edge,
    between the lattice's rows)."""
    from hairgen.bake import Strands, Surface, Texels
    from hairgen.bake.texset import occlusion as occ, texset_maps
    from hairgen.uv.layout import FlowLayout

    cfg = Config.model_validate(TEXSET, strict=False)
    layout = FlowLayout("l-shape", 8.0, -1.5, -1.0, 0.6, 0.45)  # texels of about 0.5 mm
    inside = np.zeros((N, N), bool)
    inside[20:201, 20:201] = True
    inside[211, 100:121] = True
    index = np.flatnonzero(inside).astype(np.int32)
    strands = Strands(cfg.material, cfg.displacement.locks, cfg.seed)
    maps = []
    for lattice in (False, True):
        surface = Surface(cfg.shape, cfg.displacement, cfg.seam, cfg.sampling,
                          stage_rng(cfg.seed, "displace"))
        texels = Texels(surface, layout, cfg.shape, N, points=not lattice, texset=strands,
                        lattice=lattice)
        if lattice:  # a level's texels first; the rest once no level reads the normals
            texels.at(index[::2])
            texels.release()
        maps.append(texset_maps(MAPS, texels, index, inside,
                                lambda image, srgb: image.tobytes()))
    q = occ.spacing(texels.texel_m)
    assert q == 2 and texels.lattice(index)[0] == q
    nodes = inside[::q, ::q]
    alone = [(r, c) for r, c in zip(*np.nonzero(inside))
             if not nodes[r // q:r // q + 2, c // q:c // q + 2].any()]
    assert len(alone) >= 20
    assert maps[0] == maps[1]


def test_with_a_resolution_per_level_the_set_is_baked_at_lod0s(baked, tmp_path):
    """`bake.resolution` a list: the texture set, one for every level, is baked at LOD0's
    resolution on the texels inside any level's triangles rasterised at it (LOD1's own map is
    coarser), so it is the same set as where every level has LOD0's resolution."""
    cfg, result = baked
    per_level = Config.model_validate({**TEXSET, "bake": {**TEXSET["bake"],
                                                          "resolution": [N, N // 2]}},
                                      strict=False)
    again = build(per_level, tmp_path)
    lod1 = Image.open(io.BytesIO(again.files["texset-hair_LOD1_normal.png"]))
    assert lod1.size == (N // 2, N // 2)
    report = again.manifest["bake"]["texture_set"]
    assert report["resolution"] == N
    assert report["texels"] == result.manifest["bake"]["texture_set"]["texels"]
    for m in MAPS:
        name = f"texset-hair_{m}.png"
        assert again.files[name] == result.files[name], name


@pytest.fixture(scope="module")
def wired(tmp_path_factory):
    """(config, result) of the texture set's build written in every shell format."""
    cfg = Config.model_validate({**TEXSET, "export": {"formats": ["obj", "glb", "usd"]}},
                                strict=False)
    return cfg, build(cfg, tmp_path_factory.mktemp("wired"))


def test_the_set_is_wired_into_every_format(wired):
    """SPEC §10: colour -> glTF baseColorTexture (sRGB), MTL map_Kd, UsdPreviewSurface
    diffuseColor; occlusion -> glTF occlusionTexture, UsdPreviewSurface occlusion (raw); the
    normal map beside them; each level references the one set; validators clean."""
    from pxr import Usd, UsdShade

    from tests.helpers.glb import read_glb
    from tests.helpers.gltf_validator import validate_bytes
    from tests.helpers.usd_validator import findings

    cfg, result = wired
    color, occlusion = "texset-hair_color.png", "texset-hair_occlusion.png"
    for k in range(len(cfg.decimate.lods)):
        name = f"texset-hair_LOD{k}"
        data = result.files[f"{name}.glb"]
        doc, binary = read_glb(data)
        material = doc["materials"][0]

        def embedded(ref):
            image = doc["images"][doc["textures"][ref["index"]]["source"]]
            view = doc["bufferViews"][image["bufferView"]]
            return image["name"], bytes(binary[view["byteOffset"]:
                                               view["byteOffset"] + view["byteLength"]])

        pbr = material["pbrMetallicRoughness"]
        assert embedded(pbr["baseColorTexture"]) == (color, result.files[color])
        assert pbr["baseColorFactor"] == [1.0, 1.0, 1.0, 1.0]  # the map holds Cs
        assert embedded(material["occlusionTexture"]) == (occlusion, result.files[occlusion])
        assert embedded(material["normalTexture"])[0] == f"{name}_normal.png"
        report = validate_bytes(data, f"{name}.glb")["issues"]
        assert (report["numErrors"], report["numWarnings"]) == (0, 0), report["messages"]
        mtl = result.files[f"{name}.mtl"].decode()
        assert f"map_Kd {color}\n" in mtl and f"norm {name}_normal.png\n" in mtl
        assert "Kd 0.500000 0.500000 0.500000\n" in mtl  # Kd on white: the map is Cs
    usd = result.folder / "texset-hair.usda"
    for k in range(len(cfg.decimate.lods)):
        assert findings(usd, select={"LOD": f"LOD{k}"}) == {"errors": [], "warnings": []}
    stage = Usd.Stage.Open(str(usd))
    materials = [p for p in stage.Traverse() if p.IsA(UsdShade.Material)]
    assert len(materials) == len(cfg.decimate.lods)
    for prim in materials:
        surface = UsdShade.Material(prim).ComputeSurfaceSource()[0]
        for slot, file, space, output in (("diffuseColor", color, "sRGB", "rgb"),
                                          ("occlusion", occlusion, "raw", "r"),
                                          ("normal", None, "raw", "rgb")):
            source = surface.GetInput(slot).GetConnectedSources()[0][0]
            texture = UsdShade.Shader(source.source.GetPrim())
            assert texture.GetShaderId() == "UsdUVTexture"
            assert source.sourceName == output
            assert texture.GetInput("sourceColorSpace").Get() == space
            if file is not None:
                asset = texture.GetInput("file").Get()
                assert asset.path == file
                assert Path(asset.resolvedPath).read_bytes() == result.files[file]
