"""SPEC §13: the cards' GLB as a web viewer draws it. three.js's GLTFLoader honours alphaMode
(pyrender does not): MASK becomes alphaTest = the cutoff, BLEND a transparent material, both
double-sided with the atlas as their sRGB map and the root UV as a second UV set. Rendered in
headless Chromium, one card facing the camera whose atlas has no coverage in its left half and
full coverage in its right: alpha-tested, the left half shows the background and the right the
card's colour."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import sync_playwright

from hairgen.cardset import CardMesh
from hairgen.config import Config
from hairgen.exporters.cards import encode_cards
from hairgen.material import Texture, cards_material, plastic
from hairgen.mesh import Mesh
from tests.helpers import threejs
from tests.helpers.synthetic_cards import COLOR, CUTOFF, atlas_png, strip

pytestmark = pytest.mark.browser

# straight on, from +Z, lit from the camera: the card (0.3 m square at the origin) fills the
# middle of the picture, image right = +X = the atlas's +U
VIEW = {"width": 256, "height": 256, "eye": [0.0, 0.0, 1.5], "target": [0.0, 0.0, 0.0],
        "light": [0.0, 0.0, 1.0], "light_intensity": 3.0, "ambient": 0.5}


def facing_card() -> CardMesh:
    vertices, faces, uv, roots = strip(0.0, 0.15, 0.0, 2, (0.0, 0.0, 1.0, 1.0), (0.5, 0.5))
    vertices = vertices * [1, 1.5, 1]  # 0.3 m tall, y from 0.15 down to -0.15
    n = len(vertices)
    mesh = Mesh(vertices=vertices, faces=faces, normals=np.tile([0.0, 0.0, 1.0], (n, 1)),
                tangents=np.tile([1.0, 0.0, 0.0], (n, 1)), uv=uv, uv_faces=faces)
    return CardMesh(mesh=mesh, root_st=roots, card=np.zeros(n, np.int32))


@pytest.fixture(scope="module")
def loaded():
    """{mode: (luminance (h, w), what GLTFLoader made of the material)}."""
    out = {}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=threejs.CHROMIUM, args=threejs.FLAGS)
        try:
            for mode in ("mask", "blend"):
                material = cards_material(plastic(Config().material),
                                          Texture(COLOR, atlas_png()), mode, CUTOFF)
                glb = encode_cards("glb", [facing_card()], material, "hair")
                png, seen = threejs.render(browser, glb["hair_cards_LOD0.glb"], VIEW)
                rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), float) / 255.0
                out[mode] = (rgb @ [0.2126, 0.7152, 0.0722], seen)
        finally:
            browser.close()
    return out


def test_mask_is_an_alpha_test_at_the_cutoff(loaded):
    _, seen = loaded["mask"]
    assert seen["alphaTest"] == pytest.approx(CUTOFF) and seen["transparent"] is False
    assert seen["doubleSided"] and seen["map"] == "srgb" and seen["uv1"] and seen["tangents"]


def test_blend_is_transparent(loaded):
    _, seen = loaded["blend"]
    assert seen["transparent"] is True and seen["alphaTest"] == 0
    assert seen["doubleSided"] and seen["map"] == "srgb"


def test_three_draws_the_coverage_alpha_tested(loaded):
    lum, _ = loaded["mask"]
    h, w = lum.shape
    rows = slice(int(0.4 * h), int(0.6 * h))
    # the card spans the middle 47 % of the width (0.3 m at 1.5 m, fov 24°); a strip well
    # inside each half of it
    left, right = lum[rows, int(0.36 * w):int(0.44 * w)], lum[rows, int(0.56 * w):int(0.64 * w)]
    outside = lum[rows, :int(0.1 * w)]
    assert outside.max() < 0.02  # the background
    assert left.max() < 0.02  # no coverage: the texels are discarded
    assert right.min() > 0.1  # full coverage: the card's colour
