"""Baked maps (SPEC §10): a level's tangent-space normal map and vector displacement map,
computed from the exact displaced surface on the flow chart, not by ray casting.

`maps` is the stage, one call per level. Beside it:

    surface.py  the full-resolution displaced, welded surface at any (part, u, v): points and
                normals (a compiled kernel)
    chart.py    texels of the flow chart back to (part, u, v)
    raster.py   the level's triangles rasterised in UV, interpolated, and the fill past the chart
    images.py   16-bit PNG and OpenEXR

At each texel of the level's chart:

- normal: the surface's normal n* expressed in the level's interpolated tangent frame, the one
  a glTF reader builds from this module's GLB (`exporters.gltf.tangent_frames`): per vertex
  N, T (TANGENT.xyz, along the strands) and B = cross(N, T)·w, interpolated and each normalised
  per fragment (three.js, the glTF Sample Viewer); the texel is t = M⁻¹n* normalised, M = [T̂
  B̂ N̂], so that normalize(M·t) = n*. Stored as (t + 1)/2 in 16 bits, green up (OpenGL, glTF's
  convention) or down (`normal_convention: directx`). The report gives the angle between n*
  and the normal decoded from the stored texel, in that frame and in MikkTSpace's per-fragment
  one (B = w·cross(N̄, T̄) of the interpolated, unnormalised N̄ and T̄: Unreal, Blender).
- displacement: X* − P̄, the surface's point minus the level's flat (linearly interpolated)
  point, float32 x, y, z in metres, export frame (SPEC §6).

Texels outside the level's chart take their nearest inside texel's value (`raster.fill_outside`),
so that mipmaps of the chart's edge do not mix in the background. The surface's values at a
texel are the same for every level (they depend on the chart only): `Texels` keeps those
computed for one level for the next.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hairgen.bake.chart import Layout, strand_point, texel_columns, texel_rows
from hairgen.bake.images import exr_rgb, png16
from hairgen.bake.raster import fill_outside, interpolate, rasterise
from hairgen.bake.surface import Surface
from hairgen.errors import BuildError
from hairgen.mesh import Mesh

__all__ = ["FILE_TYPES", "Layout", "Maps", "Surface", "Texels", "file_name", "maps"]

# map name -> file extension (SPEC §10: `<name>[_LOD<n>]_<map>.<ext>`)
FILE_TYPES = {"normal": "png", "displacement": "exr"}


def file_name(asset: str, map_name: str, level: int | None = None) -> str:
    """`<name>[_LOD<n>]_<map>.<ext>` (SPEC §10); level None: an asset without an LOD chain."""
    lod = "" if level is None else f"_LOD{level}"
    return f"{asset}{lod}_{map_name}.{FILE_TYPES[map_name]}"


class Texels:
    """The surface at the texel centres of the flow chart at one resolution, export frame,
    computed where first asked for and kept (the levels of an asset share them).

    surface: `Surface`; layout: `chart.Layout`; shape: `config.Shape`."""

    def __init__(self, surface: Surface, layout: Layout, shape, resolution: int):
        self.resolution = n = int(resolution)
        self._surface, self._shape = surface, shape
        self._u = texel_columns(layout, shape, n)       # per column
        self._s = np.clip(texel_rows(layout, n), 0.0, 1.0)  # per row
        self._done = np.zeros(n * n, bool)
        self._points = np.empty((n * n, 3))
        self._normals = np.empty((n * n, 3))

    def at(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(points (m, 3) metres, unit normals (m, 3)) of the surface at the texels of flat
        index (m,) (row · n + column), export frame."""
        todo = index[~self._done[index]]
        if len(todo):
            n = self.resolution
            rows, cols = np.divmod(todo, n)
            u = self._u[cols]
            part, v = strand_point(self._shape, u, self._s[rows])
            cap = part == 0
            # columns of the table: the cap's wrapped azimuth, then the back's own
            table = np.concatenate([np.mod(self._u, 1.0), self._u])
            col = cols + np.where(cap, 0, n)
            p, normal = self._surface.at_columns(part, col, v, table)
            self._points[todo] = _export(p)
            self._normals[todo] = _export(normal)
            self._done[todo] = True
        return self._points[index], self._normals[index]


def _export(a: np.ndarray) -> np.ndarray:
    """Design frame -> export frame, (x, y, z) -> (x, z, −y) (SPEC §6, `mesh.to_export_frame`)."""
    return np.stack([a[:, 0], a[:, 2], -a[:, 1]], axis=1)


@dataclass(frozen=True)
class Maps:
    """A level's baked maps: files {map name: bytes} (the normal map in the configured
    convention), gltf_normal the normal map in glTF's (OpenGL: the same bytes but for
    `directx`; None without a normal map), and the report."""

    files: dict[str, bytes] = field(repr=False)
    gltf_normal: bytes | None = field(repr=False)
    report: dict


def maps(level: Mesh, texels: Texels, cfg) -> Maps:
    """Bake `cfg.maps` (`config.Bake`) of one level: `level` in the export frame with the flow
    chart's uv and its tangents (the mesh its GLB is written from), `texels` the surface on
    that chart at cfg.resolution."""
    from hairgen.exporters.gltf import tangent_frames

    if level.uv is None or level.tangents is None:
        raise BuildError("bake: the level has no flow UVs and tangents to bake on (SPEC §10)")
    start = time.perf_counter()
    n = texels.resolution
    frames = tangent_frames(level)
    corners = frames["corners"]
    face, weights = rasterise(frames["uv"], corners, n)
    inside = face.ravel() >= 0
    index = np.flatnonzero(inside)
    face, weights = face.ravel()[index], weights.reshape(-1, 3)[index]
    target, normal_star = texels.at(index)
    report = {"resolution": n, "texels": int(len(index))}
    files, gltf_normal = {}, None
    if "normal" in cfg.maps:
        texel, angles = _tangent_space(frames, corners, face, weights, normal_star)
        encoded = _quantise(texel)
        image = np.zeros((n * n, 3), np.uint16)
        image[:] = _quantise(np.array([[0.0, 0.0, 1.0]]))
        image[index] = encoded
        image = fill_outside(image.reshape(n, n, 3), inside.reshape(n, n))
        gltf_normal = png16(image)
        if cfg.normal_convention == "directx":
            image = image.copy()
            image[:, :, 1] = 65535 - image[:, :, 1]
            files["normal"] = png16(image)
        else:
            files["normal"] = gltf_normal
        report["normal"] = {"convention": cfg.normal_convention, **angles}
    if "displacement" in cfg.maps:
        flat = interpolate(frames["points"], corners, face, weights)
        offset = target - flat
        image = np.zeros((n * n, 3), np.float32)
        image[index] = offset
        image = fill_outside(image.reshape(n, n, 3), inside.reshape(n, n))
        files["displacement"] = exr_rgb(image)
        length = np.sqrt(np.einsum("ij,ij->i", offset, offset))
        report["displacement"] = {"max_m": float(length.max()),
                                  "rms_m": float(np.sqrt(np.mean(length**2)))}
    report["seconds"] = round(time.perf_counter() - start, 4)
    return Maps(files=files, gltf_normal=gltf_normal, report=report)


def _unit(a: np.ndarray) -> np.ndarray:
    length = np.sqrt(np.einsum("ij,ij->i", a, a))
    return a / np.where(length > 0, length, 1.0)[:, None]


def _tangent_space(frames, corners, face, weights, normal_star):
    """(t (m, 3) unit tangent-space normals, the report's angles) at the texels of face (m,)
    with barycentric weights (m, 3): see the module docstring."""
    n_v, t_v = frames["normals"], frames["tangents"]
    b_v = np.cross(n_v, t_v[:, :3]) * t_v[:, 3:]           # glTF: per vertex, interpolated
    n_bar = interpolate(n_v, corners, face, weights)
    t_bar = interpolate(t_v[:, :3], corners, face, weights)
    b_bar = interpolate(b_v, corners, face, weights)
    w = np.where(interpolate(t_v[:, 3:], corners, face, weights)[:, 0] < 0, -1.0, 1.0)
    m = np.stack([_unit(t_bar), _unit(b_bar), _unit(n_bar)], axis=2)  # columns T̂, B̂, N̂
    texel = _unit(np.linalg.solve(m, normal_star[:, :, None])[:, :, 0])
    stored = _dequantise(_quantise(texel))

    def angle(decoded):
        cos = np.einsum("ij,ij->i", _unit(decoded), normal_star)
        return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))

    gltf = angle(np.einsum("ijk,ik->ij", m, stored))
    # MikkTSpace's per-fragment bitangent, of the interpolated, unnormalised N̄ and T̄
    b_frag = w[:, None] * np.cross(n_bar, t_bar)
    mikk = angle(stored[:, :1] * t_bar + stored[:, 1:2] * b_frag + stored[:, 2:] * n_bar)
    return texel, {
        "max_angle_deg": float(gltf.max()), "mean_angle_deg": float(gltf.mean()),
        "per_fragment_max_angle_deg": float(mikk.max()),
        "per_fragment_mean_angle_deg": float(mikk.mean()),
        "min_z": float(texel[:, 2].min())}


def _quantise(t: np.ndarray) -> np.ndarray:
    """Unit vectors (m, 3) in [−1, 1] -> 16-bit texels: round((t + 1)/2 · 65535)."""
    return np.rint((np.clip(t, -1.0, 1.0) + 1.0) * 32767.5).astype(np.uint16)


def _dequantise(q: np.ndarray) -> np.ndarray:
    """16-bit texels -> [−1, 1], as a reader does: q/65535·2 − 1."""
    return q.astype(np.float64) / 65535.0 * 2.0 - 1.0
