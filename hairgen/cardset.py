"""The hair cards' values (SPEC §13), as the cards stage hands them to the preview, the
measures and the exporters.

    CardLevel  one level's cards as strips along their clumps' centre curves (the geometry)
    CardAtlas  the atlas every level shares: its images and where each card texture lies
    CardMesh   one level's cards as a triangle mesh on the atlas, ready for the files

All in the design frame of SPEC §1 (metres, z up), as the shell's Mesh; arrays read-only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hairgen.mesh import Mesh, transformed

__all__ = ["CardAtlas", "CardLevel", "CardMesh", "transformed_cards"]


def _read_only(*arrays):
    for a in arrays:
        if a is not None:
            a.flags.writeable = False


@dataclass(frozen=True, eq=False)
class CardLevel:
    """One level's C cards with R rows in all. Card c's rows are rows[row_start[c]:
    row_start[c + 1]], root row first, and the strands it draws members[member_start[c]:
    member_start[c + 1]] (indices into the Strands).

    centre      (R, 3) float64  the strip's centre line
    across      (R, 3) float64  unit, across the strip (from its left edge to its right)
    normal      (R, 3) float64  unit, the side the card faces (out of the hair)
    half_width  (R,)   float64  metres
    along       (R,)   float64  arc length from the card's root row, metres
    row_start   (C + 1,) int64
    members     (M,)   int64
    member_start (C + 1,) int64
    clump       (C,)   int64    the clump the card draws (cards of one clump share it)
    root_st     (C, 2) float64  the shell chart's UV at the card's root (SPEC §5)
    """

    centre: np.ndarray
    across: np.ndarray
    normal: np.ndarray
    half_width: np.ndarray
    along: np.ndarray
    row_start: np.ndarray
    members: np.ndarray
    member_start: np.ndarray
    clump: np.ndarray
    root_st: np.ndarray

    def __post_init__(self):
        r, c = len(self.centre), len(self.clump)
        for name in ("centre", "across", "normal"):
            if getattr(self, name).shape != (r, 3):
                raise ValueError(f"CardLevel.{name}: expected ({r}, 3)")
        for name in ("half_width", "along"):
            if getattr(self, name).shape != (r,):
                raise ValueError(f"CardLevel.{name}: expected ({r},)")
        if (self.row_start.shape != (c + 1,) or self.member_start.shape != (c + 1,)
                or self.root_st.shape != (c, 2)):
            raise ValueError(f"CardLevel: row_start, member_start, root_st for {c} cards")
        _read_only(self.centre, self.across, self.normal, self.half_width, self.along,
                   self.row_start, self.members, self.member_start, self.clump, self.root_st)

    @property
    def cards(self) -> int:
        return len(self.clump)


@dataclass(frozen=True, eq=False)
class CardAtlas:
    """The square atlas every level's cards share (SPEC §13), resolution N.

    images   name -> uint8 array: "color" (N, N, 4), RGB the colour (sRGB) and A the coverage;
             "depth", "root", "id" (N, N) linear; "tangent" (N, N, 3) linear, card tangent space
    rects    (T, 4) float64, texture t's [u0, v0, u1, v1] in atlas UV (V along the strands)
    depth_range  (lo, hi) metres: depth's 0 and 255, as offsets from the card
    report   the manifest's atlas figures (occupancy, texel density, ...)
    """

    resolution: int
    images: dict = field(repr=False)
    rects: np.ndarray
    depth_range: tuple[float, float]
    report: dict = field(default_factory=dict)

    def __post_init__(self):
        _read_only(self.rects, *self.images.values())


@dataclass(frozen=True, eq=False)
class CardMesh:
    """One level's cards as a triangle mesh: `mesh` has vertices, faces (inner cards first, so
    `blend` draws them in order), normals, tangents (along +U) and uv = the atlas UV
    (uv_faces = faces: cards share no vertex); root_st (V, 2) the shell chart's UV at the
    vertex's card's root; card (V,) int32 the vertex's card."""

    mesh: Mesh
    root_st: np.ndarray
    card: np.ndarray

    def __post_init__(self):
        v = len(self.mesh.vertices)
        if self.root_st.shape != (v, 2) or self.card.shape != (v,):
            raise ValueError(f"CardMesh: root_st and card for {v} vertices")
        _read_only(self.root_st, self.card)


def transformed_cards(cards: CardMesh, matrix: np.ndarray) -> CardMesh:
    """The cards mapped by the (4, 4) similarity `matrix` (column vectors, as
    `mesh.transformed`): their mesh moved, its normals and tangents turned; the UVs and the
    cards as they are. The pipeline hands the exporters the cards in the export frame."""
    return CardMesh(mesh=transformed(cards.mesh, matrix), root_st=cards.root_st, card=cards.card)
