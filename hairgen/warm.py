"""`hairgen warm`: every kernel a build uses compiled, or loaded from numba's disk cache, ahead of
the first build (`install.sh` runs it), by builds in memory."""

from __future__ import annotations

import math

from hairgen import decimate, jit
from hairgen.bake.texset import occlusion
from hairgen.cards import textures as card_textures
from hairgen.head import conform
from hairgen.config import parse_config
from hairgen.pipeline import make


def warm() -> list[str]:
    """Builds in memory (every stage, every format, no preview): one small mesh with strands
    (SPEC §12), a small LOD chain on the packed layout (its two charts' gap) with every baked
    map (SPEC §4, §10: the bake's kernels, and a coarse level's deviation), one with 8-bit
    maps at a resolution per level, and a LOD chain big enough to be decimated in two parts;
    then what so small a chain does not reach (`decimate.warm`, the texture set's occlusion
    lattice: `bake.texset.occlusion.warm`), the head's conform (`head.conform.warm`) and the
    hair cards' rasteriser (`cards.textures.warm`, SPEC §13).
    Returns the folders the kernels are cached in."""
    grid = "sampling: {segments: 32, cap_rings: 8, back_rings: 12}\n"
    # segments s, cap_rings s/4, back_rings s/2: about s² faces, from IN_PARTS_FROM_FACES on,
    # so that the helper's searches, on arrays it unpickled (writable where this process's are
    # a frozen Mesh's, hence `jit.read_only`), are compiled here, not in a build
    s = 8 * math.ceil(math.sqrt(decimate.IN_PARTS_FROM_FACES) / 8) + 8
    in_parts = f"sampling: {{segments: {s}, cap_rings: {s // 4}, back_rings: {s // 2}}}\n"
    for extra in (grid + "decimate: {target_faces: 400}\nstrands: {count: 20, points: 4}\n",
                  grid + "decimate: {lods: [400, 100]}\nuv: {layout: packed}\n"
                  "bake: {resolution: 32, maps: [normal, displacement, color, occlusion, root, "
                  "id, depth]}\n",
                  grid + "decimate: {lods: [400, 100]}\n"
                  "bake: {resolution: [32, 16], bits: 8, maps: [normal]}\n",
                  in_parts + "decimate: {lods: [2000, 500]}\nexport: {formats: [obj]}\n"):
        make(parse_config("name: warm-up\n" + extra, "warm-up"), preview=False)
    decimate.warm()
    conform.warm()
    occlusion.warm()
    card_textures.warm()
    jit.remember_warm()
    return jit.cache_folders()
