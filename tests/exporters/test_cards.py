"""SPEC §13's files of the hair cards on small synthetic levels (tests/helpers/synthetic_cards):
per level a GLB and an OBJ + MTL, checked by independent readers (the Khronos glTF-Validator,
trimesh, the GLB container reader of tests/helpers/glb). The USD component's cards:
test_usd_cards.py; three.js's alpha test: test_cards_threejs.py."""

from __future__ import annotations

import io

import numpy as np
import pytest
import trimesh

from hairgen.cardset import transformed_cards
from hairgen.config import Config
from hairgen.errors import ExportError
from hairgen.exporters.cards import encode_cards
from hairgen.material import Texture, cards_material, plastic
from hairgen.mesh import EXPORT_FRAME
from tests.helpers.glb import decode
from tests.helpers.gltf_validator import summary, validate_bytes
from tests.helpers.synthetic_cards import COLOR, CUTOFF, RGB, atlas_png, level

NAME = "hair"


@pytest.fixture(scope="module")
def levels():
    return [level(3), level(2)]


def material(mode: str = "mask"):
    return cards_material(plastic(Config().material), Texture(COLOR, atlas_png()), mode, CUTOFF)


@pytest.fixture(scope="module")
def files(levels):
    return {**encode_cards("glb", levels, material(), NAME),
            **encode_cards("obj", levels, material(), NAME)}


def test_one_glb_and_one_obj_with_its_mtl_per_level(files):
    assert sorted(files) == [f"hair_cards_LOD{k}.{ext}" for k in (0, 1)
                             for ext in ("glb", "mtl", "obj")]


@pytest.mark.parametrize("mode", ["mask", "blend"])
def test_the_glb_is_validator_clean(levels, mode):
    for k, data in enumerate(encode_cards("glb", levels, material(mode), NAME).values()):
        report = validate_bytes(data, f"hair_cards_LOD{k}.glb")
        assert report["issues"]["numErrors"] == 0, summary(report)
        assert report["issues"]["numWarnings"] == 0, summary(report)


def test_the_glb_carries_the_atlas_uv_the_root_uv_and_the_alpha_test(levels, files):
    for k, cards in enumerate(levels):
        doc, arrays = decode(files[f"hair_cards_LOD{k}.glb"])
        mesh = cards.mesh
        assert len(arrays["POSITION"]) == len(mesh.vertices)
        assert np.array_equal(arrays["indices"], mesh.faces)  # inner cards first, kept
        # glTF's V runs down from the top-left corner: both UV sets flipped, as the shell's
        uv = np.stack([mesh.uv[:, 0], 1 - mesh.uv[:, 1]], 1).astype(np.float32)
        roots = np.stack([cards.root_st[:, 0], 1 - cards.root_st[:, 1]], 1).astype(np.float32)
        assert np.array_equal(arrays["TEXCOORD_0"], uv)
        assert np.array_equal(arrays["TEXCOORD_1"], roots)
        assert np.allclose(arrays["NORMAL"], mesh.normals)
        assert np.allclose(arrays["TANGENT"], np.c_[mesh.tangents, np.ones(len(mesh.tangents))])
        (mat,) = doc["materials"]
        assert (mat["alphaMode"], mat["alphaCutoff"], mat["doubleSided"]) == ("MASK", CUTOFF,
                                                                              True)
        texture = doc["textures"][mat["pbrMetallicRoughness"]["baseColorTexture"]["index"]]
        view = doc["bufferViews"][doc["images"][texture["source"]]["bufferView"]]
        assert view["byteLength"] == len(atlas_png())


def test_a_blended_glb_says_blend_and_no_cutoff(levels):
    doc, _ = decode(encode_cards("glb", levels, material("blend"), NAME)["hair_cards_LOD0.glb"])
    (mat,) = doc["materials"]
    assert mat["alphaMode"] == "BLEND" and "alphaCutoff" not in mat and mat["doubleSided"]


def test_trimesh_reads_the_glb_back(levels, files):
    for k, cards in enumerate(levels):
        scene = trimesh.load(io.BytesIO(files[f"hair_cards_LOD{k}.glb"]), file_type="glb",
                             process=False)
        (mesh,) = scene.geometry.values()
        assert len(mesh.vertices) == len(cards.mesh.vertices)
        assert len(mesh.faces) == len(cards.mesh.faces)
        assert np.allclose(mesh.visual.uv, cards.mesh.uv, atol=1e-6)
        mat = mesh.visual.material
        assert (mat.alphaMode, mat.alphaCutoff, mat.doubleSided) == ("MASK", CUTOFF, True)
        assert mat.baseColorTexture.mode == "RGBA"
        assert np.asarray(mat.baseColorTexture)[0, 20].tolist() == [*RGB, 255]


def test_the_obj_reads_back_with_the_atlas_and_its_alpha_in_the_mtl(tmp_path, levels, files):
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / COLOR).write_bytes(atlas_png())
    for k, cards in enumerate(levels):
        mtl = (tmp_path / f"hair_cards_LOD{k}.mtl").read_text().splitlines()
        assert f"map_Kd {COLOR}" in mtl and f"map_d {COLOR}" in mtl
        mesh = trimesh.load(tmp_path / f"hair_cards_LOD{k}.obj", process=False,
                            maintain_order=True)
        assert len(mesh.vertices) == len(cards.mesh.vertices)
        assert len(mesh.faces) == len(cards.mesh.faces)
        assert np.allclose(mesh.visual.uv, cards.mesh.uv, atol=1e-6)
        assert np.allclose(mesh.vertices, cards.mesh.vertices, atol=1e-6)
        assert np.asarray(mesh.visual.material.image.convert("RGBA"))[0, 0, 3] == 0


def test_the_same_cards_give_the_same_bytes(levels, files):
    again = {**encode_cards("glb", [level(3), level(2)], material(), NAME),
             **encode_cards("obj", [level(3), level(2)], material(), NAME)}
    assert again == files


def test_the_cards_move_into_the_export_frame():
    cards = level(2)
    moved = transformed_cards(cards, EXPORT_FRAME)
    assert np.allclose(moved.mesh.vertices, cards.mesh.vertices[:, [0, 2, 1]] * [1, 1, -1])
    assert np.allclose(moved.mesh.normals, [0, 1, 0])  # (x, y, z) -> (x, z, -y)
    assert moved.root_st is cards.root_st and moved.mesh.uv is cards.mesh.uv


def test_cards_files_only_for_their_formats(levels):
    with pytest.raises(ExportError, match="format"):
        encode_cards("usd", levels, material(), NAME)
