"""Hair cards from the same look (SPEC §13): textured strips along the strands' clumps, every
level on one atlas.

    clumps.py    the strands grouped into each level's cards, seeded; a level's clumps the
                 unions of the level before's (fewer, wider)
    strips.py    a card per clump (or three, or two crossed): its rows along the clump's
                 centre curve, its width and facing (`cardset.CardLevel`)
    fit.py       the welded shell the cards are fitted in: every vertex in the hair, the
                 rows' frames
    atlas.py     the atlas every level shares: similar cards on one texture, rectangles by
                 physical size under one scale, padded, a reserve for later levels
    textures.py  each card texture rasterised from its clump's strands (and their children)
                 in card space
    raster.py    its compiled kernels (project, splat, shade, dilate), reference.py their
                 plain numpy twins
    assemble.py  a level's cards as a mesh on the atlas (`cardset.CardMesh`)
    cap.py       the hair cap under each level's cards (off a fitted head), drawn from an
                 opaque square of the atlas, its vertices taken from the level's budget

`make_cards(cfg, grown, mesh, shape, seed, head)` is the stage; `Cards` what it hands on, in
the design frame (`pipeline.cards` places their root UVs and measures them once the shell's UV
layout is known).
"""

from __future__ import annotations

from dataclasses import dataclass

from hairgen.cardset import CardAtlas, CardLevel, CardMesh

__all__ = ["Cards", "make_cards"]


@dataclass(frozen=True, eq=False)
class Cards:
    """The stage's result, design frame: each level's strips (LOD0 first), the atlas they
    share, each level's mesh on it (root_st the flow chart's, before the UV layout places it),
    and each level's manifest figures {cards, vertices, triangles, budget}."""

    levels: list[CardLevel]
    atlas: CardAtlas
    meshes: list[CardMesh]
    figures: list[dict]


def make_cards(cfg, grown, mesh, shape, seed: int, head=None, laps: list | None = None
               ) -> Cards:
    """The cards of `cfg.cards` (the whole config) from `grown` (`strands.Grown`, on `shape`)
    in `mesh`, the welded full-resolution shell, from `seed`; head: the fitted head's
    (vertices (V, 3), faces (F, 3)) or None; laps: a list `time.perf_counter()` is appended
    to after each part (the strips; the atlas and its textures; the meshes with their cap),
    for `hairgen bench --cards`."""
    import time

    from hairgen.cards.assemble import card_mesh
    from hairgen.cards.atlas import layout_atlas
    from hairgen.cards.cap import cap_vertices, capped
    from hairgen.cards.strips import card_levels
    from hairgen.cards.textures import Palette, card_textures

    def lap():
        if laps is not None:
            laps.append(time.perf_counter())

    section = cfg.cards
    # off a fitted head, a cap under the cards (`cards.cap`), its vertices held from the rows
    held = None if head is not None else [cap_vertices(b) for b in section.level_budgets()]
    levels, figures = card_levels(cfg, grown, mesh, seed, head, shape, held)
    lap()
    layout = layout_atlas(levels, section.atlas.resolution, section.atlas.textures,
                          section.atlas.reserve)
    atlas = card_textures(layout, levels, grown.strands, Palette.of_grown(cfg, grown, shape),
                          section.alpha.cutoff)
    lap()
    meshes = [card_mesh(level, layout.texture[k], layout.rects)
              for k, level in enumerate(levels)]
    if held is not None:
        atlas, meshes, figures = capped(cfg, mesh, shape, layout, atlas, meshes, figures)
    lap()
    return Cards(levels=levels, atlas=atlas, meshes=meshes, figures=figures)
