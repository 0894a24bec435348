"""The hair cards seen alpha-tested (SPEC §13): their measures over 13 orthographic views and
preview_cards.png, drawn by `cardgl` (pyrender cannot show MASK).

Inputs are in the design frame (SPEC §1: metres, z up, the back hanging on the y >= 0 side):
each level's `cardset.CardMesh`, the atlas's "color" image (N, N, 4) uint8 (RGB the colour,
sRGB; A the coverage, tested against the cutoff), the shell's `Mesh` and, optionally, the scalp
the cards must hide (measures) or the character's head (preview). Where no OpenGL context can
be made both return None; `unavailable()` says why.
"""

from __future__ import annotations

import math

import numpy as np

from hairgen.cardset import CardMesh
from hairgen.errors import PreviewUnavailable
from hairgen.mesh import Mesh, to_export_frame, vertex_normals
from hairgen.preview import scene
from hairgen.preview.cardgl import CardsGL
from hairgen.preview.head import COLOR as HEAD_COLOR
from hairgen.preview.head import character_head, make_head
from hairgen.preview.png import encode_png

# The 13 orthographic views: the axes of the cube's symmetries, one direction of each (an
# orthographic silhouette along -d is that along d mirrored), as the unit vector from the hair
# toward the camera, design frame. The camera's side of each: above (z > 0) where the axis has a
# z, else behind (y > 0), else the +x side.
VIEWS = {
    "+x": (1, 0, 0), "+y": (0, 1, 0), "+z": (0, 0, 1),  # the 3 axes: side, behind, above
    "+x+y+z": (1, 1, 1), "-x+y+z": (-1, 1, 1), "+x-y+z": (1, -1, 1), "-x-y+z": (-1, -1, 1),
    "+x+y": (1, 1, 0), "-x+y": (-1, 1, 0),  # the 6 edges: 2 level ones from behind ...
    "+x+z": (1, 0, 1), "-x+z": (-1, 0, 1), "+y+z": (0, 1, 1), "-y+z": (0, -1, 1),  # ... 4 above
}
SIZE = 256  # pixels across each view: modest, since every level is drawn in each of 13 views
MARGIN = 1.02  # the views' square spans the bounding sphere of the shell and cards, and this
SUPERSAMPLE = 2  # preview_cards.png is drawn at this many times its size and box-filtered
# (at most 16: its 8-bit samples sum in 16 bits)
# a shell of more faces than this many times a view's pixels is drawn merged on a grid of
# CLUSTER of a pixel (`clustered`): its triangles far below a pixel cost the
# passes, not the figures
DENSE = 4
CLUSTER = 0.5

_why_not: list[str] = []  # the reason the last attempt found no OpenGL (none: it had one)


def unavailable() -> str | None:
    """Why the last `measure_cards` or `render_cards` found no OpenGL; None where it had one."""
    return _why_not[-1] if _why_not else None


def _open() -> CardsGL | None:
    _why_not.clear()
    try:
        return CardsGL()
    except PreviewUnavailable as exc:
        _why_not.append(str(exc))
        return None


def view_directions() -> np.ndarray:
    """(13, 3) float64: VIEWS' unit vectors toward the camera, design frame, in VIEWS' order."""
    d = np.array(list(VIEWS.values()), dtype=np.float64)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def orthographic(direction, centre, half: float, depth: float) -> np.ndarray:
    """(4, 4) clip-from-world matrix of the orthographic view toward `direction` (unit, toward
    the camera) of the square of half-side `half` about `centre`, depths within ±`depth` of it
    (metres). Image up is the design frame's z projected, else y where the view is along z."""
    z = np.asarray(direction, dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = x / half, y / half, -z / depth
    m[:3, 3] = -m[:3, :3] @ np.asarray(centre, dtype=np.float64)
    return m


def _frame(meshes: list[CardMesh], shell: Mesh, scalp: Mesh | None):
    """(centre, half side, depth half-range) of the views: the bounding sphere of the shell and
    every level's cards (the same square for every level); the depths hold the scalp too."""
    points = np.concatenate([shell.vertices] + [m.mesh.vertices for m in meshes])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    half = float(np.linalg.norm(points - centre, axis=1).max()) * MARGIN
    depth = half if scalp is None else max(
        half, float(np.linalg.norm(scalp.vertices - centre, axis=1).max()) * MARGIN)
    return centre, max(half, 1e-9), max(depth, 1e-9)


def clustered(vertices: np.ndarray, faces: np.ndarray, cell: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a mesh with its vertices merged on a grid of `cell` metres: each
    cell's vertices replaced by their mean, the faces that collapse dropped (vertex
    clustering, Rossignac and Borrel's), so that no point moves more than a cell's diagonal."""
    vertices = np.asarray(vertices, np.float64)
    key = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    span = key.max(axis=0) + 1
    _, cluster = np.unique((key[:, 0] * span[1] + key[:, 1]) * span[2] + key[:, 2],
                           return_inverse=True)
    cluster = cluster.reshape(-1)
    count = np.bincount(cluster).astype(np.float64)[:, None]
    merged = np.stack([np.bincount(cluster, vertices[:, k]) for k in range(3)], axis=1) / count
    f = cluster[np.asarray(faces, np.int64)]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    return merged, f[keep]


def measure_cards(meshes: list[CardMesh], rgba: np.ndarray, cutoff: float, shell: Mesh,
                  scalp: Mesh | None = None, size: int = SIZE) -> list[dict] | None:
    """Each level's alpha-tested cards against the shell, over the 13 orthographic `VIEWS` of
    size x size pixels (SPEC §13); None where no OpenGL context can be made.

    meshes: the levels' cards; rgba: the atlas's "color" image (N, N, 4) uint8, A tested
    against `cutoff` (a fragment with alpha < cutoff is not drawn); shell: the shell; scalp:
    what the cards must hide (the fitted head, SPEC §11, else the strands' scalp, the cap moved
    inward by `strands.thickness`, §12) or None; all design frame. Every view frames the same
    square about the bounding sphere of the shell and all the levels' cards. Per view:

    - shell silhouette S: pixels the shell covers; card silhouette C: pixels where a card's
      fragment passes the alpha test (either side of a card);
    - iou = |C ∩ S| / |C ∪ S|, coverage = |C| / |S|;
    - layers: the card fragments passing the alpha test at each pixel of C;
    - scalp exposed: a pixel of S where no card fragment lies at or before the scalp (the
      scalp's depth taken as infinite where it misses the pixel, or where `scalp` is None: a
      hole through the cards to the background is exposed too), except where the scalp lies
      in front of the shell's nearest surface (a face before the hair, which the cards are not
      meant to hide); scalp_exposed = exposed pixels / |S|.

    Returns per level {"iou": pooled Σ|C ∩ S| / Σ|C ∪ S| over the views, "iou_min": the worst
    view's, "coverage": Σ|C| / Σ|S|, "layers_mean", "layers_p95": over every view's pixels of
    C, "scalp_exposed": Σ exposed / Σ|S|, "views": {name: the same figures of that view}}, each
    rounded to 4 decimals (a view with an empty S or C ∪ S has None for its ratios).
    """
    gl = _open()
    if gl is None:
        return None
    with gl:
        atlas = gl.atlas(rgba, coverage_only=True)
        centre, half, depth = _frame(meshes, shell, scalp)
        shell_v, shell_f = shell.vertices, shell.faces
        if len(shell_f) > DENSE * size * size:
            shell_v, shell_f = clustered(shell_v, shell_f, CLUSTER * 2.0 * half / size)
        shell_geo = gl.geometry(shell_v, shell_f)
        scalp_geo = None if scalp is None else gl.geometry(scalp.vertices, scalp.faces)
        levels = [gl.geometry(m.mesh.vertices, m.mesh.faces, m.mesh.uv) for m in meshes]
        tallies = [[] for _ in meshes]
        for direction in view_directions():
            mvp = orthographic(direction, centre, half, depth)
            near = gl.depth(mvp, shell_geo, None, cutoff, size)
            inside = near < 1.0
            behind, face = None, np.zeros_like(inside)
            if scalp_geo is not None:
                behind = gl.depth(mvp, scalp_geo, None, cutoff, size)
                face = behind < near
                behind = np.where(behind < 1.0, behind, np.inf)
            for level, geometry in enumerate(levels):
                layers, before = gl.count(mvp, geometry, atlas, cutoff, size, behind)
                covered = layers > 0
                exposed = inside & ~face & ~(before > 0)
                tallies[level].append((int((covered & inside).sum()), int((covered | inside).sum()),
                                       int(covered.sum()), int(inside.sum()), int(exposed.sum()),
                                       layers[covered]))
    return [_figures(t) for t in tallies]


def _ratio(a: int, b: int) -> float | None:
    return None if b == 0 else round(float(a) / float(b), 4)


def _layer_figures(layers: np.ndarray) -> tuple[float | None, float | None]:
    if len(layers) == 0:
        return None, None
    return (round(float(layers.mean(dtype=np.float64)), 4),
            round(float(np.percentile(layers, 95)), 4))


def _figures(tally: list[tuple]) -> dict:
    """A level's figures from each view's (|C ∩ S|, |C ∪ S|, |C|, |S|, exposed, layers of C)."""
    per_view = {}
    for name, (both, either, cards, shell, exposed, layers) in zip(VIEWS, tally):
        mean, p95 = _layer_figures(layers)
        per_view[name] = {"iou": _ratio(both, either), "coverage": _ratio(cards, shell),
                          "layers_mean": mean, "layers_p95": p95,
                          "scalp_exposed": _ratio(exposed, shell)}
    sums = np.array([t[:5] for t in tally], dtype=np.int64).sum(axis=0)
    mean, p95 = _layer_figures(np.concatenate([t[5] for t in tally]))
    ious = [v["iou"] for v in per_view.values() if v["iou"] is not None]
    return {"iou": _ratio(sums[0], sums[1]), "iou_min": min(ious) if ious else None,
            "coverage": _ratio(sums[2], sums[3]), "layers_mean": mean, "layers_p95": p95,
            "scalp_exposed": _ratio(sums[4], sums[3]), "views": per_view}


def perspective(yfov: float, aspect: float, znear: float, zfar: float) -> np.ndarray:
    """(4, 4) clip-from-camera matrix of pyrender's PerspectiveCamera (OpenGL's)."""
    t = math.tan(yfov / 2)
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1] = 1 / (aspect * t), 1 / t
    p[2, 2], p[2, 3] = (zfar + znear) / (znear - zfar), 2 * zfar * znear / (znear - zfar)
    p[3, 2] = -1.0
    return p


def render_cards(cards: CardMesh, rgba: np.ndarray, cutoff: float, shell: Mesh, preview_cfg,
                 head: Mesh | None = None, ambient: float = 1.0,
                 supersample: int = SUPERSAMPLE) -> bytes | None:
    """preview_cards.png (SPEC §13) as PNG bytes: the cards alpha-tested in preview.png's
    camera, lights, size and background (SPEC §7, `scene.shot`), on the mannequin head or the
    character's, framed by the shell as preview.png is; None where no OpenGL context can be made.

    cards, shell, head: design frame (the shell the one preview.png shows); rgba: the atlas's
    "color" image (N, N, 4) uint8; preview_cfg: `config.Preview` (width, height, view, head);
    ambient: the plastic's Ka; supersample: drawn at this many times the size and box-filtered
    (antialiasing the alpha test's edges inside the texture too). Shading is Lambert with
    pyrender's diffuse term and gamma (no specular); the colour is the texture's, the head
    matte in its colour.
    """
    width, height, view = int(preview_cfg.width), int(preview_cfg.height), str(preview_cfg.view)
    shell_points = to_export_frame(shell).vertices
    mannequin = None
    if preview_cfg.head:
        mannequin = (make_head(shell_points) if head is None else character_head(
            to_export_frame(head).vertices, np.asarray(head.faces), shell=shell_points))
    framed = shell_points if mannequin is None else np.concatenate(
        [shell_points, mannequin.vertices[:mannequin.neck]])
    shot = scene.shot(framed, view, width, height)
    mesh = to_export_frame(cards.mesh)
    normals = mesh.normals if mesh.normals is not None else vertex_normals(mesh.vertices,
                                                                            mesh.faces)
    mvp = perspective(scene.YFOV, shot.aspect, shot.znear, shot.zfar) @ np.linalg.inv(shot.camera)
    lights = [(light.kind, light.pose[:3, 2] if light.kind == "directional" else light.pose[:3, 3],
               light.intensity) for light in shot.lights]
    gl = _open()
    if gl is None:
        return None
    with gl:
        parts = [(gl.geometry(mesh.vertices, mesh.faces, mesh.uv, normals), gl.atlas(rgba),
                  cutoff, (1.0, 1.0, 1.0))]
        if mannequin is not None:
            parts.append((gl.geometry(mannequin.vertices, mannequin.faces, None,
                                      mannequin.normals), None, 0.0, HEAD_COLOR))
        s = min(16, max(1, int(supersample)))
        image = gl.shade(mvp, parts, lights, scene.AMBIENT_SCALE * ambient, width * s,
                         height * s, scene.BACKGROUND)
    # the box filter in integers, rounding half up: the same bytes for the same pixels
    total = image.reshape(height, s, width, s, 3).sum(axis=(1, 3), dtype=np.uint16)
    return encode_png(((total + s * s // 2) // (s * s)).astype(np.uint8))
