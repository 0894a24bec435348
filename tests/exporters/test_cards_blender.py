"""SPEC §13's files as Blender (bpy 4.5, .venv-blender) imports them: every card level's GLB,
OBJ and the USD component's cards come in with the atlas's colour as Base Color and its alpha
(the coverage) as the Principled BSDF's Alpha, and both UV sets where the format has two."""

from __future__ import annotations

import pytest

from hairgen.config import Config
from hairgen.exporters import usd
from hairgen.exporters.cards import encode_cards
from hairgen.material import Texture, cards_material, plastic
from tests.helpers.blender import blender_import
from tests.helpers.synthetic_cards import COLOR, CUTOFF, atlas_png, level

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("cards")
    shell = plastic(Config().material)
    material = cards_material(shell, Texture(COLOR, atlas_png()), "mask", CUTOFF)
    levels = [level(3), level(2)]
    files = {**encode_cards("glb", levels, material, "hair"),
             **encode_cards("obj", levels, material, "hair"),
             **usd.encode(levels[1].mesh, shell, "hair", cards=(levels, material))}
    for name, data in {**files, COLOR: atlas_png()}.items():
        (out / name).write_bytes(data)
    return out


def alpha_from_the_atlas(material: dict) -> bool:
    """The image's Alpha reaches the BSDF's Alpha (straight, or through the importer's
    alpha-clip Math nodes) and its Color the Base Color."""
    links = {tuple(link) for link in material["links"]}
    into_alpha = {link[0] for link in links if link[2:] == ("BSDF_PRINCIPLED", "Alpha")}
    return (("TEX_IMAGE", "Color", "BSDF_PRINCIPLED", "Base Color") in links
            and any(link[:2] == ("TEX_IMAGE", "Alpha") for link in links)
            and into_alpha <= {"TEX_IMAGE", "MATH"} and into_alpha
            and material["images"] == {COLOR: "sRGB"})


@pytest.mark.parametrize("kind, file, uv_layers", [
    ("glb", "hair_cards_LOD0.glb", ["UVMap", "UVMap.001"]),
    ("obj", "hair_cards_LOD0.obj", ["UVMap"]), ("usd", "hair.usda", ["st", "st1"])])
def test_blender_reads_the_coverage_as_alpha(folder, kind, file, uv_layers):
    found = blender_import(kind, folder / file)
    (cards,) = [o for o in found["objects"] if o["type"] == "MESH"
                and o["name"] in ("cards", "hair_cards_LOD0")]
    assert len(cards["vertices"]) == len(level(3).mesh.vertices)
    assert cards["uv_layers"] == uv_layers  # the atlas's first, the root's second
    (material,) = cards["materials"]
    assert alpha_from_the_atlas(material), material
