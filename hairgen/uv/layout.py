"""Where the flow chart lands in the texture (SPEC §5; `uv.layout`): one uniform scale k, so
texels stay square and strands vertical, roots up. The chart is W x L metres in its plane
(`hairgen.chart`: `flow_extent`, `FlowPlane`, the plane decimation unfolds in), U across, s
along: a point (U, s) lands at (x0 + k·W·U, y0 + k·L·(1 − s)).

- `l-shape`: the one chart, the cap's full turn above the half turn of back, scaled uniformly
  to fit [p, 1 − p]², p = padding/resolution, and centred (`flow_layout`): about 43 % of the
  square on the paper's default shape. Texels are square where the surface is developable and
  its strand is of the mean length (the whole back of the paper's shapes; the back of an
  elliptic cap but for the strands' spread of length). On a grid mesh the layout depends only
  on the shape: the same texel maps to the same (u, s) for every sampling and resolution, so
  one painted strand texture fits every variant of a shape; a decimated mesh, whose cut
  zig-zags between vertices near u = 0, widens the box by the faces straddling the cut. The
  chart is placed by that affine map, in O(n), not by a packer: one chart, an L-shaped
  rectangle (the back spans half the azimuth), has one sensible placement, and xatlas's packer
  would rescale it by its own texel estimate, at many times the cost of this whole stage.
- `packed`: the cap cut once more along a meridian, from the crown to the rim, so that a
  quarter turn of its front is a second chart, placed beside the back below the first chart's
  rim: the chart is then about ¾ of the turn wide instead of the whole, ~1.7 times the texels,
  up to 87 % of the square on the default shape. Two arrangements, mirror images: the quarter
  U in [¾, 1) beside the back's right side (`right`), or U in [½, ¾) beside its left side
  under the cap's U in [−¼, 0) (`left`).

Near the crown every cut meets the wide triangles of the pole's fan (a decimated crown keeps
few vertices round the pole, and the chart's pole is a whole edge): the chart reaches past a
cut by up to one such triangle, and the layout makes room for that. Which fan triangles a cut
meets depends on the mesh, so `packed` tries both arrangements and cuts a little off the
quarter turns, and keeps the one that fits the largest scale (a few percent of the square).
A LOD chain's levels share one layout, fitted to all of them at once (SPEC §4).

`FlowLayout.place` maps chart points to uv, `locate` back (for a baker).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgen.chart import flow_extent
from hairgen.uv.flow import FlowChart

# The second chart of `packed`, per arrangement: the cap's faces between the cuts at U = a and
# b (the first chart takes the rest, those beyond b moved by a turn to U − 1); the cut at a,
# or at b, moved by these amounts in the search.
NOMINAL_CUTS = {"right": (0.75, np.inf), "left": (0.5, 0.75)}
CUT_STEPS = (-0.04, -0.02, 0.0, 0.02, 0.04)


@dataclass(frozen=True)
class FlowLayout:
    """Where chart points go: (U, s) of the first chart to (x0 + k·W·U, y0 + k·L·(1 − s)), a
    point of the second chart (`packed`) there plus (dx, dy).

    kind "l-shape" | "packed"; k UV units per metre; width W and length L the chart's natural
    size (`flow_extent`), metres. packed: side "right" | "left", cuts (a, b) (see
    NOMINAL_CUTS) and greedy: whether the second chart takes the faces across each cut (else
    the first does), dx, dy UV units, and second_box (U_lo, U_hi, s_lo, s_hi), the second
    chart's extent in chart coordinates.
    """

    kind: str
    k: float
    x0: float
    y0: float
    width: float
    length: float
    side: str = ""
    cuts: tuple[float, float] = (0.0, 0.0)
    greedy: tuple[bool, bool] = (False, False)
    dx: float = 0.0
    dy: float = 0.0
    second_box: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def assign(self, U: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Per face of a chart U (F, 3): (second (F,) bool, the faces of the second chart;
        shift (F,) bool, first-chart faces moved by a turn to U − 1), None for `l-shape`."""
        if self.kind != "packed":
            return None, None
        return _assign(_Ranges(U, None), self.cuts, self.greedy)

    def place(self, U: np.ndarray, s: np.ndarray, second: np.ndarray | None = None
              ) -> np.ndarray:
        """(n, 2) uv of chart points U, s (n,) (first-chart U already moved where its face
        is), `second` (n,) bool those of the second chart."""
        k, x0, y0, width, length = self.k, self.x0, self.y0, self.width, self.length
        uv = np.stack([x0 + k * width * U, y0 + k * length * (1.0 - s)], axis=1)
        if second is not None and second.any():
            uv[second] += (self.dx, self.dy)
        return uv

    def locate(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The inverse of `place`, for a baker: (U, s, second) of texture points uv (n, 2);
        second where the point lies in the second chart's box. U of the first chart may be
        below 0 (`left`: the cap's U − 1)."""
        U1, U2, across = self.locate_x(uv[:, 0])
        s1, s2, along = self.locate_y(uv[:, 1])
        second = across & along
        return np.where(second, U2, U1), np.where(second, s2, s1), second

    # `locate` is separable: U and whether a point lies within the second chart's box across
    # follow from x alone, s and within it along from y alone; a texel grid's n columns and n
    # rows are located once each so (`bake.chart`), with the same values as `locate`'s.
    _EPS = 1e-6  # the charts lie padding texels apart: a hair's breadth past the box's edge
    #              (its corners, rounded to a file's float32) is still the second chart's

    def locate_x(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(U were x in the first chart, U were it in the second, whether that U is within
        the second chart's box) of texture coordinates x (n,)."""
        k, width = self.k, self.width
        U1 = (x - self.x0) / (k * width)
        if self.kind != "packed":
            return U1, U1, np.zeros(len(x), bool)
        u_lo, u_hi = self.second_box[:2]
        U2 = (x - self.dx - self.x0) / (k * width)
        return U1, U2, (U2 >= u_lo - self._EPS) & (U2 <= u_hi + self._EPS)

    def locate_y(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s were y in the first chart, s were it in the second, whether that s is within the
        second chart's box) of texture coordinates y (n,)."""
        k, length = self.k, self.length
        s1 = 1.0 - (y - self.y0) / (k * length)
        if self.kind != "packed":
            return s1, s1, np.zeros(len(y), bool)
        s_lo, s_hi = self.second_box[2:]
        s2 = 1.0 - (y - self.dy - self.y0) / (k * length)
        return s1, s2, (s2 >= s_lo - self._EPS) & (s2 <= s_hi + self._EPS)

    def report(self) -> dict:
        """The manifest's uv.layout, for shader authors: where the strands start and end in V
        (root_v, tip_v) and where U = 0 and 1 fall (u_min, u_max) -- for `packed` in the first
        chart, with the second chart's: its U range (the cuts), uv box and offset (dx, dy) from
        where the first chart's mapping would put it."""
        k, x0, y0, width, length = self.k, self.x0, self.y0, self.width, self.length
        out = {"root_v": y0 + k * length, "tip_v": y0, "u_min": x0, "u_max": x0 + k * width}
        if self.kind != "packed":
            return out
        u_lo, u_hi, s_lo, s_hi = self.second_box
        a, b = self.cuts
        return {**out, "kind": "packed", "side": self.side, "second_chart": {
            "U": [a, 1.0 if b > 1.0 else b], "greedy": list(self.greedy),
            "u_min": x0 + k * width * u_lo + self.dx, "u_max": x0 + k * width * u_hi + self.dx,
            "root_v": y0 + k * length * (1.0 - s_lo) + self.dy,
            "rim_v": y0 + k * length * (1.0 - s_hi) + self.dy, "offset": [self.dx, self.dy]}}

    @classmethod
    def of_report(cls, report: dict, shape) -> "FlowLayout":
        """The layout whose `report()` is `report` (the manifest's uv.layout), for a stage that
        places or locates texels after the uv stage (the baker)."""
        width, length = flow_extent(shape)
        x0, y0 = report["u_min"], report["tip_v"]
        k = (report["u_max"] - x0) / width
        if report.get("kind") != "packed":
            return cls("l-shape", k, x0, y0, width, length)
        second, side = report["second_chart"], report["side"]
        dx, dy = second["offset"]
        a, b = second["U"]
        box = ((second["u_min"] - dx - x0) / (k * width),
               (second["u_max"] - dx - x0) / (k * width),
               1.0 - (second["root_v"] - dy - y0) / (k * length),
               1.0 - (second["rim_v"] - dy - y0) / (k * length))
        return cls("packed", k, x0, y0, width, length, side=side,
                   cuts=(a, np.inf if side == "right" else b), greedy=tuple(second["greedy"]),
                   dx=dx, dy=dy, second_box=box)


def flow_layout(shape, resolution: int, padding: int, U_range=(0.0, 1.0), s_range=(0.0, 1.0)
                ) -> tuple[float, float, float]:
    """(k, x0, y0): the flow chart's uniform scale k (UV units per metre) and where U = 0, s = 1
    lands (x0, y0): a point (U, s) of the chart goes to (x0 + k·W·U, y0 + k·L·(1 − s)).

    The box fitted into [p, 1 − p]² (p = padding/resolution) and centred there is U in [0, 1]
    by s in [0, 1], W x L metres -- widened to U_range / s_range where the chart reaches past
    it. A grid mesh has its cut exactly on the u = 0 column, so its chart is exactly [0, 1]²;
    a decimated mesh has no vertex column there, its faces straddling the cut reach up to one
    face's width past U = 1.
    """
    width, length = flow_extent(shape)
    u_lo, u_hi = min(0.0, U_range[0]), max(1.0, U_range[1])
    s_lo, s_hi = min(0.0, s_range[0]), max(1.0, s_range[1])
    k = (1.0 - 2.0 * padding / resolution) / max(width * (u_hi - u_lo), length * (s_hi - s_lo))
    x0 = 0.5 * (1.0 - k * width * (u_hi + u_lo))
    y0 = 0.5 - k * length * (1.0 - 0.5 * (s_lo + s_hi))
    return k, x0, y0


class _Ranges:
    """Per face of a flow chart: lo, hi (F,) its corners' least and greatest U; s_lo, s_hi
    (F,) the same of s (None where not needed). With s, `front` keeps only the faces reaching
    past U = ½, the rest summed up in `fixed`: the first chart's, unmoved, by every cut."""

    def __init__(self, U: np.ndarray, s: np.ndarray | None):
        self.lo = np.minimum(np.minimum(U[:, 0], U[:, 1]), U[:, 2])
        self.hi = np.maximum(np.maximum(U[:, 0], U[:, 1]), U[:, 2])
        if s is not None:
            self.s_lo = np.minimum(np.minimum(s[:, 0], s[:, 1]), s[:, 2])
            self.s_hi = np.maximum(np.maximum(s[:, 0], s[:, 1]), s[:, 2])

    def front(self) -> tuple["_Ranges", dict]:
        """(the faces reaching past U = ½, the `_extent` entries of the others)."""
        back = self.hi <= 0.5
        fixed = {"U1": (float(self.lo[back].min()), float(self.hi[back].max())),
                 "s1": (float(self.s_lo[back].min()), float(self.s_hi[back].max()))}
        out = _Ranges.__new__(_Ranges)
        for name in ("lo", "hi", "s_lo", "s_hi"):
            setattr(out, name, getattr(self, name)[~back])
        return out, fixed


def _assign(r: _Ranges, cuts: tuple[float, float], greedy: tuple[bool, bool]
            ) -> tuple[np.ndarray, np.ndarray]:
    """(second, shift) (F,) of the faces of `_Ranges` r: between the cuts, a face across one
    going to the second chart where that cut is greedy; beyond b, moved by a turn."""
    a, b = cuts
    second = ((r.hi > a) if greedy[0] else (r.lo >= a)) & \
        ((r.lo < b) if greedy[1] else (r.hi <= b))
    return second, ~second & (r.hi > b)


def fit_layout(shape, cfg, flows: list[FlowChart]) -> FlowLayout:
    """The layout of `cfg.layout` (config.UV) with room for the charts of every mesh in
    `flows` (one mesh, or the levels of a LOD chain), inside `padding` texels of the border at
    `resolution`."""
    width, length = flow_extent(shape)
    if cfg.layout != "packed":
        U_range = (min(float(f.U.min()) for f in flows), max(float(f.U.max()) for f in flows))
        s_range = (min(float(f.s.min()) for f in flows), max(float(f.s.max()) for f in flows))
        k, x0, y0 = flow_layout(shape, cfg.resolution, cfg.padding, U_range, s_range)
        return FlowLayout("l-shape", k, x0, y0, width, length)
    p = cfg.padding / cfg.resolution
    ranges = [_Ranges(f.U, f.s).front() for f in flows]
    best = None
    for side, (a, b) in NOMINAL_CUTS.items():
        for step in CUT_STEPS:
            # right: the second chart's cut at a, b a turn on (no cut); left: at b, with a at
            # the back's side (a further right would widen the first chart)
            cuts = (a + step, b) if side == "right" else (a, b + step)
            for greedy in ((True, True), (True, False), (False, True), (False, False)):
                if side == "right" and not greedy[1]:
                    continue
                extent = _joint([_extent(r, cuts, greedy, side) for r, fixed in ranges]
                                + [fixed for _, fixed in ranges])
                layout = _packed(width, length, p, side, cuts, greedy, extent)
                if best is None or layout.k > best.k:
                    best = layout
    return best


def _extent(r: _Ranges, cuts: tuple[float, float], greedy: tuple[bool, bool], side: str
            ) -> dict:
    """The ranges of U and s each chart of one mesh (its faces' `_Ranges`) reaches with these
    cuts, and rim_s: the largest s of a first-chart face above where the second chart goes
    (reaching right of the back, U > ½, or left of it, U < 0)."""
    second, shift = _assign(r, cuts, greedy)
    first = ~second
    lo, hi = r.lo - shift, r.hi - shift
    above = first & ((hi > 0.5) if side == "right" else (lo < 0.0))

    def span(low, high, rows):  # (least, greatest) over rows; none: an empty span
        return (float(low[rows].min()), float(high[rows].max())) if rows.any() \
            else (np.inf, -np.inf)

    out = {"U1": span(lo, hi, first), "s1": span(r.s_lo, r.s_hi, first),
           "rim_s": (0.0, max(0.0, span(r.s_hi, r.s_hi, above)[1])),
           "U2": span(lo, hi, second), "s2": span(r.s_lo, r.s_hi, second)}
    return out


def _joint(extents: list[dict]) -> dict:
    """The union of several `_extent`s (of meshes, or of parts of one): room for every one."""
    return {key: (min(e[key][0] for e in extents if key in e),
                  max(e[key][1] for e in extents if key in e)) for key in extents[0]}


def _packed(width: float, length: float, p: float, side: str, cuts: tuple[float, float],
            greedy: tuple[bool, bool], extent: dict) -> FlowLayout:
    """The packed layout of one arrangement: the largest k at which the first chart and the
    second, `p` (padding, UV units) beside the back and below the first chart's rim, fit in
    [p, 1 − p]², the box they make centred."""
    (u1_lo, u1_hi), (s1_lo, s1_hi) = extent["U1"], extent["s1"]
    (u2_lo, u2_hi), (s2_lo, s2_hi) = extent["U2"], extent["s2"]
    if u2_lo > u2_hi:  # no face between the cuts (a mesh too coarse): an empty second chart
        u2_lo = u2_hi = cuts[0]
        s2_lo = s2_hi = 0.0
    rim = extent["rim_s"][1]
    s_top = min(s1_lo, 0.0)
    # every extent of the box is a·k + gap: k is the largest with all within `room`
    beside = 0.5 - u1_lo if side == "right" else u1_hi
    spans = [(width * (u1_hi - u1_lo), 0.0), (width * (beside + u2_hi - u2_lo), p),
             (length * (max(s1_hi, 1.0) - s_top), 0.0),
             (length * (rim - s_top + s2_hi - s2_lo), p)]
    room = 1.0 - 2.0 * p
    k = min((room - gap) / a for a, gap in spans if a > 0)
    box_w = max(k * spans[0][0], k * spans[1][0] + p)
    box_h = max(k * spans[2][0], k * spans[3][0] + p)
    kw, kl = k * width, k * length
    if side == "right":
        left = kw * u1_lo  # of the box, from x0 (U = 0 of the first chart)
        dx = kw * (0.5 - u2_lo) + p  # its lowest U beside the back's right side
    else:
        left = min(kw * u1_lo, -p - kw * (u2_hi - u2_lo))
        dx = -kw * u2_hi - p  # its highest U beside the back's left side
    x0 = 0.5 * (1.0 - box_w) - left
    y0 = 0.5 * (1.0 + box_h) - kl * (1.0 - s_top)
    dy = -(kl * (rim - s2_lo) + p)
    return FlowLayout("packed", k, x0, y0, width, length, side, cuts, greedy, dx, dy,
                      (u2_lo, u2_hi, s2_lo, s2_hi))


def pack_flow(flow: FlowChart, shape, cfg, layout: FlowLayout | None = None
               ) -> tuple[np.ndarray, np.ndarray, FlowLayout]:
    """uv (T, 2), uv_faces (F, 3) and the layout: the chart placed by `layout` (else by the one
    `cfg` (config.UV) fits to this chart alone), uniform in scale, inside [p, 1 − p]²."""
    if layout is None:
        layout = fit_layout(shape, cfg, [flow])
    second, shift = layout.assign(flow.U)
    if second is None:
        keys, U = flow.key, flow.U
    else:
        # A UV vertex per (vertex, offset by whole turns, chart): a vertex at the cap's u
        # appears at U = u, u + 1 (a face across the cut, `flow.key`) or u − 1 (moved).
        n = flow.n
        U = flow.U - shift[:, None]
        pole = flow.key >= 2 * n  # per-face pole corners have keys of their own
        wrapped = flow.key % 2
        base = np.where(pole, 3 * n + flow.key, (flow.key // 2) * 3 + 1 + wrapped
                        - shift[:, None])
        keys = base * 2 + second[:, None]
    # UV vertices: one per key in use, numbered by key order, which is deterministic.
    key = keys.ravel()
    order = np.zeros(int(key.max()) + 1, bool)
    order[key] = True
    index = np.cumsum(order) - 1
    uv_faces = index[keys]
    T = int(index[-1]) + 1
    Uv = np.empty(T)
    s = np.empty(T)
    Uv[uv_faces.ravel()] = U.ravel()
    s[uv_faces.ravel()] = flow.s.ravel()
    on_second = None
    if second is not None:
        on_second = np.zeros(T, bool)
        on_second[uv_faces[second].ravel()] = True
    uv = layout.place(Uv, s, on_second)
    np.clip(uv, 0.0, 1.0, out=uv)  # rounding only: the chart lies within [p, 1 − p]
    return uv, uv_faces, layout
