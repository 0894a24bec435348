"""The asset's material layer (`<name>_mtl.usdc`, SPEC §6): the Scope `/<id>/mtl` holding each
level's Material, a UsdPreviewSurface `surface` with the plastic's numbers (hairgen.material,
metallic 0) and the baked maps (SPEC §10) read through `primvars:st` by UsdUVTexture shaders.

Every map is one `Wire` of `wires(plastic)`: which surface input it feeds (or none), its file and
colour space, the scale and bias from the texture's [0, 1] to the input's range; a new map is a
line there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.exporters.usd.arrays import floats

MATERIAL_SCOPE = "mtl"
MATERIAL_PRIM = "plastic"
# the baked maps' shaders in the material (SPEC §10), beside `surface`
ST_READER, NORMAL_MAP, DISPLACEMENT_MAP = "st_reader", "normal_map", "displacement_map"
COLOR_MAP, OCCLUSION_MAP = "color_map", "occlusion_map"


@dataclass(frozen=True)
class Wire:
    """One texture of a Material: the UsdUVTexture `prim` reading `file` (relative to the layer)
    in `colour_space` ("raw" | "sRGB"), `scale` and `bias` its float4 inputs, its `output`
    ("rgb" | "r" ...) connected to the surface's input `surface_input` (with its USD type
    `input_type`), or to nothing where `surface_input` is None; with `opacity`, its `a` to the
    surface's opacity as well."""

    prim: str
    file: str
    colour_space: str
    surface_input: str | None = None
    input_type: str = "color3f"
    output: str = "rgb"
    scale: str = "(1, 1, 1, 1)"
    bias: str = "(0, 0, 0, 0)"
    opacity: bool = False  # its alpha (outputs:a) feeds the surface's opacity too (SPEC §13)


def wires(plastic) -> list[Wire]:
    """The textures `plastic` references, as Wires: the tangent-space normal map, raw, scaled
    and biased from [0, 1] to [-1, 1] as UsdPreviewSurface's `normal` expects (green flipped
    back for a DirectX-convention file); the vector displacement map (x, y, z in metres, object
    space), raw, its rgb for a renderer's vector displacement: UsdPreviewSurface's own
    `displacement` is a scalar along the normal, so nothing in the preview material reads it;
    the texture set's colour map, sRGB, as `diffuseColor` (it holds Cs; the cards' atlas
    colour, its alpha the coverage as `opacity`, SPEC §13) and its occlusion map, raw, its r
    as `occlusion`."""
    out = []
    normal = plastic.normal_texture
    if normal is not None:
        green = -2 if normal.green_down else 2
        out.append(Wire(NORMAL_MAP, normal.file, "raw", "normal", "normal3f",
                        scale=f"(2, {green}, 2, 1)", bias=f"(-1, {-green // 2}, -1, 0)"))
    if plastic.displacement_texture is not None:
        out.append(Wire(DISPLACEMENT_MAP, plastic.displacement_texture.file, "raw"))
    if plastic.color_texture is not None:
        out.append(Wire(COLOR_MAP, plastic.color_texture.file, "sRGB", "diffuseColor",
                        opacity=plastic.alpha_mode != "opaque"))
    if plastic.occlusion_texture is not None:
        out.append(Wire(OCCLUSION_MAP, plastic.occlusion_texture.file, "raw", "occlusion",
                        "float", output="r"))
    return out


def texture_files(plastic) -> dict[str, bytes]:
    """{file: bytes} of the textures `plastic` references (what a package holds beside its
    layers)."""
    return {t.file: t.data for t in (plastic.normal_texture, plastic.displacement_texture,
                                     plastic.color_texture, plastic.occlusion_texture)
            if t is not None}


def material_scope(materials: dict, ident: str, pad: str = "    ") -> str:
    """The Scope `/<ident>/mtl` holding each {prim name: plastic} of `materials` as a Material,
    as USDA text indented by `pad`."""
    body = "\n".join(_material(plastic, f"/{ident}/{MATERIAL_SCOPE}/{prim}", prim, pad + "    ")
                     for prim, plastic in materials.items())
    return f'''{pad}def Scope "{MATERIAL_SCOPE}"
{pad}{{
{body}{pad}}}
'''


def _material(plastic, material_path: str, prim: str, pad: str) -> str:
    """One Material prim of the material scope, as USDA text."""
    color = floats(np.array([plastic.color], np.float32)).decode("ascii")
    roughness = floats(np.array([[plastic.pbr_roughness]], np.float32)).decode("ascii")
    ior = floats(np.array([[plastic.ior]], np.float32)).decode("ascii")
    textures = wires(plastic)
    inputs = {"diffuseColor": f"color3f inputs:diffuseColor = {color}",
              "ior": f"float inputs:ior = {ior}", "metallic": "float inputs:metallic = 0",
              "roughness": f"float inputs:roughness = {roughness}",
              "useSpecularWorkflow": "int inputs:useSpecularWorkflow = 0"}
    for wire in textures:
        if wire.surface_input is not None:
            inputs[wire.surface_input] = (
                f"{wire.input_type} inputs:{wire.surface_input}.connect = "
                f"<{material_path}/{wire.prim}.outputs:{wire.output}>")
        if wire.opacity:
            inputs["opacity"] = (f"float inputs:opacity.connect = "
                                 f"<{material_path}/{wire.prim}.outputs:a>")
    if plastic.alpha_mode != "opaque":
        # UsdPreviewSurface tests opacity against a threshold above 0 and blends at 0
        cutoff = plastic.alpha_cutoff if plastic.alpha_mode == "mask" else 0.0
        inputs["opacityThreshold"] = "float inputs:opacityThreshold = " + floats(
            np.array([[cutoff]], np.float32)).decode("ascii")
    q, r = pad + "    ", pad + "        "
    surface = "".join(f"{r}{line}\n" for _, line in sorted(inputs.items()))
    shaders = "" if not textures else _READER.format(p=q, q=r, reader=ST_READER) + "".join(
        _SHADER.format(p=q, q=r, prim=w.prim, bias=w.bias, file=w.file, scale=w.scale,
                       space=w.colour_space, material=material_path, reader=ST_READER,
                       output=w.output, out_type="float3" if w.output == "rgb" else "float",
                       alpha=f"{r}float outputs:a\n" if w.opacity else "")
        for w in textures)
    return f'''{pad}def Material "{prim}"
{pad}{{
{q}token outputs:surface.connect = <{material_path}/surface.outputs:surface>

{q}def Shader "surface"
{q}{{
{r}uniform token info:id = "UsdPreviewSurface"
{surface}{r}token outputs:surface
{q}}}
{shaders}{pad}}}
'''


_SHADER = '''
{p}def Shader "{prim}"
{p}{{
{q}uniform token info:id = "UsdUVTexture"
{q}float4 inputs:bias = {bias}
{q}asset inputs:file = @{file}@
{q}float4 inputs:scale = {scale}
{q}token inputs:sourceColorSpace = "{space}"
{q}float2 inputs:st.connect = <{material}/{reader}.outputs:result>
{q}token inputs:wrapS = "clamp"
{q}token inputs:wrapT = "clamp"
{alpha}{q}{out_type} outputs:{output}
{p}}}
'''
_READER = '''
{p}def Shader "{reader}"
{p}{{
{q}uniform token info:id = "UsdPrimvarReader_float2"
{q}string inputs:varname = "st"
{q}float2 outputs:result
{p}}}
'''
