"""The hair cap under every level's cards (SPEC §13: no scalp shows): a low-poly layer in the
hair, over the strands' scalp and down the back's sheet, drawn from one opaque square of the
atlas in the texture set's root colour, as game hair ships one under its cards. It is part of
the level's `CardMesh` (its vertices appended, its faces first: it is the innermost layer), so
every file of the level carries it and the exporters need nothing of their own.

    cap_grid   the pole and `rings` rings of `columns` vertices on the cap's (u, v), each
               `depth` of the thickness under the welded shell's grid vertex there
    back_grid  the same under the back: rings + 1 columns across by 2·rings + 1 rows down
    cap_size   the rings a level's budget affords (about SHARE of it on the cap, within RINGS)
    cap_square a free square of the atlas, outside every texture's padded cell, painted opaque
    with_cap   a level's CardMesh with the cap added, its UVs inside that square
    capped     every level's cap, as `cards.make_cards` adds them
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hairgen.cardset import CardAtlas, CardMesh
from hairgen.mesh import BACK, CAP, Mesh

__all__ = ["DEPTH", "RINGS", "SHARE", "back_grid", "cap_atlas", "cap_grid", "cap_size",
           "cap_square", "cap_vertices", "capped", "with_cap"]

# The cap lies this share of the hair's thickness under the shell: deep enough that the cards lie
# over it (they, not the cap, draw the hair), shallow enough that its flat faces' middles stay in
# front of the scalp
DEPTH = 0.3
# The cap over the scalp takes about this share of a level's vertices (the back's sheet
# about as much again), within RINGS rings of 3 · rings columns (its cells about as wide as long
# half-way down): fewer, its flat faces would sag toward the scalp
SHARE, RINGS = 0.05, (4, 8)
# The atlas square's side in texels, the largest of these a free place holds
SIDES = (32, 16, 8, 4)


def cap_size(budget: int) -> tuple[int, int]:
    """(rings, columns) of the cap of a level of `budget` vertices; (0, 0) where SHARE of it
    affords fewer than RINGS[0] rings (the cards keep every vertex)."""
    rings = int(min(np.floor(np.sqrt(SHARE * budget / 3.0)), RINGS[1]))
    return (rings, 3 * rings) if rings >= RINGS[0] else (0, 0)


def cap_vertices(budget: int) -> int:
    """The vertices of the cap of a level of `budget` vertices: the pole and its rings, and the
    back's sheet (0: none)."""
    rings, columns = cap_size(budget)
    return 1 + rings * columns + (rings + 1) * (2 * rings + 1) if rings else 0


def back_grid(mesh: Mesh, sampling, thickness: float, rings: int, depth: float = DEPTH):
    """(vertices, faces, normals, (u, v)) of the sheet under the back's shell: rings + 1
    columns across (u in [0, 1/2]) by 2·rings + 1 rows down (v in [0, 1]), `depth` of the
    thickness under the welded shell's grid vertex there."""
    from hairgen.strands.checks import grid_vertex

    cols, rows = rings + 1, 2 * rings + 1
    u = np.tile(np.linspace(0.0, 0.5, cols), rows)
    v = np.repeat(np.linspace(0.0, 1.0, rows), cols)
    at = grid_vertex(np.full(len(u), BACK), u, v, sampling)
    x, n = mesh.vertices[at], mesh.normals[at]
    points = x - depth * thickness * n
    a = (np.arange(rows - 1)[:, None] * cols + np.arange(cols - 1)[None, :]).ravel()
    b, c = a + 1, a + cols
    faces = np.concatenate([np.stack([a, c, b], axis=1), np.stack([b, c, c + 1], axis=1)])
    return points, _wound_out(points, faces, n), n, np.stack([u, v], axis=1)


def cap_grid(mesh: Mesh, shape, sampling, thickness: float, rings: int, columns: int,
             depth: float = DEPTH):
    """(vertices (V, 3), faces (F, 3) int64 facing out, normals (V, 3), (u, v) (V, 2)) of the
    cap: the pole (v = 0), then ring j (v = j / rings) of `columns` vertices (u = i / columns),
    on `mesh` (the welded full-resolution shell, with normals) of `sampling`, grown on `shape`
    with the strands' `thickness` (metres)."""
    from hairgen.strands.checks import grid_vertex
    from hairgen.strands.roots import scalp

    u = np.concatenate([[0.0], np.tile(np.arange(columns) / columns, rings)])
    v = np.concatenate([[0.0], np.repeat(np.arange(1, rings + 1) / rings, columns)])
    at = grid_vertex(np.full(len(u), CAP), u, v, sampling)
    points = mesh.vertices[at] - depth * thickness * mesh.normals[at]
    up = scalp(shape, thickness, u, v)[1]
    ring = 1 + (np.arange(rings)[:, None] * columns + np.arange(columns)[None, :])
    nxt = 1 + (np.arange(rings)[:, None] * columns + (np.arange(columns)[None, :] + 1) % columns)
    fan = np.stack([np.zeros(columns, np.int64), ring[0], nxt[0]], axis=1)
    a, b, c, d = ring[:-1].ravel(), nxt[:-1].ravel(), ring[1:].ravel(), nxt[1:].ravel()
    faces = np.concatenate([fan, np.stack([a, c, b], axis=1), np.stack([b, c, d], axis=1)])
    return points, _wound_out(points, faces, up), up, np.stack([u, v], axis=1)


def _wound_out(points: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(F, 3) int64 `faces` each wound so that its normal lies along its corners' `normals`
    (out of the head, as the scalp's)."""
    p = points[faces]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flip = np.einsum("fd,fd->f", normal, normals[faces].sum(axis=1)) < 0.0
    faces[flip] = faces[flip][:, ::-1]
    return faces.astype(np.int64)


def cap_square(boxes: np.ndarray, resolution: int, pad: int) -> tuple[int, int, int] | None:
    """(x, y, side) texels of the largest square of SIDES whose cell (pad free texels round it)
    overlaps no texture's cell (boxes (T, 4) [x0, y0, x1, y1], padding not included) and stays
    in the atlas, the first such place in row order among the cells' corners (a free cell slid
    up and left stops at the atlas's edge or another cell's, so these are enough); None where
    the atlas has none."""
    n = int(resolution)
    cells = np.asarray(boxes, np.int64).reshape(-1, 4) + [-pad, -pad, pad, pad]
    xs = np.unique(np.concatenate([[0], cells[:, 2]]))
    ys = np.unique(np.concatenate([[0], cells[:, 3]]))
    y, x = (a.ravel() for a in np.meshgrid(ys, xs, indexing="ij"))  # row order
    for side in SIDES:
        cell = side + 2 * pad
        x0, y0, x1, y1 = (c[None, :] for c in cells.T)
        hit = (x[:, None] < x1) & (x[:, None] + cell > x0) & (y[:, None] < y1) & (
            y[:, None] + cell > y0)
        clear = ~hit.any(axis=1) & (x + cell <= n) & (y + cell <= n)
        if clear.any():
            first = int(np.flatnonzero(clear)[0])
            return int(x[first]) + pad, int(y[first]) + pad, side
    return None


def cap_atlas(atlas: CardAtlas, boxes: np.ndarray, pad: int, root_color
              ) -> tuple[CardAtlas, np.ndarray] | None:
    """(the atlas with a free square painted opaque, that square [u0, v0, u1, v1] in atlas UV)
    or None where it has no free square: colour the sRGB of root_color (linear RGB), coverage
    255, root 0, id 0, depth the byte of no offset from the card, tangent +V."""
    from hairgen.bake.texset.color import srgb_bytes

    n = atlas.resolution
    found = cap_square(boxes, n, pad)
    if found is None:
        return None
    x, y, side = found
    images = {key: image.copy() for key, image in atlas.images.items()}
    window = np.s_[y:y + side, x:x + side]
    images["color"][window] = np.append(srgb_bytes(root_color), 255)
    images["root"][window] = 0
    images["id"][window] = 0
    lo, hi = atlas.depth_range
    images["depth"][window] = int(np.clip(np.rint(255.0 * (0.0 - lo) / (hi - lo)), 0, 255)
                                  ) if hi > lo else 0
    images["tangent"][window] = (128, 255, 128)
    rect = np.array([x / n, 1.0 - (y + side) / n, (x + side) / n, 1.0 - y / n])
    report = dict(atlas.report, cap_rect=[float(r) for r in rect])
    return replace(atlas, images=images, report=report), rect


def with_cap(cards: CardMesh, cap, rect: np.ndarray, root_st: np.ndarray) -> CardMesh:
    """`cards` with the cap (`cap_grid`'s result) added: its vertices after the cards', its
    faces before theirs (the innermost layer, first for `blend`), its UVs (u, v) inside the
    atlas square rect [u0, v0, u1, v1] (its middle half, so that no filter reaches its edges),
    its root_st (V, 2) given (the flow chart's at each of its vertices), card -1."""
    points, faces, normals, uv = cap
    m = cards.mesh
    base = len(m.vertices)
    inset = 0.25 * (rect[2] - rect[0])
    lo, hi = np.asarray(rect[:2]) + inset, np.asarray(rect[2:]) - inset
    cap_uv = lo + uv * (hi - lo)
    # along +U: the direction of growing azimuth (at the pole, any direction on its plane)
    across = np.cross(np.array([0.0, 0.0, 1.0]), points)
    across[0] = np.cross(normals[0], [1.0, 0.0, 0.0])
    across -= np.einsum("vd,vd->v", across, normals)[:, None] * normals
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    all_faces = np.concatenate([faces + base, m.faces])
    mesh = Mesh(vertices=np.concatenate([m.vertices, points]), faces=all_faces,
                normals=np.concatenate([m.normals, normals]),
                tangents=np.concatenate([m.tangents, across]),
                uv=np.concatenate([m.uv, cap_uv]), uv_faces=all_faces)
    return CardMesh(mesh=mesh, root_st=np.concatenate([cards.root_st, root_st]),
                    card=np.concatenate([cards.card, np.full(len(points), -1, np.int32)]))


def capped(cfg, mesh: Mesh, shape, layout, atlas: CardAtlas, meshes: list, figures: list):
    """(atlas, meshes, figures) of `cards.make_cards` with each level's cap added (its
    vertices and triangles counted in the figures, and given as their `cap`), on `mesh` (the
    welded shell) grown on `shape`, the atlas's free square (`layout`, `atlas.AtlasLayout`)
    painted for it; as they were where the atlas has no free square or the level's budget no
    cap (`cap_size`)."""
    from hairgen.chart import flow_coordinates

    material = cfg.material
    root = material.color if material.root_color is None else material.root_color
    painted = cap_atlas(atlas, layout.boxes, layout.pad, np.asarray(root, float))
    if painted is None:
        return atlas, meshes, figures
    atlas, rect = painted
    out_meshes, out_figures = [], []
    for cards, figure in zip(meshes, figures):
        size = cap_size(figure["budget"])
        if not size[0]:
            out_meshes.append(cards)
            out_figures.append(figure)
            continue
        top = cap_grid(mesh, shape, cfg.sampling, cfg.strands.thickness, *size)
        back = back_grid(mesh, cfg.sampling, cfg.strands.thickness, size[0])
        grid = (np.concatenate([top[0], back[0]]), np.concatenate([top[1], back[1] + len(top[0])]),
                np.concatenate([top[2], back[2]]), np.concatenate([top[3], back[3]]))
        part = np.repeat(np.array([CAP, BACK], np.int8), [len(top[0]), len(back[0])])
        u, v = grid[3][:, 0], grid[3][:, 1]
        U, s = flow_coordinates(part, u, v, shape)
        out_meshes.append(with_cap(cards, grid, rect, np.stack([U, 1.0 - s], axis=1)))
        out_figures.append(dict(figure, vertices=figure["vertices"] + len(u),
                                triangles=figure["triangles"] + len(grid[1]),
                                cap={"vertices": len(u), "triangles": len(grid[1])}))
    return atlas, out_meshes, out_figures
