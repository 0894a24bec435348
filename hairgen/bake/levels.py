"""The bake of a build's levels (SPEC §10): each level's maps, its material referencing them,
and the report, with the surface evaluated once per texel for all the levels of one resolution
(`bake.Texels`; `bake.resolution` a list gives each level its own); and the texture set for
engines (`bake.texset`), one for every level: its maps depend on the texel alone, and are baked
at LOD0's resolution (a list's first entry) on the texels inside any level's triangles, every
level rasterised at that resolution for it (a level of another resolution a second time)."""

from __future__ import annotations

import threading
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from hairgen import heap
from hairgen.bake import (FILE_TYPES, Strands, Surface, Texels, file_name, maps, rasterised,
                          texture_set)
from hairgen.bake.chart import located_alike
from hairgen.bake.raster import covering
from hairgen.material import Texture, with_maps
from hairgen.mesh import Mesh
from hairgen.uv.layout import FlowLayout


def bake_levels(cfg, levels: list[Mesh], uv_report: dict, plastic, chain: bool,
                rng: np.random.Generator, lift=None) -> tuple[list[dict], list, dict]:
    """Each level's maps ({file name: bytes} per level; the texture set's in LOD0's), each
    level's material with them and the texture set's colour and occlusion maps referenced
    (`material.with_maps`), and the report (per level, by its files' names).

    cfg: the build's `config.Config`; levels: export frame, with the flow chart, LOD0 first;
    uv_report: the UV stage's (its `layout`); chain: they are a LOD chain's (files named
    `_LOD<n>`; else one level, named without); rng: the displace stage's generator, from which
    the surface draws its noise as the displace stage did; lift: the head's conform
    (`head.conform.Lift`), None without a head."""
    surface = Surface(cfg.shape, cfg.displacement, cfg.seam, cfg.sampling, rng, lift)
    layout = FlowLayout.of_report(uv_report["layout"], cfg.shape)
    maps_wanted = set(cfg.bake.maps)
    sizes = [cfg.bake.resolution_of(i) for i in range(len(levels))]
    texset = (Strands(cfg.material, cfg.displacement.locks, cfg.seed)
              if maps_wanted & set(FILE_TYPES) - {"normal", "displacement"} else None)
    at = sizes[0]  # the texture set's resolution: LOD0's, its texels shared with LOD0's maps
    # a displacement map reads the points at every texel, the occlusion at its lattice's (and
    # the few others it reads computed apart, where that gives the same values)
    lattice = ("occlusion" in maps_wanted and "displacement" not in maps_wanted
               and located_alike(cfg.shape))
    texels = {n: Texels(surface, layout, cfg.shape, n, texset=texset if n == at else None,
                        points=bool(maps_wanted & ({"displacement", "occlusion"} if n == at
                                                   else {"displacement"})) and not lattice,
                        lattice=lattice and n == at)
              for n in dict.fromkeys(sizes)}

    # the texels inside any level's triangles: the texture set's chart (one set for all levels)
    covered = np.zeros(at ** 2, bool) if texset is not None else None
    # the levels yet to read each resolution's texels: once none is, the texture set's keep
    # what it reads (`Texels.release`), the others go
    readers, lock = Counter(sizes), threading.Lock()

    def read(n: int) -> None:
        with lock:
            readers[n] -= 1
            if readers[n]:
                return
            if n == at:
                texels[n].release()
            else:
                del texels[n]

    # the texture set waits for every level's triangles marked in `covered` and for LOD0's
    # texels computed (it reads them); then it runs beside the rest of the levels' bakes. A
    # level that fails sets its events too, so that the texture set gives up rather than wait
    marked = [threading.Event() for _ in levels]
    computed, failed = threading.Event(), threading.Event()

    def shared_set():
        for event in (*marked, computed):
            event.wait()
        return None if failed.is_set() else texture_set(texels[at], covered, cfg.bake.maps)

    def one(i: int, level: Mesh, held: list | None = None):
        try:
            return level_maps(i, level, held)
        except BaseException:
            failed.set()
            raise
        finally:
            marked[i].set()
            if i == 0:
                computed.set()

    def level_maps(i: int, level: Mesh, held: list | None):
        lod = i if chain else None
        # the level's raster, made ahead (held: [its future]), let go of once used: a LOD
        # chain's three would otherwise stay till the last level is baked
        raster = held.pop().result() if held else rasterised(level, sizes[i])
        if covered is not None:
            # only ever set: the levels' threads agree
            covered[raster.index if sizes[i] == at else
                    covering(raster.frames["uv"], raster.frames["corners"], at)] = True
        marked[i].set()
        # handed over: maps lets go of the raster, and of the texels no other level reads,
        # before it fills and encodes the maps
        rasters = [raster]
        del raster
        made = maps(level, texels[sizes[i]], cfg.bake, rasters.pop(), lambda: read(sizes[i]),
                    computed.set if i == 0 else None)
        # the level's temporaries, freed, go back to the system before the next level's
        heap.trim()
        names = {m: file_name(cfg.name, m, lod) for m in made.files}
        refs = {}
        if "normal" in made.files:
            refs["normal"] = Texture(names["normal"], made.files["normal"],
                                     green_down=cfg.bake.normal_convention == "directx",
                                     gltf_data=made.gltf_normal)
        if "displacement" in made.files:
            refs["displacement"] = Texture(names["displacement"], made.files["displacement"])
        report = {"files": sorted(names.values()), **made.report}
        return {names[m]: data for m, data in made.files.items()}, refs, report

    # Two levels at once: much of a level's bake runs on one core (the raster, the fill, numpy
    # between the kernels) while the parallel kernels take turns (`jit.parallel_launch`). The
    # later levels are rasterised while the first level's texels are located on the chart and
    # the surface is computed there (for every level of its resolution; a level of another
    # resolution computes its own); each then waits only for its own raster,
    # which was taken up before it (the queue is first in, first out). The texture set is
    # taken up last: by then every task it waits for is running or done, and it fills the
    # core the later levels leave while LOD0's normals are still being made. The bytes do not
    # depend on it.
    if len(levels) == 1:
        done = [one(0, levels[0])]
        baked_set = shared_set() if covered is not None else None
    else:
        with ThreadPoolExecutor(max_workers=2, thread_name_prefix="hairgen-bake") as pool:
            first = pool.submit(one, 0, levels[0])
            held = [[pool.submit(rasterised, level, n)]
                    for level, n in zip(levels[1:], sizes[1:])]
            rest = [pool.submit(one, i, level, h)
                    for i, (level, h) in enumerate(zip(levels[1:], held), 1)]
            del held
            later = pool.submit(shared_set) if covered is not None else None
            done = [first.result()] + [f.result() for f in rest]
            baked_set = None if later is None else later.result()
    files = [d[0] for d in done]
    reports = {(f"LOD{i}" if chain else "level"): d[2] for i, d in enumerate(done)}
    shared = {}  # the texture set's maps every level's material references
    if baked_set is not None:
        made, report = baked_set
        names = {m: file_name(cfg.name, m) for m in made}
        files[0].update({names[m]: data for m, data in made.items()})
        reports["texture_set"] = {"files": sorted(names.values()), **report}
        shared = {m: Texture(names[m], made[m]) for m in ("color", "occlusion") if m in made}
    materials = [with_maps(plastic, **d[1], **shared) for d in done]
    return files, materials, reports
