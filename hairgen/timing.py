"""What `pipeline.build` keeps track of while the stages run: each stage's seconds and mesh
statistics, a stage that breaks the disk failing the build (`Timer`), and the preview render
that runs beside the stages, in its worker (`PreviewJob`, SPEC §7).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from hairgen import hold
from hairgen.errors import BuildError, HairgenError
from hairgen.mesh import Mesh, disk_words, is_disk, to_export_frame, topology

# The config keys most likely behind a stage that breaks the disk (`Timer.check`).
CHECK_HINTS = {
    "weld": "the displacement folds it where the config check could not see: lower "
            "displacement.alpha, or widen seam.blend",
    "decimate": "decimate.target_faces (or ratio) asks for fewer faces than keep it whole",
    "uv": "try the other uv.method",
}


class Timer:
    """Times stages, records mesh statistics after each and tells the progress callback."""

    def __init__(self, progress):
        self.stages: dict[str, dict] = {}
        self.progress = progress
        self.order: list[str] = []  # the stages in the order they started
        self.running: str | None = None

    def run(self, name: str, fn, *args, seconds: Callable[[], float] | None = None):
        """fn(*args) as stage `name`, timed; seconds(), if given, says afterwards what the stage
        took where that is not the time spent here (the preview, rendered in its worker)."""
        hold.at(name)  # a test's pause at the stage's start, where HAIRGEN_HOLD asks for one
        start = time.perf_counter()
        self.order.append(name)
        self.running = name
        if self.progress:
            self.progress(name, None)
        try:
            out = fn(*args)
        except HairgenError:
            raise
        except Exception as exc:  # a dependency failed: say which stage, keep the cause
            raise BuildError(f"{name} failed: {type(exc).__name__}: {exc}") from exc
        finally:
            self.running = None
        here = time.perf_counter() - start
        self.stages[name] = {"seconds": round(here, 4)}
        if seconds is not None:
            self.stages[name] = {"seconds": round(seconds(), 4), "waited": round(here, 4)}
        if self.progress:
            self.progress(name, self.stages[name]["seconds"])
        return out

    def mark(self) -> int:
        """Where in `order` the stage running now stands, else the next one to start: the
        stages from there on run beside whatever was started now."""
        return len(self.order) - (self.running is not None)

    def check_levels(self, name: str, levels: list[Mesh]) -> None:
        """`check` for a LOD chain: LOD0's statistics as the stage's mesh, every level's under
        `levels`; a level that breaks the disk fails the build."""
        stats = []
        for level in levels:
            self.check(name, level)
            stats.append(self.stages[name]["mesh"])
        self.stages[name]["mesh"] = stats[0]
        self.stages[name].setdefault("levels", [{} for _ in levels])
        for entry, st in zip(self.stages[name]["levels"], stats):
            entry["mesh"] = st

    def check(self, name: str, mesh: Mesh) -> None:
        """Record the mesh statistics after a stage; a stage that breaks the disk fails the build."""
        stats = topology(mesh)
        self.stages[name]["mesh"] = stats
        if not is_disk(stats):
            hint = f"; {CHECK_HINTS[name]}" if name in CHECK_HINTS else ""
            raise BuildError(f"{name}: the hair's surface is no longer one sheet (SPEC §3): "
                             f"{disk_words(stats)}{hint}")


# The most line segments preview_strands.png draws (SPEC §12)
PREVIEW_SEGMENTS = 150_000


class PreviewJob:
    """The preview job of one build (SPEC §7): submitted to the worker once, as soon as the final
    geometry exists (with a baked colour map, SPEC §10, once it and LOD0's UVs do), collected
    after the exports. Its manifest entry says whether preview.png was
    written or skipped (and why); its stage's seconds are the render's own, in the worker, with
    `waited` the time the build then still had to wait for it and `overlapped` the stages that
    ran beside it."""

    def __init__(self, worker, plastic, preview_cfg, timer: Timer, head: Mesh | None = None,
                 color_map: bool = False):
        self.worker, self.plastic, self.cfg, self.timer = worker, plastic, preview_cfg, timer
        # a colour map is baked (SPEC §10): the render waits for it and the UVs it is read by
        self.color_map = color_map
        # the character's head (design frame), shown instead of the mannequin (SPEC §7, §11)
        self.head = None if head is None else to_export_frame(head)
        self.design_head = head
        self.report = {"status": "disabled"}
        self.submitted: int | None = None  # the timer's mark when the render was started

    def submit(self, mesh: Mesh, textured=None) -> None:
        """Start the render of `mesh` (design frame) unless it was started already; where a
        colour map is baked, only that of the mesh with its UVs and `textured`, the plastic
        with the map (`material.with_maps`)."""
        if self.worker is None or self.submitted is not None:
            return
        if self.color_map and textured is None:
            return
        from hairgen.preview import PreviewUnavailable

        self.submitted = self.timer.mark()
        try:
            self.worker.submit(to_export_frame(mesh), textured or self.plastic, self.cfg,
                               head=self.head)
        except PreviewUnavailable as exc:
            self.report = {"status": "skipped", "reason": str(exc)}
            self.worker = None

    def strands(self, mesh: Mesh, curves) -> bytes | None:
        """preview_strands.png (SPEC §12): the strands (`strands.Strands`, design frame) as
        lines in the view and light of `mesh`'s preview (design frame), rendered after the
        shell's (`collect`); None where the preview is disabled or was skipped."""
        if self.worker is None:
            return None
        from hairgen.preview import PreviewUnavailable

        # the first strands, as many as PREVIEW_SEGMENTS allow (a software rasteriser draws
        # lines one by one): the roots' sequence spreads every prefix of it evenly
        counts = np.asarray(curves.counts)
        shown = max(1, min(len(counts), PREVIEW_SEGMENTS // max(1, int(counts.max()) - 1)))
        p = curves.points[: int(counts[:shown].sum())]
        # to the export frame, as `to_export_frame` turns the mesh
        lines = (np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1), counts[:shown])

        def render():
            self.worker.submit(to_export_frame(mesh), self.plastic, self.cfg, head=self.head,
                               curves=lines)
            return self.worker.result()

        try:
            png = self.timer.run("preview strands", render)
        except PreviewUnavailable as exc:
            self.report["strands"] = {"status": "skipped", "reason": str(exc)}
            return None
        self.report["strands"] = {"status": "written", "file": "preview_strands.png",
                                  "strands_shown": int(shown)}
        return png

    def cards(self, mesh: Mesh, cards, rgba, cutoff: float) -> bytes | None:
        """preview_cards.png (SPEC §13): LOD0's cards (`cardset.CardMesh`, design frame) with
        the atlas's "color" image `rgba` (N, N, 4) uint8, alpha-tested at `cutoff`, in the view
        and light of `mesh`'s preview (design frame), rendered in the worker after the shell's
        (`collect`); None where the preview is disabled or was skipped, or there is no EGL
        context for the cards (the reason in the manifest's preview entry)."""
        if self.worker is None:
            return None
        from hairgen.preview import PreviewUnavailable

        def render():
            self.worker.submit_cards(cards, rgba, cutoff, mesh, self.cfg, head=self.design_head,
                                     ambient=self.plastic.ka)
            return self.worker.result()

        try:
            png = self.timer.run("preview cards", render)
        except PreviewUnavailable as exc:
            self.report["cards"] = {"status": "skipped", "reason": str(exc)}
            return None
        if png is None:
            self.report["cards"] = {"status": "skipped",
                                    "reason": "no EGL context for the cards in the worker"}
            return None
        self.report["cards"] = {"status": "written", "file": "preview_cards.png"}
        return png

    def collect(self) -> bytes | None:
        """The PNG, or None where the preview is disabled or was skipped."""
        if self.worker is None:
            return None
        from hairgen.preview import PreviewUnavailable

        overlapped = self.timer.order[self.submitted:]
        try:
            png = self.timer.run("preview", self.worker.result,
                                 seconds=lambda: self.worker.render_seconds)
        except PreviewUnavailable as exc:
            self.report = {"status": "skipped", "reason": str(exc)}
            return None
        self.timer.stages["preview"]["overlapped"] = overlapped
        self.report = {"status": "written", "file": "preview.png",
                       "platform": self.worker.info.get("platform", "in-process")}
        return png
