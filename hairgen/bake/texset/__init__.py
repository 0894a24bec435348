"""The texture set for engines (SPEC §10): five 8-bit maps on the flow chart, each computed from
the exact displaced surface at the texel (`bake.surface`, `bake.chart`), dilated past the
chart's edge like the normal map (`raster.fill_outside`):

    color      sRGB: the material's colour from root to tip, varied per lock and per strand,
               with fine streaks along the strands                              color.py
    occlusion  linear: ambient occlusion of the displaced surface, horizon-based on the exact
               surface at the chart's texels                                    occlusion.py
    root       linear: 0 at the root to 1 at the tip along each strand's arc length   strand.py
    id         linear: one value per strand of the grooves, from the seed      strand.py
    depth      linear: the displacement along N, (X − P)·N (`bake.surface`), mapped from its
               range [lo, hi] over the level's texels, in metres in the manifest: texel =
               round(255·(d − lo)/(hi − lo))

Every value depends on the texel alone, not on a level's triangles, so one set serves every
level of a LOD chain (SPEC §4: one texture set), `<name>_<map>.png`, baked on the texels inside
any level's triangles (`bake.texture_set`). texels.py computes root, id and colour once per
texel with the surface (`bake.Texels`); occlusion and depth's range are taken over the set's
texels (`texset_maps`).
"""

from __future__ import annotations

import numpy as np

from hairgen.bake.raster import TEXEL_ID, fill_sources
from hairgen.jit import Kernel, prange
from hairgen.bake.texset.occlusion import RADIUS, lattice_occlusion, occlusion_texels
from hairgen.bake.texset.texels import Strands

__all__ = ["MAPS", "Strands", "texset_maps"]

# the texture set's maps, in the order they are baked; each an 8-bit PNG
MAPS = ("color", "occlusion", "root", "id", "depth")
COLOR_SPACES = {"color": "srgb", "occlusion": "linear", "root": "linear", "id": "linear",
                "depth": "linear"}


def _range_kernel(depth, index, out):
    """out[0], out[1] = the least and greatest depth[index[i]]."""
    lo, hi = np.inf, -np.inf
    for i in range(index.shape[0]):
        d = depth[index[i]]
        lo, hi = min(lo, d), max(hi, d)
    out[0], out[1] = lo, hi


def _depth_kernel(depth, index, lo, scale, out):
    """out[index[i]] = round((depth[index[i]] − lo)·scale), a byte."""
    for i in prange(index.shape[0]):
        t = index[i]
        out[t] = np.uint8(np.floor((depth[t] - lo) * scale + 0.5))


_range = Kernel(_range_kernel, nogil=True)
_depth = Kernel(_depth_kernel, parallel=True, nogil=True)


def depth_texels(depth: np.ndarray, index: np.ndarray, out: np.ndarray) -> tuple[float, float]:
    """The depth map's texels (uint8) at flat index (m,) into out (n²,) from the depths (n²,)
    metres: (lo, hi), their range, mapped to 0..255 (round(255·(d − lo)/(hi − lo)))."""
    if not len(index):
        return 0.0, 0.0
    index = np.ascontiguousarray(index, TEXEL_ID)
    bounds = np.empty(2)
    _range(depth, index, bounds)
    lo, hi = float(bounds[0]), float(bounds[1])
    _depth(depth, index, lo, 255.0 / (hi - lo) if hi > lo else 0.0, out)
    return lo, hi


def texset_maps(wanted, texels, index: np.ndarray, inside: np.ndarray, png
                ) -> tuple[dict[str, bytes], dict[str, dict]]:
    """({map: PNG bytes}, {map: report}) of the texture set's maps `wanted`: texels the chart's
    `bake.Texels` (with its texture set), index (m,) the texels of the chart (flat ids),
    inside (n, n) the same as a mask, png the writer (`images.png_image(image, srgb)`)."""
    n = texels.resolution
    values = texels.texset_at(index)
    outside, source = fill_sources(inside)  # one search for every map's fill
    files, report = {}, {}
    for name in (m for m in MAPS if m in wanted):
        entry = {"color_space": COLOR_SPACES[name], "range": [0.0, 1.0]}
        # the texels inside are index's; every other one is written by the fill
        if name in ("color", "root", "id"):
            image = values[name].copy()
        else:
            image = np.empty(n * n, np.uint8)
            if name == "depth":
                lo, hi = depth_texels(values["depth"], index, image)
                entry = {"color_space": "linear", "range_m": [lo, hi]}
            else:
                radius_m, normals = RADIUS * texels.radius_m, values["normals"]
                if values["points"] is not None:
                    occlusion_texels(values["points"], normals, inside, index, radius_m,
                                     texels.texel_m, image)
                else:  # kept at the lattice's texels only (`bake.Texels(lattice=True)`)
                    _, points, normals = texels.lattice(index)
                    lattice_occlusion(points, normals, inside, index, radius_m, texels.texel_m,
                                      image, texels.surface_at)
                entry["radius_m"] = RADIUS * texels.radius_m
        if name == "id":
            entry["strands"] = texels.texset.strands
        image[outside] = image[source]
        files[name] = png(image.reshape(n, n, -1), srgb=name == "color")
        report[name] = entry
    return files, report
