"""SPEC §13 through the whole build, on the cards' small look (tests/helpers/cards_look: 2000
strands of 16 points, five small levels): the folder's cards files, the USD's variantSet, the
manifest's `cards` section and its file list, the Khronos glTF-Validator on every cards GLB, the
bytes again on a rebuild, the root UV where the shell's flow layout puts it, every vertex in the
hair (libigl's signed distance, as tests/cards/test_strips.py), and no cards without `cards`."""

from __future__ import annotations

import hashlib
import json

import igl
import numpy as np
import pytest
from PIL import Image

from hairgen.exporters import usd
from hairgen.mesh import EXPORT_FRAME
from hairgen.pipeline import build
from tests.helpers.cards_look import config, look
from tests.helpers.glb import decode
from tests.helpers.gltf_validator import summary, validate_glb

pytestmark = pytest.mark.slow  # whole builds with 2000 strands: seconds each

LEVELS = 5
MAPS = ("color", "depth", "root", "id", "tangent")
LEVEL_KEYS = {"cards", "vertices", "triangles", "budget", "iou", "coverage",
              "coverage_vs_lod0", "layers_mean", "layers_p95", "scalp_exposed"}


def cards_files(name: str, formats=("obj", "glb")) -> list[str]:
    """Every file the cards add to the asset `name` (but the preview and the USD layers)."""
    per_level = [f"{name}_cards_LOD{k}.{ext}" for k in range(LEVELS)
                 for ext in (("glb",) if "glb" in formats else ())
                 + (("obj", "mtl") if "obj" in formats else ())]
    return per_level + [f"{name}_cards_{kind}.png" for kind in MAPS]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(cfg, result, folder) of the small look with cards, built once."""
    out = tmp_path_factory.mktemp("cards")
    cfg = config()
    result = build(cfg, out)
    return cfg, result, out / cfg.name


def manifest(folder):
    return json.loads((folder / "manifest.json").read_text())


def png(path) -> Image.Image:
    image = Image.open(path)
    image.load()
    return image


def test_the_folder_holds_every_levels_files_and_the_atlas(built):
    cfg, result, folder = built
    names = {p.name for p in folder.iterdir()}
    assert set(cards_files(cfg.name)) <= names
    assert not any(f"_cards_LOD{LEVELS}" in n for n in names)  # no level beyond the last
    for k in range(LEVELS):
        mtl = (folder / f"{cfg.name}_cards_LOD{k}.mtl").read_text()
        assert f"map_Kd {cfg.name}_cards_color.png" in mtl
    n = cfg.cards.atlas.resolution
    color = png(folder / f"{cfg.name}_cards_color.png")
    assert (color.mode, color.size) == ("RGBA", (n, n))
    for kind, mode in (("depth", "L"), ("root", "L"), ("id", "L"), ("tangent", "RGB")):
        image = png(folder / f"{cfg.name}_cards_{kind}.png")
        assert (image.mode, image.size) == (mode, (n, n)), kind
    alpha = np.asarray(color)[:, :, 3]
    assert 0 < np.mean(alpha > 0) < 1  # coverage where strands lie, none between textures


def test_preview_cards_is_written_where_gl_is(built):
    from hairgen.errors import PreviewUnavailable
    from hairgen.preview.cardgl import CardsGL

    cfg, result, folder = built
    try:
        CardsGL().close()
    except PreviewUnavailable as exc:
        assert not (folder / "preview_cards.png").exists()
        assert manifest(folder)["cards"]["measured"] is False
        pytest.skip(f"no GL here: {exc}")
    assert manifest(folder)["cards"]["measured"] is True
    assert "moderngl" in manifest(folder)["libraries"]  # what measured them, named
    image = png(folder / "preview_cards.png")
    assert image.size == (cfg.preview.width, cfg.preview.height)
    assert len(np.unique(np.asarray(image).reshape(-1, 3), axis=0)) > 16  # drawn, not blank


def test_the_usd_has_a_cards_variant_per_level(built):
    from pxr import Usd, UsdGeom

    cfg, result, folder = built
    stage = Usd.Stage.Open(str(folder / f"{cfg.name}.{cfg.export.usd_format}"))
    root = stage.GetDefaultPrim()
    geo = stage.GetPrimAtPath(root.GetPath().AppendChild("geo"))
    variants = geo.GetVariantSets().GetVariantSet("cards")
    assert variants.GetVariantNames() == [f"LOD{k}" for k in range(LEVELS)]
    levels = manifest(folder)["cards"]["levels"]
    for k in range(LEVELS):
        variants.SetVariantSelection(f"LOD{k}")
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(geo.GetPath().AppendChild("cards")))
        assert len(mesh.GetPointsAttr().Get()) == levels[k]["vertices"], k
        assert len(mesh.GetFaceVertexCountsAttr().Get()) == levels[k]["triangles"], k


def test_the_manifest_has_every_levels_measures_and_the_atlas(built):
    cfg, result, folder = built
    section = manifest(folder)["cards"]
    levels = section["levels"]
    assert [level["level"] for level in levels] == list(range(LEVELS))
    budgets = cfg.cards.level_budgets()
    for k, level in enumerate(levels):
        assert LEVEL_KEYS <= set(level), k
        assert level["budget"] == budgets[k]
        assert level["cards"] == cfg.cards.lods[k]  # per_clump 1, no flyaways
        assert level["vertices"] <= level["budget"] and 0 < level["triangles"]
        # strips: two triangles a row step; the hair cap: about two a vertex
        cap = level.get("cap", {"vertices": 0, "triangles": 0})
        assert level["triangles"] - cap["triangles"] <= level["vertices"] - cap["vertices"]
        assert 0 < cap["vertices"] and cap["triangles"] < 2 * cap["vertices"], k
        for key in ("iou", "coverage", "scalp_exposed"):
            assert 0 <= level[key] <= (1 if key != "coverage" else 2), (k, key)
        assert 1 <= level["layers_mean"] <= level["layers_p95"]
    assert levels[0]["coverage_vs_lod0"] == 1.0
    assert [lv["cards"] for lv in levels] == sorted((lv["cards"] for lv in levels), reverse=True)
    atlas = section["atlas"]
    assert atlas["resolution"] == cfg.cards.atlas.resolution
    assert 0 < atlas["occupancy"] <= 1
    density = atlas["texel_density"]
    assert 0 < density["min"] <= density["mean"] <= density["max"] and density["spread"] >= 0
    mips = atlas["mips"]
    assert mips["plain"][0] == mips["scaled"][0] == 1.0 and mips["scale"][0] == 1.0
    assert len(mips["plain"]) == len(mips["scale"]) == len(mips["scaled"]) > 1
    assert atlas["mip_drift_scaled"] <= atlas["mip_drift"]
    lo, hi = atlas["depth_range_m"]
    assert lo < 0 < hi < cfg.strands.thickness * 5
    assert section["alpha"] == {"mode": "mask", "cutoff": cfg.cards.alpha.cutoff}
    assert sorted(atlas["files"]) == sorted(f"{cfg.name}_cards_{kind}.png" for kind in MAPS)


def test_every_cards_file_is_in_the_manifest_with_its_sha256(built):
    cfg, result, folder = built
    listed = manifest(folder)["files"]
    extra = ["preview_cards.png"] if (folder / "preview_cards.png").exists() else []
    for name in cards_files(cfg.name) + extra:
        data = (folder / name).read_bytes()
        assert listed[name] == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def test_every_cards_glb_passes_the_khronos_validator(built):
    cfg, result, folder = built
    for k in range(LEVELS):
        report = validate_glb(folder / f"{cfg.name}_cards_LOD{k}.glb")
        issues = report["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, (k, summary(report))


def test_a_rebuild_gives_the_same_cards_bytes(built, tmp_path):
    cfg, result, folder = built
    again = build(cfg, tmp_path).files
    layers = usd.layer_names(cfg.name, cfg.export.usd_format)
    previews = ["preview_cards.png"] if (folder / "preview_cards.png").exists() else []
    for name in cards_files(cfg.name) + layers + previews:
        assert again[name] == (folder / name).read_bytes(), name


def test_the_root_uv_is_the_flow_layouts_place_of_the_cards_root(built):
    """TEXCOORD_1 (V flipped, glTF's) is in [0, 1]² and, on the flow chart, each card's root
    strand's st placed as the shell's layout places its chart (`strands.placed_st`)."""
    from hairgen.cards import make_cards
    from hairgen.strands import placed_st

    cfg, result, folder = built
    assert cfg.uv.method == "flow"
    uv_report = manifest(folder)["uv"]
    _, grown, mesh = look()
    cards = make_cards(cfg, grown, mesh, cfg.shape, cfg.seed)
    for k in range(LEVELS):
        _, arrays = decode((folder / f"{cfg.name}_cards_LOD{k}.glb").read_bytes())
        root = arrays["TEXCOORD_1"].astype(np.float64) * [1, -1] + [0, 1]
        assert np.all((root >= 0) & (root <= 1)), k
        level = cards.levels[k]
        # the card's root st is one of its own strands' (the clump's representative)
        for c in range(level.cards):
            own = grown.strands.root_st[level.members[level.member_start[c]:
                                                      level.member_start[c + 1]]]
            assert np.any(np.all(own == level.root_st[c], axis=1)), (k, c)
        expected = placed_st(cards.meshes[k].root_st, uv_report, cfg.shape)
        assert not np.array_equal(expected, cards.meshes[k].root_st)  # the layout moved them
        np.testing.assert_allclose(root, expected, atol=1e-6, err_msg=f"LOD{k}")


def test_every_card_vertex_is_in_the_hair(built):
    cfg, result, folder = built
    _, _, mesh = look()
    to_design = np.linalg.inv(EXPORT_FRAME)
    for k in range(LEVELS):
        _, arrays = decode((folder / f"{cfg.name}_cards_LOD{k}.glb").read_bytes())
        v = arrays["POSITION"].astype(np.float64) @ to_design[:3, :3].T
        signed = igl.signed_distance(np.ascontiguousarray(v), mesh.vertices, mesh.faces,
                                     igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)[0]
        assert np.max(signed) <= 0.01 * cfg.strands.thickness, (k, float(np.max(signed)))


def test_every_cards_glb_carries_its_hair_cap(built):
    """Each level's GLB holds the manifest's vertices, the cap's among them: that many with
    TEXCOORD_0 (V flipped, glTF's) inside the atlas's opaque cap square."""
    cfg, result, folder = built
    section = manifest(folder)["cards"]
    u0, v0, u1, v1 = section["atlas"]["cap_rect"]
    for k, level in enumerate(section["levels"]):
        _, arrays = decode((folder / f"{cfg.name}_cards_LOD{k}.glb").read_bytes())
        assert len(arrays["POSITION"]) == level["vertices"], k
        uv = arrays["TEXCOORD_0"].astype(np.float64) * [1, -1] + [0, 1]
        inside = (uv[:, 0] > u0) & (uv[:, 0] < u1) & (uv[:, 1] > v0) & (uv[:, 1] < v1)
        assert int(inside.sum()) == level["cap"]["vertices"] > 0, k


def test_without_cards_no_cards_files_and_no_section(tmp_path):
    cfg = config("cards=null")
    result = build(cfg, tmp_path)
    folder = tmp_path / cfg.name
    names = {p.name for p in folder.iterdir()}
    assert not any("_cards" in n for n in names) and "preview_cards.png" not in names
    assert "cards" not in manifest(folder)
    assert not any("_cards" in n for n in manifest(folder)["files"])
    from pxr import Usd

    stage = Usd.Stage.Open(str(folder / f"{cfg.name}.{cfg.export.usd_format}"))
    root = stage.GetDefaultPrim()
    assert "cards" not in root.GetVariantSets().GetNames()
    assert not stage.GetPrimAtPath(root.GetPath().AppendPath("geo/cards")).IsValid()
    assert stage.GetPrimAtPath(root.GetPath().AppendPath("geo/strands")).IsValid()
    assert not result.manifest.get("cards")


def test_lod0_s_silhouette_matches_the_shell_s(built):
    """SPEC §13 (issue 28's bar): the alpha-tested cards' silhouette against the shell's over
    the 13 views, IoU >= 0.9 at LOD0."""
    cfg, result, folder = built
    section = manifest(folder)["cards"]
    if not section["measured"]:
        pytest.skip(f"no GL here: {section['unmeasured']}")
    assert section["levels"][0]["iou"] >= 0.9


def test_no_pop_across_levels(built):
    """SPEC §13 (issue 28's bar): each level's coverage within ±10 % of LOD0's."""
    cfg, result, folder = built
    section = manifest(folder)["cards"]
    if not section["measured"]:
        pytest.skip(f"no GL here: {section['unmeasured']}")
    levels = section["levels"]
    assert all(abs(level["coverage_vs_lod0"] - 1) <= 0.1 for level in levels)


def test_no_scalp_showing(built):
    """SPEC §13 (issue 28's bar): the scalp exposed on at most 2 % of the shell's silhouette at
    LOD0 (the hair cap covers the crown and the gaps between the cards)."""
    cfg, result, folder = built
    section = manifest(folder)["cards"]
    if not section["measured"]:
        pytest.skip(f"no GL here: {section['unmeasured']}")
    assert section["levels"][0]["scalp_exposed"] <= 0.02
