"""Small synthetic hair cards for the files' tests (SPEC §13): a few strips on a 32² RGBA atlas,
in the export frame (Y up)."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

from hairgen.cardset import CardMesh
from hairgen.mesh import Mesh

COLOR = "hair_cards_color.png"
CUTOFF = 0.4
RGB = (200, 120, 60)


def strip(x: float, half: float, z: float, rows: int, rect, root):
    """One card hanging down -Y from y = 0.1 at x, facing +Z, on the atlas rectangle
    rect = (u0, v0, u1, v1), its root at the top (v1): (vertices, faces, uv, root_st)."""
    u0, v0, u1, v1 = rect
    along = np.linspace(0.0, 1.0, rows)
    vertices = np.array([(x + s * half, 0.1 - 0.2 * t, z) for t in along for s in (-1, 1)])
    uv = np.array([(u, v1 - t * (v1 - v0)) for t in along for u in (u0, u1)])
    faces = np.array([f for i in range(rows - 1) for f in
                      ((2 * i, 2 * i + 2, 2 * i + 1), (2 * i + 1, 2 * i + 2, 2 * i + 3))])
    return vertices, faces, uv, np.tile(root, (len(vertices), 1))


def level(cards: int, rows: int = 3) -> CardMesh:
    """`cards` strips side by side, the inner (lower z) first, each on its own column of the
    atlas and with its own root UV on the shell's chart."""
    vertices, faces, uv, roots, card = [], [], [], [], []
    for c in range(cards):
        v, f, t, r = strip(-0.1 + 0.2 * c / max(cards - 1, 1), 0.02, 0.05 + 0.01 * c, rows,
                           (c / cards, 0.0, (c + 1) / cards, 1.0), (0.1 + 0.2 * c, 0.9 - 0.1 * c))
        faces.append(f + sum(len(x) for x in vertices))
        vertices.append(v), uv.append(t), roots.append(r), card.append(np.full(len(v), c))
    vertices, faces = np.concatenate(vertices), np.concatenate(faces)
    n = len(vertices)
    mesh = Mesh(vertices=vertices, faces=faces, normals=np.tile([0.0, 0.0, 1.0], (n, 1)),
                tangents=np.tile([1.0, 0.0, 0.0], (n, 1)), uv=np.concatenate(uv), uv_faces=faces)
    return CardMesh(mesh=mesh, root_st=np.concatenate(roots),
                    card=np.concatenate(card).astype(np.int32))


def atlas_png() -> bytes:
    """32² RGBA: RGB the colour, A the coverage: none in the left half, full in the right."""
    image = np.zeros((32, 32, 4), np.uint8)
    image[..., :3] = RGB
    image[:, 16:, 3] = 255
    out = io.BytesIO()
    Image.fromarray(image, "RGBA").save(out, "PNG")
    return out.getvalue()
