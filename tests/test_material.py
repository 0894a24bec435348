"""SPEC §7: RenderMan's plastic with its defaults Ka = 1, Kd = 0.5, Ks = 0.5, roughness = 0.1, in
the resolved default config and in each format's material, read back from the files."""

from __future__ import annotations

import math

import pytest

from hairgen.config import Config, load_config, resolved_dict
from hairgen.exporters import encode
from hairgen.material import Texture, cards_material, plastic, with_maps
from hairgen.mesh import to_export_frame
from tests.helpers.meshes import small_config, welded
from tests.helpers.glb import read_glb
from tests.helpers import ROOT

KA, KD, KS, ROUGHNESS = 1.0, 0.5, 0.5, 0.1
# The metallic-roughness equivalent of roughness 0.1 (hairgen/material.py's match of the Phong
# exponent Ns = 1/roughness = 10: alpha² = 2/(Ns + 2), perceptual roughness sqrt(alpha)).
PBR_ROUGHNESS = (2 / 12) ** 0.25  # 0.63894...
# Ks = 0.5 is F0 = 0.08 Ks = 0.04: the dielectric of ior 1.5, glTF's own default.
IOR = 1.5


@pytest.mark.parametrize("source", ["built-in", "configs/default.yaml"])
def test_the_default_config_resolves_to_the_plastic_defaults(source):
    cfg = Config() if source == "built-in" else load_config(ROOT / source)
    material = resolved_dict(cfg)["material"]
    assert (material["ambient"], material["diffuse"], material["specular"],
            material["roughness"]) == (KA, KD, KS, ROUGHNESS)


@pytest.fixture(scope="module")
def files():
    """Every format of a small asset with the default material, by file name."""
    cfg = small_config(export={"formats": ["obj", "glb", "usd"], "usd_format": "usda"})
    assert cfg.material == Config().material
    mesh = to_export_frame(welded(cfg)[0])
    out = {}
    for fmt in cfg.export.formats:
        out.update(encode(fmt, mesh, plastic(cfg.material), "hair", cfg.export))
    return Config().material.color, out


def test_mtl_carries_the_plastic_defaults(files):
    color, out = files
    lines = dict(line.split(" ", 1) for line in out["hair.mtl"].decode().splitlines()
                 if line and not line.startswith("#"))

    def rgb(key):
        return [float(x) for x in lines[key].split()]
    assert rgb("Ka") == pytest.approx([KA * c for c in color], abs=5e-7)
    assert rgb("Kd") == pytest.approx([KD * c for c in color], abs=5e-7)
    assert rgb("Ks") == pytest.approx([KS] * 3, abs=5e-7)
    assert float(lines["Ns"]) == pytest.approx(1 / ROUGHNESS, abs=5e-7)


def test_glb_material_is_the_default_plastic_as_metallic_roughness(files):
    color, out = files
    doc, _ = read_glb(out["hair.glb"])
    (material,) = doc["materials"]
    pbr = material["pbrMetallicRoughness"]
    assert pbr["baseColorFactor"] == pytest.approx([*color, 1.0], abs=1e-12)
    assert pbr["metallicFactor"] == 0.0
    assert pbr["roughnessFactor"] == pytest.approx(PBR_ROUGHNESS, abs=1e-12)
    assert "extensions" not in material  # ior 1.5 is glTF's default: no KHR_materials_ior
    assert math.isclose(((IOR - 1) / (IOR + 1)) ** 2, 0.08 * KS)


def test_usd_material_is_the_default_plastic_as_a_preview_surface(files, tmp_path):
    from pxr import Usd, UsdGeom, UsdShade

    color, out = files
    for name, data in out.items():
        (tmp_path / name).write_bytes(data)
    stage = Usd.Stage.Open(str(tmp_path / "hair.usda"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/hair/geo/hair"))
    material, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
    shader = material.ComputeSurfaceSource()[0]
    assert shader.GetIdAttr().Get() == "UsdPreviewSurface"
    inputs = {i.GetBaseName(): i.Get() for i in shader.GetInputs()}
    assert tuple(inputs["diffuseColor"]) == pytest.approx(color, abs=1e-7)
    assert inputs["metallic"] == 0
    assert inputs["roughness"] == pytest.approx(PBR_ROUGHNESS, abs=1e-7)
    assert inputs["ior"] == pytest.approx(IOR, abs=1e-6)
    assert inputs["useSpecularWorkflow"] == 0


def test_the_cards_material_reads_the_atlas_alpha_and_the_shell_none():
    shell = plastic(Config().material)
    assert shell.alpha_mode == "opaque"  # the shell's files stay as they were
    atlas = Texture("hair_cards_color.png", b"png")
    cards = cards_material(with_maps(shell, normal=Texture("hair_normal.png", b"n")), atlas,
                           "mask", 0.3)
    assert (cards.alpha_mode, cards.alpha_cutoff, cards.color_texture) == ("mask", 0.3, atlas)
    assert cards.normal_texture is None  # the shell's maps lie on its chart, not the atlas
    assert (cards.color, cards.pbr_roughness) == (shell.color, shell.pbr_roughness)


@pytest.mark.parametrize("mode, cutoff", [("opaque", 0.5), ("clip", 0.5), ("mask", 0.0),
                                          ("mask", 1.0), ("blend", -0.1)])
def test_the_cards_material_refuses_a_mode_or_cutoff_outside_the_spec(mode, cutoff):
    with pytest.raises(ValueError, match="mode|cutoff"):
        cards_material(plastic(Config().material), Texture("a.png", b""), mode, cutoff)
