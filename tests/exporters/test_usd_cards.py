"""SPEC §13: the hair cards in the asset's USD component, read back by pxr: under `geo` a Mesh
`cards` per level behind the variantSet `cards` (also on the interface's root, above the
payload), its atlas st and root st, bound to a UsdPreviewSurface whose opacity is the atlas's
alpha with opacityThreshold the cutoff; every validator clean in every variant."""

from __future__ import annotations

import io
import zipfile

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade

from hairgen.config import Config
from hairgen.exporters import usd
from hairgen.exporters.usd.worker import CrateWorker
from hairgen.material import Texture, cards_material, plastic
from hairgen.mesh import Mesh
from tests.helpers.synthetic_cards import COLOR, CUTOFF, atlas_png, level
from tests.helpers.usd_validator import every_variant

NAME = "hair"


def shell(x: float = 0.0) -> Mesh:
    """A two-triangle stand-in for the shell, with its chart UV."""
    vertices = np.array([(-0.2 + x, 0.1, 0), (0.2, 0.1, 0), (0.2, -0.2, 0), (-0.2, -0.2, 0)])
    faces = np.array([(0, 2, 1), (0, 3, 2)])
    uv = np.array([(0, 1), (1, 1), (1, 0), (0, 0)], float)
    return Mesh(vertices=vertices, faces=faces, normals=np.tile([0, 0, 1.0], (4, 1)), uv=uv,
                uv_faces=faces)


def cards(mode: str = "mask"):
    shell_material = plastic(Config().material)
    return [level(3), level(2)], cards_material(shell_material, Texture(COLOR, atlas_png()),
                                                mode, CUTOFF)


def written(tmp_path, files: dict) -> None:
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / COLOR).write_bytes(atlas_png())


@pytest.mark.parametrize("chain", [False, True])
@pytest.mark.parametrize("usd_format", ["usda", "usdc", "usdz"])
def test_every_validator_in_every_variant(tmp_path, usd_format, chain):
    shell_material = plastic(Config().material)
    if chain:
        files = usd.encode_levels([shell(), shell(0.05)], [shell_material] * 2, NAME,
                                  usd_format=usd_format, cards=cards())
    else:
        files = usd.encode(shell(), shell_material, NAME, usd_format=usd_format,
                           cards=cards())
    written(tmp_path, files)
    found = every_variant(tmp_path / f"{NAME}.{usd_format}")
    assert set(found) == {"cards=LOD0", "cards=LOD1"} | ({"LOD=LOD0", "LOD=LOD1"} if chain
                                                         else set())
    assert all(errors == [] for errors in found.values()), found


@pytest.mark.parametrize("chain", [False, True])
def test_the_interface_is_the_layer_pxr_writes(chain):
    shell_material = plastic(Config().material)
    if chain:
        files = usd.encode_levels([shell(), shell(0.05)], [shell_material] * 2, NAME,
                                  cards=cards())
    else:
        files = usd.encode(shell(), shell_material, NAME, cards=cards())
    text = files[f"{NAME}.usda"].decode()
    layer = Sdf.Layer.CreateAnonymous(".usda")
    assert layer.ImportFromString(text)
    assert layer.ExportToString() == text


@pytest.mark.parametrize("mode", ["mask", "blend"])
def test_the_variant_set_switches_the_cards_levels(tmp_path, mode):
    levels, material = cards(mode)
    written(tmp_path, usd.encode(shell(), plastic(Config().material), NAME,
                                 cards=(levels, material)))
    stage = Usd.Stage.Open(str(tmp_path / f"{NAME}.usda"))
    root = stage.GetDefaultPrim()
    choice = root.GetVariantSets().GetVariantSet(usd.CARDS_SET)
    assert choice.GetVariantNames() == ["LOD0", "LOD1"] and choice.GetVariantSelection() == "LOD0"
    for k, cards_level in enumerate(levels):
        choice.SetVariantSelection(f"LOD{k}")
        prim = stage.GetPrimAtPath(f"/{NAME}/geo/cards")
        mesh = UsdGeom.Mesh(prim)
        assert len(mesh.GetPointsAttr().Get()) == len(cards_level.mesh.vertices)
        assert np.allclose(mesh.GetPointsAttr().Get(), cards_level.mesh.vertices)
        assert mesh.GetDoubleSidedAttr().Get() is True
        primvars = UsdGeom.PrimvarsAPI(prim)
        st, root_st = primvars.GetPrimvar("st"), primvars.GetPrimvar("st1")
        assert np.allclose(st.ComputeFlattened(), cards_level.mesh.uv[cards_level.mesh.faces
                                                                    .ravel()])
        assert root_st.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray
        assert root_st.GetInterpolation() == UsdGeom.Tokens.vertex
        assert np.allclose(root_st.Get(), cards_level.root_st)
        bound = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
        assert bound.GetPath() == f"/{NAME}/mtl/cards"
        assert stage.GetPrimAtPath(f"/{NAME}/geo/hair").IsA(UsdGeom.Mesh)  # the shell stays

    surface = UsdShade.Shader(stage.GetPrimAtPath(f"/{NAME}/mtl/cards/surface"))
    threshold = surface.GetInput("opacityThreshold").Get()
    assert threshold == pytest.approx(CUTOFF if mode == "mask" else 0.0, abs=1e-7)
    (opacity,) = surface.GetInput("opacity").GetConnectedSources()[0]
    (colour,) = surface.GetInput("diffuseColor").GetConnectedSources()[0]
    assert (opacity.sourceName, colour.sourceName) == ("a", "rgb")
    texture = UsdShade.Shader(opacity.source.GetPrim())
    assert texture.GetInput("file").Get().path == COLOR
    assert texture.GetInput("sourceColorSpace").Get() == "sRGB"
    # the shell's material reads no alpha
    shell_surface = UsdShade.Shader(stage.GetPrimAtPath(f"/{NAME}/mtl/plastic/surface"))
    assert not shell_surface.GetInput("opacityThreshold")


def test_the_package_holds_the_atlas_and_the_bytes_repeat():
    files = usd.encode(shell(), plastic(Config().material), NAME, usd_format="usdz",
                       cards=cards())
    names = zipfile.ZipFile(io.BytesIO(files[f"{NAME}.usdz"])).namelist()
    assert COLOR in names
    again = usd.encode(shell(), plastic(Config().material), NAME, usd_format="usdz",
                       cards=cards())
    assert again == files


def test_without_cards_the_component_is_as_before():
    shell_material = plastic(Config().material)
    assert usd.encode(shell(), shell_material, NAME, cards=None) == \
        usd.encode(shell(), shell_material, NAME)


def test_the_usd_worker_writes_the_cards_to_the_same_bytes():
    shell_material = plastic(Config().material)
    with CrateWorker() as worker:
        there = usd.encode(shell(), shell_material, NAME, cards=cards(), crate=worker.usdc_files)
        assert worker.pid is not None and worker.inline is None
    assert there == usd.encode(shell(), shell_material, NAME, cards=cards())
