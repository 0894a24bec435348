"""The stages of one asset in order, from the sampled surfaces to its files in memory."""

from __future__ import annotations

import time

from hairgen import heap
from hairgen.mesh import Mesh, to_export_frame
from hairgen.pipeline.files import Built, encode_files
from hairgen.pipeline.values import Made, stage_rng
from hairgen.timing import PreviewJob, Timer
from hairgen.version import __version__


def run_stages(cfg, timer: Timer, worker, started: float, parallel: bool, character=None,
               crate=None) -> Made:
    """The stages of `cfg` in order (SPEC §1-§7, §10-§13), timed by `timer`, the preview
    rendered by `worker` (None: none): the asset in memory (`make`'s, which starts them)."""
    from hairgen import displace, surfaces, weld
    from hairgen.exporters import manifest
    from hairgen.material import plastic as plastic_of

    seed = cfg.seed
    shape = cfg.shape
    if character is not None:
        from hairgen.head import fitted_shape

        shape = fitted_shape(cfg.shape, character.fit)

    grid = timer.run("sample", surfaces.sample, shape, cfg.sampling)
    if character is not None:  # SPEC §11: pushed off the head before it is displaced
        from hairgen.head.conform import conformed_grid

        grid = timer.run("conform", conformed_grid, grid, character.lift)
    field_ = timer.run("displace", displace.displace, grid, cfg.displacement,
                       stage_rng(seed, "displace"))
    mesh, weld_report = timer.run("weld", weld.weld, grid, field_, cfg.seam)
    del grid, field_
    timer.check("weld", mesh)
    grown = strands_report = None
    if cfg.strands.count:
        # SPEC §12: grown through the hair of the full-resolution shell and measured against it
        from hairgen.strands import grow_strands
        from hairgen.strands.checks import measure as measure_strands

        head = None if character is None else (character.fit.vertices,
                                                character.fit.head.faces)
        grown = timer.run("strands", grow_strands, cfg, shape, seed,
                          None if character is None else character.lift, head)
        strands_report = timer.run("strands check", measure_strands, grown, mesh, cfg.strands,
                                   cfg.sampling, head)
    cards = None
    if cfg.cards is not None:  # SPEC §13: from the strands, in the full-resolution shell
        from hairgen.cards import make_cards

        cards = timer.run("cards", make_cards, cfg, grown, mesh, shape, seed, head)
    if grown is not None:
        # the strands' and cards' temporaries, freed, go back to the system before the
        # decimation's helper and the preview worker reach their peaks beside this process
        heap.trim()
    full_size = {"vertices": len(mesh.vertices), "faces": len(mesh.faces)}

    plastic = plastic_of(cfg.material)
    preview = PreviewJob(worker, plastic, cfg.preview, timer,
                         head=None if character is None else
                         Mesh(vertices=character.fit.vertices, faces=character.fit.head.faces),
                         color_map="color" in cfg.bake.maps)

    decimate_report = {"method": "none"}
    levels = None  # a LOD chain's meshes, LOD0 first (SPEC §4); None: one mesh
    if cfg.decimate.lods is not None:
        from hairgen import decimate

        # each level its own stream, LOD0 the one a single mesh would have
        rngs = [stage_rng(seed, f"decimate LOD{k}" if k else "decimate")
                for k in range(len(cfg.decimate.lods))]
        levels, decimate_report = timer.run("decimate", decimate.chain, mesh, cfg.decimate,
                                            shape, rngs, preview.submit, parallel)
        timer.check_levels("decimate", levels)
        mesh = levels[0]
    elif cfg.decimate.method != "none":
        from hairgen import decimate

        def decimate_stage(mesh, rng):
            # The preview needs only the final positions, faces and normals: it renders them
            # beside the rest of the decimation (the transfer and the deviation report), the
            # UV and the exports.
            geometry, simplified = decimate.simplify(mesh, cfg.decimate, rng,
                                                     parallel=parallel)
            preview.submit(geometry)
            return decimate.finish(simplified, shape, rng)

        mesh, decimate_report = timer.run("decimate", decimate_stage, mesh,
                                          stage_rng(seed, "decimate"))
        timer.check("decimate", mesh)
    preview.submit(mesh)  # where decimation did not

    uv_report = {"method": "none"}
    if cfg.uv.method != "none":
        from hairgen import uv

        if levels is not None:
            levels, uv_report = timer.run("uv", uv.unwrap_levels, levels, cfg.uv, shape)
            timer.check_levels("uv", levels)
            mesh = levels[0]
        else:
            mesh, uv_report = timer.run("uv", uv.unwrap, mesh, cfg.uv, shape)
            timer.check("uv", mesh)

    # every level in the export frame (SPEC §6), LOD0 first; one, named without _LOD, where
    # there is no LOD chain
    designed = levels if levels is not None else [mesh]
    exported = [to_export_frame(m) for m in designed]

    head_report = None
    if character is not None:
        from hairgen.head.measure import check_guarantees, measure_levels

        head_report = timer.run("measure", measure_levels, designed, character.fit.vertices,
                                character.fit.head.faces, character.fit.distance)
        check_guarantees(head_report, cfg.head.clearance)

    bake_report, baked, textured = None, [], [plastic] * len(exported)
    if cfg.bake.maps:
        from hairgen.bake.levels import bake_levels

        built = cfg if character is None else cfg.model_copy(update={"shape": shape})
        baked, textured, bake_report = timer.run("bake", bake_levels, built, exported,
                                                 uv_report, plastic, levels is not None,
                                                 stage_rng(seed, "displace"),
                                                 None if character is None else character.lift)
        preview.submit(designed[0], textured[0])  # with its colour map, where one is baked
        # the maps' temporaries, freed, go back to the system before the preview worker
        # renders with the colour map and the exports are encoded
        heap.trim()

    curves = None
    if grown is not None:
        from hairgen.strands import place_st

        curves = place_st(grown.strands, uv_report, shape)
    del grown

    from hairgen.config import config_sha256

    # the USD interface's assetInfo version and its thumbnail, where a preview is on its way
    usd_asset = {"version": f"{__version__}+sha256.{config_sha256(cfg)}",
                 "thumbnail": "./preview.png" if preview.worker is not None
                 and cfg.export.usd_format != "usdz" else None,
                 **({} if crate is None else {"crate": crate})}

    cards_report = card_files = None
    if cards is not None:
        from hairgen.pipeline.cards import card_outputs

        cards, card_files, cards_report = timer.run(
            "cards check", card_outputs, cfg, cards, uv_report, shape, designed[0], plastic,
            None if character is None else (character.fit.vertices, character.fit.head.faces))
        baked = [*baked, card_files]
    built = Built(cfg=cfg, designed=designed, exported=exported, textured=textured, baked=baked,
                  chain=levels is not None, character=character, curves=curves,
                  cards=None if cards is None else (cards.meshes, cards.material))
    files = timer.run("export", encode_files, built, cfg.export.formats, usd_asset)
    # the encoders' temporaries, freed, go back to the system before the previews' renders
    heap.trim()
    png = preview.collect()
    if png is None and usd_asset["thumbnail"] is not None and "usd" in cfg.export.formats:
        # the preview was skipped: no thumbnail names a file the folder does not hold
        files.update(encode_files(built, ("usd",), {**usd_asset, "thumbnail": None}))
    if png is not None:
        files["preview.png"] = png
        if curves is not None:
            strands_png = preview.strands(mesh, curves)
            if strands_png is not None:
                files["preview_strands.png"] = strands_png
        if cards is not None:
            cards_png = preview.cards(mesh, cards.meshes[0], cards.rgba, cfg.cards.alpha.cutoff)
            if cards_png is not None:
                files["preview_cards.png"] = cards_png

    reports = {"weld": weld_report, "decimate": decimate_report, "uv": uv_report,
               **({"bake": bake_report} if bake_report is not None else {})}
    if character is not None:
        reports["head"] = manifest.head_section(character, cfg.head, head_report)
    if strands_report is not None:
        reports["strands"] = strands_report
    if cards_report is not None:
        reports["cards"] = cards_report
    doc = manifest.document(cfg, __version__, timer.stages, reports, preview.report, full_size,
                            files, round(time.perf_counter() - started, 4), levels)
    return Made(name=cfg.name, manifest=doc, files=files, mesh=mesh, started=started,
                levels=levels)
