"""The hair cards' outputs (SPEC §13) once the shell's UV layout is known: their root UVs placed
on the shell's chart, their material and atlas files, and the manifest's `cards` section with
the alpha-tested measures against the shell."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hairgen.cardset import CardMesh
from hairgen.mesh import Mesh


@dataclass(frozen=True, eq=False)
class CardOutputs:
    """What the files and the preview take: each level's mesh (design frame, root_st placed),
    the cards' material (`material.cards_material`) and the atlas's RGBA colour image."""

    meshes: list[CardMesh]
    material: object
    rgba: np.ndarray


def card_outputs(cfg, cards, uv_report: dict, shape, shell: Mesh, plastic, head=None):
    """(CardOutputs, the atlas's files {name: bytes}, the manifest's `cards` section) of
    `cards` (`cards.Cards`) for the shell whose UV stage reported `uv_report`, measured against
    `shell` (LOD0, design frame) over the scalp: the fitted head's (vertices, faces) where
    `head` is given, else the strands' scalp."""
    from hairgen.cards.atlas import atlas_files
    from hairgen.material import Texture, cards_material
    from hairgen.preview.cards import measure_cards, unavailable
    from hairgen.strands import placed_st
    from hairgen.strands.roots import scalp_mesh

    section = cfg.cards
    meshes = [replace(m, root_st=placed_st(m.root_st, uv_report, shape)) for m in cards.meshes]
    files = atlas_files(cards.atlas, cfg.name)
    color = f"{cfg.name}_cards_color.png"
    material = cards_material(plastic, Texture(color, files[color]), section.alpha.mode,
                              section.alpha.cutoff)
    rgba = cards.atlas.images["color"]
    scalp = Mesh(*(head if head is not None else scalp_mesh(shape, cfg.strands.thickness)))
    measured = measure_cards(meshes, rgba, section.alpha.cutoff, shell, scalp)
    levels = []
    for k, figures in enumerate(cards.figures):
        level = {"level": k, **figures,
                 "files": [f"{cfg.name}_cards_LOD{k}.{ext}" for ext in ("glb", "obj")
                           if ext in cfg.export.formats]}
        if measured is not None:
            views = measured[k]
            level.update({key: value for key, value in views.items() if key != "views"})
            if measured[0]["coverage"]:
                level["coverage_vs_lod0"] = round(views["coverage"] / measured[0]["coverage"], 4)
        levels.append(level)
    report = {"levels": levels, "atlas": {"resolution": cards.atlas.resolution,
                                          "files": sorted(files), **cards.atlas.report},
              "alpha": {"mode": section.alpha.mode, "cutoff": section.alpha.cutoff},
              "measured": measured is not None}
    if measured is None:
        report["unmeasured"] = unavailable() or "no EGL context"
    else:
        report["views"] = {k: measured[k]["views"] for k in range(len(measured))}
    return CardOutputs(meshes=meshes, material=material, rgba=rgba), files, report
