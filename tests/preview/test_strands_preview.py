"""preview_strands.png (SPEC §12): the strands drawn as lines, in the shell's view, light and
colour, with the head; skipped with a reason where there is no GL, like preview.png."""

from __future__ import annotations

import io

import numpy as np
import pytest

from hairgen import build
from hairgen.config import parse_config
from hairgen.preview import scene
from tests.helpers import ROOT

SMALL = ["sampling.segments=128", "sampling.cap_rings=32", "sampling.back_rings=64",
         "decimate.target_faces=4000", "preview.width=256", "preview.height=256",
         "strands.count=600", "strands.points=8"]


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    image = Image.open(io.BytesIO(png))
    assert image.format == "PNG" and image.mode == "RGB"
    return np.asarray(image).astype(float)


def test_the_strands_preview_is_written_beside_the_shells(tmp_path):
    cfg = parse_config((ROOT / "configs/default.yaml").read_text(), "default.yaml", SMALL)
    result = build(cfg, tmp_path)
    entry = result.manifest["preview"]
    if entry["status"] != "written":
        pytest.skip(f"no GL here: {entry.get('reason')}")
    assert entry["strands"] == {"status": "written", "file": "preview_strands.png",
                                "strands_shown": 600}
    shell, strands = (pixels(result.files[n]) for n in ("preview.png", "preview_strands.png"))
    assert shell.shape == strands.shape == (256, 256, 3)
    background = np.all(np.abs(strands - 255 * np.array(scene.BACKGROUND)) < 2, axis=-1)
    # lines in the hair's brown, not a copy of the shell's picture
    hair = ~background & (strands[..., 0] > strands[..., 2] + 10)
    assert hair.mean() > 0.02 and not np.array_equal(shell, strands)
    again = build(cfg, tmp_path / "again")
    assert again.files["preview_strands.png"] == result.files["preview_strands.png"]


def test_no_strands_no_strands_preview(tmp_path):
    cfg = parse_config((ROOT / "configs/default.yaml").read_text(), "default.yaml",
                       SMALL[:6])
    result = build(cfg, tmp_path)
    assert "preview_strands.png" not in result.files
    assert "strands" not in result.manifest["preview"]
