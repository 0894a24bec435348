"""The hair cards' files (SPEC §13): per level `<name>_cards_LOD<n>.glb`, or `.obj` with its
`.mtl`, written by the shell's own writers (gltf.py, obj.py) with the cards' material
(`material.cards_material`: the atlas's RGBA colour texture, alpha-tested or blended).

What each file carries:

- GLB: POSITION, NORMAL, TANGENT (MikkTSpace on the atlas UV: xyz along +U, across the card),
  TEXCOORD_0 the atlas UV, TEXCOORD_1 the root's UV on the shell's chart (the same on every
  vertex of a card: what the shell's maps are sampled at, so a card takes the colour of the
  hair it grows from), both with V flipped to glTF's top-left origin as the shell's GLB has
  it; the faces in the CardMesh's order (inner cards first, so `blend` draws inner to outer);
  a material with alphaMode MASK and alphaCutoff (or BLEND), doubleSided, baseColorTexture
  the atlas PNG embedded.
- OBJ: `v`, `vt` the atlas UV (V up, OBJ's origin), `vn`, `f v/vt/vn`; the MTL names the atlas
  PNG as map_Kd and map_d. OBJ has one UV set, so it carries no root UV.

The USD component holds the cards itself (`usd.encode(..., cards=...)`: a Mesh per level in
geo's variantSet `cards`), so `encode_cards` writes only the formats in FORMATS.
"""

from __future__ import annotations

import numpy as np

from hairgen.cardset import CardMesh
from hairgen.errors import ExportError
from hairgen.exporters import gltf, obj

FORMATS = ("obj", "glb")  # the config's format names that write cards files of their own


def level_name(name: str, level: int) -> str:
    """The file stem of the cards' level `level` of the asset `name`: `<name>_cards_LOD<n>`."""
    return f"{name}_cards_LOD{level}"


def encode_cards(fmt: str, meshes: list[CardMesh], material, name: str) -> dict[str, bytes]:
    """{file: bytes} of the cards' levels in `fmt` ("obj" | "glb"), `meshes` LOD0 first, each in
    the export frame (`cardset.transformed_cards`), shaded with `material` (a Plastic from
    `material.cards_material`, one for every level: they share the atlas). Pure: the same
    input gives the same bytes. Raises ExportError on an unknown format or a CardMesh its
    writer cannot carry (no atlas UV)."""
    if fmt not in FORMATS:
        raise ExportError(f"cards export: format must be one of {list(FORMATS)}, found {fmt!r}")
    files = {}
    for k, cards in enumerate(meshes):
        if cards.mesh.uv is None:
            raise ExportError(f"cards export: level {k} has no atlas UV")
        stem = level_name(name, k)
        if fmt == "glb":
            files.update(gltf.encode(cards.mesh, material, stem, uv1=root_uv(cards)))
        else:
            files.update(obj.encode(cards.mesh, material, stem))
    return files


def root_uv(cards: CardMesh) -> np.ndarray:
    """(T, 2) the root's shell UV on the atlas UV's indices (`mesh.uv`): each uv index takes
    its vertex's root_st (the cards share no vertex, so an index has one)."""
    mesh = cards.mesh
    owner = np.zeros(len(mesh.uv), np.int64)
    owner[mesh.uv_faces.ravel()] = mesh.faces.ravel()
    return cards.root_st[owner]
