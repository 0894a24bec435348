"""contact_sheet.png (SPEC §9): every variant's preview in a grid, each labelled with its id and
varied values, drawn with Pillow (its ImageDraw and its bundled default font).

A sheet holds at most PER_SHEET variants, in tiles of TILE pixels; a longer batch continues on
contact_sheet-2.png, -3, ..., so that a sheet stays readable and its memory bounded however long
the batch. Previews are read one at a time. Where a variant of the sheet has hair cards (SPEC
§13) or grows strands (§12), each variant's cell is a tile wider for each: its shell's preview,
then its cards', then its strands' (the look's levels side by side)."""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

from hairgen.batch.variants import format_value

PER_SHEET = 100  # 10 × 10 tiles: a 3288-pixel-wide page
TILE = 320
GAP = 8
BACKGROUND = (40, 40, 40)
TEXT = (235, 235, 235)
FAILED = (230, 90, 80)
# The pictures of a variant's cell, left to right (the cards' and the strands' only on a sheet
# where a variant has them), and what an empty tile says where a variant has none
PICTURES = ("preview.png", "preview_cards.png", "preview_strands.png")
MISSING = {"preview.png": "no preview", "preview_cards.png": "no cards",
           "preview_strands.png": "no strands"}


def key_labels(keys: list[str]) -> dict[str, str]:
    """{varied key: its short label}: its last two segments, a list item with its index
    ('shape.back.tip_scale' -> 'back.tip_scale', 'displacement.waves.0.freq' ->
    'waves[0].freq', 'strands.count' as it is), and more of its path where two keys' labels
    would be the same."""
    parts = {k: re.findall(r"[^.\[\]]+(?:\[[^\]]*\])*",
                           re.sub(r"\.(\d+)(?=\.|$)", r"[\1]", k).replace(".[", "["))
             for k in keys}
    depth = {k: min(2, len(p)) for k, p in parts.items()}
    while True:
        label = {k: ".".join(parts[k][-depth[k]:]) for k in keys}
        clash = [k for k in keys if list(label.values()).count(label[k]) > 1
                 and depth[k] < len(parts[k])]
        if not clash:
            return label
        for k in clash:
            depth[k] += 1


def labels(record: dict, keys: list[str]) -> list[str]:
    lines = [record["id"]]
    short = key_labels(keys)
    lines += [f"{short[k]}={format_value(record['values'][k])}" for k in keys
              if k in record["values"]]
    if record["status"] == "failed":
        lines.append("FAILED")
    return lines


def pictures(records: list[dict]) -> tuple[str, ...]:
    """The pictures of each cell of a sheet of `records`: the shell's preview, then those of
    PICTURES some variant of the sheet has."""
    return PICTURES[:1] + tuple(p for p in PICTURES[1:] if any(p in r["files"] for r in records))


def sheet_names(count: int) -> list[str]:
    """The file names of the sheets of `count` variants: contact_sheet.png, then -2, -3, ..."""
    pages = max(1, math.ceil(count / PER_SHEET))
    return ["contact_sheet.png"] + [f"contact_sheet-{k}.png" for k in range(2, pages + 1)]


def contact_sheets(batch_dir: Path, records: list[dict], keys: list[str]):
    """(file name, PNG bytes) of each sheet of `records`, one sheet made at a time."""
    for k, name in enumerate(sheet_names(len(records))):
        yield name, contact_sheet(batch_dir, records[k * PER_SHEET:(k + 1) * PER_SHEET], keys)


def contact_sheet(batch_dir: Path, records: list[dict], keys: list[str]) -> bytes:
    """PNG bytes of one sheet of `records` (at most PER_SHEET; their previews read from
    `batch_dir/<name>/`)."""
    from PIL import Image, ImageDraw, ImageFont

    n = max(1, len(records))
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    tile = TILE
    size = max(10, tile // 16)
    font = ImageFont.load_default(size=size)
    line = size + 3
    text_lines = max((len(labels(r, keys)) for r in records), default=1)
    shown = pictures(records)
    cell_w = len(shown) * tile + (len(shown) - 1) * GAP
    cell_h = tile + GAP + line * text_lines
    sheet = Image.new("RGB", (GAP + cols * (cell_w + GAP), GAP + rows * (cell_h + GAP)),
                      BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    for i, rec in enumerate(records):
        x = GAP + (i % cols) * (cell_w + GAP)
        y = GAP + (i // cols) * (cell_h + GAP)
        failed = rec["status"] == "failed"
        for j, picture in enumerate(shown):
            missing = "failed" if failed else MISSING[picture]
            _draw_tile(sheet, draw, font, batch_dir / rec["name"] / picture,
                       x + j * (tile + GAP), y, missing)
        for k, text in enumerate(labels(rec, keys)):
            colour = FAILED if text == "FAILED" else TEXT
            draw.text((x, y + tile + GAP // 2 + k * line), _fit(draw, text, font, cell_w),
                      font=font, fill=colour)
    out = io.BytesIO()
    sheet.save(out, format="PNG", optimize=False)
    return out.getvalue()


def _draw_tile(sheet, draw, font, path: Path, x: int, y: int, missing: str) -> None:
    """The picture at `path` in the tile at (x, y), or a frame saying `missing` where there is
    none."""
    thumb = _thumbnail(path, TILE)
    if thumb is not None:
        sheet.paste(thumb, (x + (TILE - thumb.width) // 2, y + (TILE - thumb.height) // 2))
        return
    draw.rectangle([x, y, x + TILE - 1, y + TILE - 1], outline=(90, 90, 90))
    draw.text((x + TILE // 2, y + TILE // 2), missing, font=font, anchor="mm",
              fill=FAILED if missing == "failed" else TEXT)


def _thumbnail(path: Path, tile: int):
    """The preview at `path` scaled to fit a tile (up or down), or None where there is none."""
    from PIL import Image, ImageOps

    try:
        with Image.open(path) as image:
            image = image.convert("RGB")
    except (OSError, ValueError):
        return None
    return ImageOps.contain(image, (tile, tile), Image.Resampling.LANCZOS)


def _fit(draw, text: str, font, width: int) -> str:
    """`text`, shortened with an ellipsis to fit `width` pixels."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"
