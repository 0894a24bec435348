"""The export stage: every file of a built asset but the manifest and the previews, each format in
its file's frame (SPEC §6; with a head, the head file's, SPEC §11)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.mesh import EXPORT_FRAME, Mesh, transformed


@dataclass(frozen=True, eq=False)
class Built:
    """What the stages made, in the design frame unless named otherwise.

    designed  the levels, LOD0 first (one mesh where there is no LOD chain: `chain` False)
    exported  the same in SPEC §6's export frame
    textured  each level's material (`material.Plastic`, with its baked maps)
    baked     each level's map files {name: bytes} (the texture set once)
    character the fitted head (`head.character.Character`) or None
    curves    the strands (`strands.Strands`, their st placed) or None
    cards     the hair cards (SPEC §13) as (levels [`cardset.CardMesh`], their material), or None
    """

    cfg: object
    designed: list[Mesh]
    exported: list[Mesh]
    textured: list
    baked: list[dict]
    chain: bool
    character: object = None
    curves: object = None
    cards: tuple | None = None

    def frame(self, fmt: str) -> np.ndarray:
        """The 4×4 from the design frame to the files of `fmt` (column vectors)."""
        return EXPORT_FRAME if self.character is None else self.character.frames()[fmt]


def encode_files(built: Built, formats, usd_asset: dict) -> dict[str, bytes]:
    """{file name: bytes} of `formats` (`export.formats`'), the baked maps with them; usd_asset:
    the USD interface's assetInfo version, thumbnail and crate writer (`usd.encode`'s)."""
    from hairgen.exporters import FORMATS, encode, encode_levels

    cfg = built.cfg
    files = {name: data for maps in built.baked for name, data in maps.items()}
    # the shell's formats; abc holds the strands (SPEC §12), not the shell
    for fmt in (f for f in formats if f in FORMATS):
        meshes, stage = built.exported, {}
        frame = built.frame(fmt)
        if built.character is not None:
            meshes = [transformed(m, frame) for m in built.designed]
            stage = {"usd_stage": built.character.usd_stage()} if fmt == "usd" else {}
        if built.curves is not None and fmt == "usd":  # glTF and OBJ have no curves (SPEC §12)
            from hairgen.strands import transformed_strands

            stage["curves"] = transformed_strands(built.curves, frame)
        if built.cards is not None:  # USD holds them; OBJ and GLB in files of their own
            from hairgen.cardset import transformed_cards

            cards = ([transformed_cards(c, frame) for c in built.cards[0]], built.cards[1])
            if fmt == "usd":
                stage["cards"] = cards
            else:
                from hairgen.exporters.cards import encode_cards

                files.update(encode_cards(fmt, *cards, cfg.name))
        if fmt == "usd":
            stage["usd_asset"] = usd_asset
        if not built.chain:
            files.update(encode(fmt, meshes[0], built.textured[0], cfg.name, cfg.export,
                                **stage))
        else:
            files.update(encode_levels(fmt, meshes, built.textured, cfg.name, cfg.export,
                                       **stage))
    if built.curves is not None and "abc" in formats:
        from hairgen.exporters import alembic
        from hairgen.strands import transformed_strands

        # Unreal's groom: Y up, where the glTF export of the head lies (metres, written as
        # centimetres)
        grown = transformed_strands(built.curves, built.frame("glb"))
        files.update(alembic.encode(cfg.name, grown.counts, grown.points, grown.widths,
                                    grown.root_st, np.arange(len(grown.counts))))
    return files
