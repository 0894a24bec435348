"""contact_sheet.png (SPEC §9) of a look's levels: the shell's preview, then the cards' (§13),
then the strands' (§12), a tile each, on a batch folder written by hand."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from hairgen.batch import sheet
from tests.helpers.batch_fixtures import LEVEL_COLOURS, levels_batch


def test_each_cell_shows_the_shell_then_the_cards_then_the_strands(tmp_path):
    records = levels_batch(tmp_path)
    assert sheet.pictures(records) == sheet.PICTURES == tuple(LEVEL_COLOURS)
    image = np.asarray(Image.open(tmp_path / "contact_sheet.png").convert("RGB"))
    tile, gap = sheet.TILE, sheet.GAP
    cell_w = 3 * tile + 2 * gap
    assert image.shape[1] == gap + 2 * (cell_w + gap)  # 3 variants: 2 columns of cells
    lines = 2  # the id and the seed
    cell_h = tile + gap + (tile // 16 + 3) * lines
    for i, r in enumerate(records):
        x = gap + (i % 2) * (cell_w + gap)
        y = gap + (i // 2) * (cell_h + gap)
        for j, picture in enumerate(sheet.PICTURES):
            left = x + j * (tile + gap)
            inner = image[y + 8:y + tile - 8, left + 8:left + tile - 8]
            if picture in r["files"]:
                assert (inner == LEVEL_COLOURS[picture]).all(), (r["id"], picture)
            else:  # an empty frame, saying what is missing, where the variant has none
                assert not (inner == LEVEL_COLOURS[picture]).all(axis=-1).any()
                assert (inner[:tile // 2 - 24] == sheet.BACKGROUND).all()


def test_a_sheet_shows_only_the_levels_its_variants_have(tmp_path):
    records = levels_batch(tmp_path)
    assert sheet.pictures(records[:1]) == ("preview.png",)
    assert sheet.pictures(records[:2]) == ("preview.png", "preview_cards.png")
    strands_only = dict(records[0], files={"preview.png": {}, "preview_strands.png": {}})
    assert sheet.pictures([strands_only]) == ("preview.png", "preview_strands.png")
    one = Image.open(io.BytesIO(sheet.contact_sheet(tmp_path, records[:2], [])))
    assert one.width == sheet.GAP + 2 * (2 * sheet.TILE + sheet.GAP + sheet.GAP)
