"""Baked maps (SPEC §10): a level's tangent-space normal map and vector displacement map,
computed from the exact displaced surface on the flow chart, not by ray casting.

`maps` is the stage, one call per level; `texture_set` bakes the texture set for engines
(`texset`), one for every level. Beside them:

    surface.py       the full-resolution displaced, welded surface at any (part, u, v): points
                     and normals (a compiled kernel)
    chart.py         texels of the flow chart back to (part, u, v)
    raster.py        the level's triangles rasterised in UV, and the fill past the chart
    tangent.py       the normal map's texels in the level's interpolated tangent frame
    displacement.py  the displacement map's texels: the surface's point minus the level's flat
                     one
    texset/          the texture set for engines: colour, occlusion, root, id and depth
    images.py        8- and 16-bit PNG and OpenEXR
    levels.py        a build's levels baked, two at once, into files and materials

At each texel of the level's chart:

- normal: the surface's normal n* in the level's interpolated tangent frame, the one a glTF
  reader builds from the level's GLB and every other reader derives from its UVs
  (`frames.tangent_frames`: MikkTSpace's TANGENT along +U, B = cross(N, T)·w per vertex along
  +V), 8 or 16 bits (`bits`), green up (OpenGL, glTF's convention) or down
  (`normal_convention: directx`); `tangent.py` says how, and what the report's angles are.
- displacement: X* − P̄, the surface's point minus the level's flat (linearly interpolated)
  point, float32 x, y, z in metres, export frame (SPEC §6).

Texels outside the level's chart take their nearest inside texel's value (`raster.fill_outside`),
so that mipmaps of the chart's edge do not mix in the background. The surface's values at a
texel are the same for every level of one resolution (they depend on the chart only): `Texels`
keeps those computed for one level for the next, and the texture set's values at them
(`Texels(texset=)`).

A map is a name in FILE_TYPES (its file's extension), a texel function beside `tangent.py` and
`displacement.py` (the level's frames, the raster's texels and the surface's values there in,
the texels out) and an encoder in `images.py`; `maps` calls them in turn. The texture set's
maps are `texset.MAPS`, baked by `texture_set` once for every level.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from hairgen.bake.chart import ChartColumns
from hairgen.bake.images import exr_rgb, png_image
from hairgen.bake.displacement import displacement_texels
from hairgen.bake.raster import TEXEL_ID, fill_outside, rasterise
from hairgen.bake.surface import Surface
from hairgen.bake.tangent import empty_texel, normal_texels
from hairgen.bake.texset import MAPS as TEXSET_MAPS, Strands, texset_maps
from hairgen.bake.texset.occlusion import spacing
from hairgen.errors import BuildError
from hairgen.frames import tangent_frames
from hairgen.mesh import Mesh

__all__ = ["FILE_TYPES", "Maps", "Raster", "Strands", "Surface", "Texels", "file_name", "maps",
           "rasterised", "texture_set"]

# map name -> file extension (SPEC §10: `<name>[_LOD<n>]_<map>.<ext>`)
FILE_TYPES = {"normal": "png", "displacement": "exr", **{m: "png" for m in TEXSET_MAPS}}


def file_name(asset: str, map_name: str, level: int | None = None) -> str:
    """`<name>[_LOD<n>]_<map>.<ext>` (SPEC §10); level None: an asset without an LOD chain."""
    lod = "" if level is None else f"_LOD{level}"
    return f"{asset}{lod}_{map_name}.{FILE_TYPES[map_name]}"


# texels located on the chart and computed at a time (`Texels`): their temporaries, some 40
# bytes a texel, stay a few MB at any resolution
BLOCK = 1 << 17


class Texels:
    """The surface at the texel centres of the flow chart at one resolution, export frame,
    computed where first asked for and kept (the levels of an asset share them), a block of
    texels at a time (`block` of them; the values do not depend on it).

    surface: `Surface`; layout: `uv.FlowLayout` (the uv stage's, `FlowLayout.of_report`);
    shape: `config.Shape`; points: keep the points too (a displacement map needs them; a
    normal map only the normals: 24 bytes a texel, 100 MB at 2048², not kept); lattice: keep
    the points and the normals at the occlusion's lattice (`lattice`), where points is False,
    the occlusion having the few other texels it reads computed apart (`surface_at`, the same
    values where `chart.located_alike`); and once no level reads the normals any more
    (`release`), those only."""

    def __init__(self, surface: Surface, layout, shape, resolution: int, points: bool = True,
                 texset: Strands | None = None, lattice: bool = False, block: int = BLOCK):
        self.resolution = n = int(resolution)
        self._surface, self._shape, self._layout = surface, shape, layout
        self._block = int(block)
        self._lock = threading.Lock()  # levels may be baked at once (`levels.bake_levels`)
        self._done = np.zeros(n * n, bool)
        self._points = np.empty((n * n, 3)) if points else None
        self._normals = np.empty((n * n, 3))
        # the texture set's (`texset`): root, id, colour bytes and the depth per texel
        self.texset = texset
        if texset is not None:
            self._texset = {"root": np.empty(n * n, np.uint8), "id": np.empty(n * n, np.uint8),
                            "color": np.empty((n * n, 3), np.uint8), "depth": np.empty(n * n)}
        self.radius_m = shape.radius
        self.texel_m = 1.0 / (layout.k * n)  # the chart's metres per texel (`uv.layout`)
        self._q = spacing(self.texel_m) if lattice and not points else None
        if self._q is not None:
            big = len(range(0, n, self._q))
            self._nodes = (np.empty((big * big, 3)), np.empty((big * big, 3)))

    def at(self, index: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        """(points (n², 3) metres (None: not kept), unit normals (n², 3)) of the surface at
        every texel, export frame, computed at the texels of flat index (m,) (row · n +
        column) where not yet; the rest is unset. Whole arrays, not the m rows: a caller reads
        them through index (a copy of m rows of each would cost as much as the rest of a
        level's normal map). Not after `release`."""
        if self._normals is None:
            raise BuildError("bake: the texels' normals were let go of (Texels.release)")
        with self._lock:
            self._compute(index)
        return self._points, self._normals

    def lattice(self, index: np.ndarray) -> tuple[int, np.ndarray, np.ndarray] | None:
        """(q, points, normals (N², 3), export frame) at the lattice's texels (row and column
        multiples of q = `texset.occlusion.spacing`; N = ⌈n/q⌉, row i·q and column j·q at
        i·N + j), computed at the texels of flat index (m,) where not yet; None without
        `lattice`."""
        with self._lock:
            self._compute(index)
        return None if self._q is None else (self._q, *self._nodes)

    def release(self) -> None:
        """Let go of the normals at every texel but the lattice's, where kept (`lattice`): no
        level reads them any more."""
        with self._lock:
            if self._q is not None:
                self._normals = None

    def surface_at(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(points, unit normals (m, 3), export frame) of the surface at the texels of flat
        index (m,), computed anew (not kept)."""
        points, normals = np.empty((len(index), 3)), np.empty((len(index), 3))

        def block(start, rows, part, key, col, v, s, columns, table):
            self._surface.into(part, col, v, None, np.arange(start, start + len(rows)), points,
                               normals, table=table)

        self._each_block(np.asarray(index), block)
        return points, normals

    def texset_at(self, index: np.ndarray) -> dict[str, np.ndarray | None]:
        """The texture set's arrays (n²,) at every texel, computed at index (as `at`): {"root",
        "id": uint8, "color": (n², 3) uint8, "depth": metres, "points", "normals" (`at`'s;
        None: not kept)}."""
        with self._lock:
            self._compute(index)
        return {**self._texset, "points": self._points, "normals": self._normals}

    def _each_block(self, index: np.ndarray, compute) -> None:
        """compute(start, rows, part, key, col, v, s, columns, table) for each block of
        texels index[start:start + block] (flat ids rows), located on the chart
        (`chart.ChartColumns`: columns; col the column of `table`, the surface's
        `column_table`, of each)."""
        columns = ChartColumns(self._layout, self._shape, self.resolution, index)
        azimuths = columns.azimuths
        # columns of the table: the cap's wrapped azimuths, then the back's own
        table = self._surface.column_table(np.concatenate([np.mod(azimuths, 1.0), azimuths]))
        every = None if columns.alike else columns.strands(index)  # located all at once
        for start in range(0, len(index), self._block):
            end = start + self._block
            rows = index[start:end]
            part, key, v, s = (columns.strands(rows) if every is None else
                               (a[start:end] for a in every))
            col = np.where(part == 0, key, key + len(azimuths))  # key's dtype (TEXEL_ID)
            compute(start, rows, part, key, col, v, s, columns, table)

    def _compute(self, index: np.ndarray) -> None:
        todo = index[~self._done[index]]
        if not len(todo):
            return
        texset, n, q = self.texset is not None, self.resolution, self._q
        depths = self._texset["depth"] if texset else None

        def block(start, rows, part, key, col, v, s, columns, table):
            node = None
            if q is not None:  # the lattice's row of each texel on it, else -1
                r, c = np.divmod(rows, n)
                node = np.where((r % q == 0) & (c % q == 0),
                                (r // q) * len(range(0, n, q)) + c // q, -1)
            if self._normals is not None:
                self._surface.into(part, col, v, None, rows,
                                   self._points if q is None else self._nodes[0],
                                   self._normals, depths=depths, point_rows=node, table=table)
                normals, at = self._normals, rows
            else:  # released: the block's normals and depths into its own rows, then copied
                normals, at = np.empty((len(rows), 3)), np.arange(len(rows))
                block_depths = None if depths is None else np.empty(len(rows))
                self._surface.into(part, col, v, None, at, self._nodes[0], normals,
                                   depths=block_depths, point_rows=node, table=table)
                if depths is not None:
                    depths[rows] = block_depths
            if q is not None:
                on = node >= 0
                self._nodes[1][node[on]] = normals[at[on]]
            if texset:
                t = self._texset
                self.texset.into(part, key, s, columns.azimuths, columns.tips, rows, t["root"],
                                 t["id"], t["color"])

        self._each_block(todo, block)
        self._done[todo] = True


@dataclass(frozen=True)
class Maps:
    """A level's baked maps: files {map name: bytes} (the normal map in the configured
    convention), gltf_normal the normal map in glTF's (OpenGL: the same bytes but for
    `directx`; None without a normal map), and the report."""

    files: dict[str, bytes] = field(repr=False)
    gltf_normal: bytes | None = field(repr=False)
    report: dict


@dataclass(frozen=True)
class Raster:
    """A level's triangles rasterised on the map (`rasterised`): frames
    (`frames.tangent_frames` of the level), index (m,) the texels inside a triangle
    (flat ids, ascending), face (m,) the first triangle holding each, and the seconds it took."""

    frames: dict = field(repr=False)
    index: np.ndarray = field(repr=False)
    face: np.ndarray = field(repr=False)
    seconds: float


def rasterised(level: Mesh, resolution: int) -> Raster:
    """`Raster` of `level` (export frame, flow uv and tangents) at n = resolution: the part of a
    level's bake that needs neither the surface nor another level (a LOD chain's are made
    while the first level's texels are computed, `levels.bake_levels`)."""
    if level.uv is None or level.tangents is None:
        raise BuildError("bake: the level has no flow UVs and tangents to bake on (SPEC §10)")
    start = time.perf_counter()
    frames = tangent_frames(level)
    index, face = rasterise(frames["uv"], frames["corners"], resolution)
    return Raster(frames, index, face, time.perf_counter() - start)


def maps(level: Mesh, texels: Texels, cfg, raster: Raster | None = None, read=None,
         computed=None) -> Maps:
    """Bake `cfg.maps` (`config.Bake`) of one level: `level` in the export frame with the flow
    chart's uv and its tangents (the mesh its GLB is written from), `texels` the surface on
    that chart at the level's resolution (`texels.resolution`); raster: `rasterised(level,
    texels.resolution)` if made already (let go of here once read, where the caller keeps no
    other reference); read(), where given, is called once the level's texels are read, before
    its maps are filled and encoded (the caller lets go of what no other level reads);
    computed(), where given, once the surface is computed at the level's texels.
    The report's seconds count the raster's."""
    start = time.perf_counter()
    n = texels.resolution
    earlier = 0.0 if raster is None else raster.seconds  # the raster's, made before this call
    raster = raster or rasterised(level, n)
    frames, index, face = raster.frames, raster.index, raster.face
    inside = np.zeros((n, n), bool)
    inside.reshape(-1)[index] = True  # a view, which numpy writes through at less cost than .flat
    points_star, normals_star = texels.at(index)
    if computed is not None:
        computed()
    report = {"resolution": n, "texels": int(len(index))}
    normal = displacement = None
    if "normal" in cfg.maps:
        dtype = np.uint8 if cfg.bits == 8 else np.uint16
        normal = np.empty((n * n, 3), dtype)
        if not len(index):
            normal[:] = empty_texel(dtype)
        angles = normal_texels(frames, n, index, face, normals_star, normal)
        report["normal"] = {"convention": cfg.normal_convention, "bits": cfg.bits, **angles}
    if "displacement" in cfg.maps:
        if points_star is None:
            raise BuildError("bake: a displacement map needs the texels' points (Texels(points="
                             "True))")
        displacement = np.zeros((n * n, 3), np.float32)
        report["displacement"] = displacement_texels(frames, n, index, face, points_star,
                                                     displacement)
    # read: the raster and the surface's texels go before the maps are filled and encoded
    del raster, frames, index, face, points_star, normals_star, texels
    if read is not None:
        read()
    files, gltf_normal = {}, None
    if normal is not None:
        image = fill_outside(normal.reshape(n, n, 3), inside)  # every texel outside written
        gltf_normal = png_image(image)
        if cfg.normal_convention == "directx":
            image[:, :, 1] = np.iinfo(dtype).max - image[:, :, 1]
            files["normal"] = png_image(image)
        else:
            files["normal"] = gltf_normal
        del normal, image
    if displacement is not None:
        image = fill_outside(displacement.reshape(n, n, 3), inside)
        files["displacement"] = exr_rgb(image)
    report["seconds"] = round(time.perf_counter() - start + earlier, 4)
    return Maps(files=files, gltf_normal=gltf_normal, report=report)


def texture_set(texels: Texels, covered: np.ndarray, wanted) -> tuple[dict[str, bytes], dict]:
    """The texture set's maps of `wanted` (`texset.MAPS`) ({map: PNG bytes}, report), one for
    every level: on the texels covered (n²,) bool by any level's triangles, `texels` holding
    the surface and the texture set there (`Texels(texset=...)`)."""
    start = time.perf_counter()
    n = texels.resolution
    index = np.flatnonzero(covered).astype(TEXEL_ID)
    files, entries = texset_maps(wanted, texels, index, covered.reshape(n, n), png_image)
    return files, {"resolution": n, "texels": int(len(index)), **entries,
                   "seconds": round(time.perf_counter() - start, 4)}
