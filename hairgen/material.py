"""The paper's shading (§4), RenderMan `plastic`, mapped once to every format's material.

plastic: Ci = Cs·(Ka·ambient() + Kd·diffuse(N)) + Ks·specular(N, V, roughness), specular colour
white. Each exporter and the preview take their numbers from `plastic(...)` so the formats agree:

- Phong formats (MTL): Ka·Cs, Kd·Cs, Ks·white and the exponent Ns = 1/roughness, which is the
  exponent RenderMan's specular() uses.
- Metallic-roughness formats (glTF, UsdPreviewSurface, the preview): base colour Cs, metallic 0,
  perceptual roughness from the Phong exponent through the usual Beckmann/GGX match
  α² = 2/(Ns + 2), roughness = √α; dielectric reflectance at normal incidence F0 = 0.08·Ks
  (Disney's convention: Ks = 0.5 gives 0.04, glTF's fixed dielectric F0), i.e. ior from F0.
- Strands (`material.anisotropy`, SPEC §10): glTF's KHR_materials_anisotropy with that strength.
  The plastic itself is isotropic: the MTL, USD and the preview keep it as it is.
- Hair cards (`cards_material`, SPEC §13): the plastic with the atlas's colour (RGB) and coverage
  (A) as its base colour texture, alpha-tested at the cutoff or blended: glTF alphaMode MASK with
  alphaCutoff (or BLEND), MTL map_Kd and map_d, UsdPreviewSurface opacity from the texture's
  alpha with opacityThreshold the cutoff (0: blended).
"""

from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Plastic:
    color: tuple[float, float, float]  # Cs, linear RGB in [0, 1]
    ka: float
    kd: float
    ks: float
    roughness: float  # RenderMan roughness
    phong_exponent: float  # Ns
    pbr_roughness: float  # glTF/USD perceptual roughness
    f0: float
    ior: float
    anisotropy: float = 0.0  # strength of the highlight's stretch across the strands, 0..1
    # baked maps (SPEC §10) the material references, or None
    normal_texture: "Texture | None" = None
    displacement_texture: "Texture | None" = None
    # the texture set's (SPEC §10), one for every level: base colour (sRGB, in Cs's stead) and
    # ambient occlusion (linear, its R)
    color_texture: "Texture | None" = None
    occlusion_texture: "Texture | None" = None
    # how the base colour's alpha is read: "opaque" (not at all: the shell), "mask" (a texel is
    # drawn where it reaches alpha_cutoff) or "blend" (SPEC §13, the cards)
    alpha_mode: str = "opaque"
    alpha_cutoff: float = 0.5


@dataclass(frozen=True)
class Texture:
    """A baked map a material references: its file in the asset folder and that file's bytes
    (for a package that holds its files: USDZ). green_down: the file's normal map is in
    DirectX's convention (a format that can flips it back on reading: USD); gltf_data the
    normal map in glTF's convention (green up), which a GLB embeds (None: `data`)."""

    file: str
    data: bytes = field(repr=False, compare=False)
    green_down: bool = False
    gltf_data: bytes | None = field(default=None, repr=False, compare=False)


def with_maps(plastic: Plastic, normal: Texture | None = None,
              displacement: Texture | None = None, color: Texture | None = None,
              occlusion: Texture | None = None) -> Plastic:
    """The plastic with its baked maps: a tangent-space normal map (glTF normalTexture, MTL
    norm, UsdPreviewSurface normal), a vector displacement map (USD, for renderers that
    displace; see exporters.usd), the base colour map (glTF baseColorTexture, MTL map_Kd,
    UsdPreviewSurface diffuseColor, the preview; it replaces Cs, which it already holds) and
    the occlusion map (glTF occlusionTexture, UsdPreviewSurface occlusion)."""
    return dataclasses.replace(plastic, normal_texture=normal, displacement_texture=displacement,
                               color_texture=color, occlusion_texture=occlusion)


ALPHA_MODES = ("opaque", "mask", "blend")


def cards_material(plastic: Plastic, color: Texture, mode: str, cutoff: float) -> Plastic:
    """The hair cards' material (SPEC §13): `plastic` with the atlas's RGBA colour texture
    `color` (RGB the colour, sRGB; A the coverage) as its base colour, its alpha tested at
    `cutoff` (mode "mask") or blended ("blend"); none of the shell's other maps, which lie on
    the shell's chart, not the atlas. Double-sided, as every hairgen material; the anisotropy
    stays, since a card's TANGENT (+U of the atlas) runs across its strands as the shell's."""
    if mode not in ALPHA_MODES[1:]:
        raise ValueError(f"cards_material: mode must be mask or blend, found {mode!r}")
    if not 0.0 < cutoff < 1.0:
        raise ValueError(f"cards_material: cutoff must lie in (0, 1), found {cutoff!r}")
    return dataclasses.replace(with_maps(plastic, color=color), alpha_mode=mode,
                               alpha_cutoff=float(cutoff))


def plastic(material) -> Plastic:
    """The plastic shader of a `config.Material` (or any object with its plastic's fields;
    without `anisotropy`, none), with its derived values for each format."""
    ns = 1.0 / material.roughness
    alpha = math.sqrt(2.0 / (ns + 2.0))
    f0 = 0.08 * material.specular
    s = math.sqrt(f0)
    ior = (1 + s) / (1 - s) if s < 1 else 1e3
    return Plastic(color=tuple(float(c) for c in material.color), ka=material.ambient,
                   kd=material.diffuse, ks=material.specular, roughness=material.roughness,
                   phong_exponent=ns, pbr_roughness=math.sqrt(alpha), f0=f0, ior=ior,
                   anisotropy=float(getattr(material, "anisotropy", 0.0)))
