"""`PreviewWorker`: pyrender in a child process of its own, imported while the geometry is built.

The child is the program `python -m hairgen.preview.child`, started and talked to as every
child of hairgen's is (`hairgen.processes`); a fresh program inherits none of this process's
threads (numba's pool) or GL state, which is why the worker is never forked.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from functools import partial
from types import SimpleNamespace

import numpy as np

from hairgen.errors import BuildError, HairgenError, PreviewUnavailable
from hairgen.mesh import Mesh
from hairgen.preview.renderer import head_of, mesh_arrays, render, size_view
from hairgen.processes import Child, module_argv


class PreviewWorker:
    """A child process that imports pyrender and makes its GL context at once, then renders.

    Start it when the build starts; `render` blocks only for what is left of the import, the
    render and the PNG encoding. The child runs at nice 10 and its stderr goes to a temporary
    file (the last line of it goes into the reason it failed), so it never writes to the user's
    terminal.

    Never hangs the build: waiting for the worker is bounded by `start_timeout` (import and
    context) and `render_timeout`; a worker that dies, stalls or cannot make a context gives
    PreviewUnavailable with the reason; an exception inside rendering gives BuildError. Where no
    child process can be started at all it renders in this process instead, as `render` does.

        with PreviewWorker(preview_cfg) as worker:  # at launch
            ...  # build the geometry
            png = worker.render(mesh, plastic, preview_cfg)
    """

    def __init__(self, preview_cfg=None, *, start_timeout: float = 60.0,
                 render_timeout: float = 120.0, threads: int | None = None):
        self._warm = None if preview_cfg is None else size_view(preview_cfg)[:2]
        self._threads = threads  # Mesa llvmpipe's render threads (None: one per core)
        self.start_timeout = start_timeout
        self.render_timeout = render_timeout
        self._process: Child | None = None
        self._failure: HairgenError | None = None
        self.inline: str | None = None  # why it renders in this process, where it does
        self.info: dict = {}  # the worker's ready message: platform, import and warm-up seconds
        self._pending = None  # what `result()` collects after `submit()`
        self._jobs = 0  # jobs sent from this process: with its pid, the tag of the next
        self._sender: threading.Thread | None = None  # the thread writing the last job
        # How long the last render took where it ran, from its job to its PNG (the preview's
        # own cost; `result()` may wait less, or longer, for it).
        self.render_seconds: float | None = None

    def start(self) -> "PreviewWorker":
        """Start the worker (returns at once; the import runs in the background)."""
        if self._process is not None or self._failure is not None or self.inline:
            return self
        self.info = {}
        if not sys.executable:  # an embedded Python that does not know its interpreter
            self.inline = "no Python executable to start the preview worker with"
            return self
        # No thread of ours outlives a call: the child's answers are read when they are
        # collected, so that this process may still fork (decimation's helper, `may_fork`).
        env = None if self._threads is None else {"LP_NUM_THREADS": str(self._threads)}
        try:
            self._process = Child(module_argv("hairgen.preview.child", *(self._warm or ())),
                                  env=env)
        except OSError as exc:  # no process to be had (limits, no executable): render here
            self.inline = f"cannot start the preview worker: {exc}"
            return self
        self._sender = None
        return self

    @property
    def pid(self) -> int | None:
        """The worker's process id (None: not started, or rendering in this process)."""
        return None if self._process is None else self._process.pid

    def alive(self) -> bool:
        """Whether the worker is started and has not failed or ended (as far as is known)."""
        return (self._failure is None and not self.inline and self._process is not None
                and self._process.alive())

    def ready(self, timeout: float | None = None) -> bool:
        """Whether the worker has imported pyrender and made its context: its ready message
        read, waiting for it at most `timeout` seconds (None: start_timeout; 0: not at all).
        Raises PreviewUnavailable where it cannot (its failure kept, as `result` would)."""
        if self.info or self.inline:
            return True
        if self._failure is not None:
            raise self._failure
        if self._process is None:
            self.start()
            if self.inline:
                return True
        wait = self.start_timeout if timeout is None else timeout
        if not self._process.conn.poll(wait):
            return False
        self.info = self._check(self._receive(0.0, "while importing pyrender"))
        return True

    def warm(self, preview_cfg) -> None:
        """Have the worker make the renderer of `preview_cfg`'s size and compile its shader as
        soon as pyrender is imported, ahead of the first render: for a worker started before
        the config was read (`hairgen build` starts it first thing, without a size). No answer
        is waited for; a failure shows in the render that follows."""
        if self.inline or self._failure is not None:
            return
        if self._process is None:
            self.start()
            if self.inline:
                return
        width, height, _ = size_view(preview_cfg)
        try:
            self._process.send(("warm", self._next_tag(), width, height))
        except (OSError, ValueError):  # gone: the render that follows says why
            pass

    def ping(self, timeout: float) -> None:
        """Make sure the worker answers: a round trip, within `timeout` seconds after whatever
        it is still doing. For a worker another process used before (`hairgen serve` lends one
        to its builds), which may have been killed in the middle of a job. Raises
        PreviewUnavailable (the worker stopped) where it does not answer."""
        if self.inline:
            return
        if self._failure is not None:
            raise self._failure
        if self._process is None:
            raise PreviewUnavailable("the preview worker is not running")
        if not self.info and not self.ready(timeout):  # its ready message first, not skipped
            raise self._fail(PreviewUnavailable(
                f"the preview worker gave no answer within {timeout:g} s while importing "
                "pyrender"))
        tag = self._next_tag()
        try:
            self._process.send(("ping", tag))
        except (OSError, ValueError):
            raise self._died("when pinged") from None
        self._answer(tag, timeout, "when pinged")

    def _died(self, when: str) -> PreviewUnavailable:
        """The worker's end as a reason; the worker is gone afterwards."""
        how = self._process.ending(timeout=1.0)
        last = self._process.last_line() if how != "stopped answering" else ""
        return self._fail(PreviewUnavailable(
            f"the preview worker {how} {when}" + (f": {last}" if last else "")))

    def _fail(self, exc: HairgenError) -> HairgenError:
        """Remember why the worker is unusable (later calls raise the same), and stop it."""
        self._failure = exc
        self._kill()
        return exc

    def _receive(self, timeout: float, when: str):
        """The worker's next answer, waiting at most `timeout` seconds for it to begin."""
        try:
            return self._process.receive(timeout)
        except TimeoutError:
            raise self._fail(PreviewUnavailable(
                f"the preview worker gave no answer within {timeout:g} s {when}")) from None
        except Exception:  # EOFError at its end; anything else is as bad: the worker is unusable
            raise self._died(when) from None

    def _check(self, answer) -> object:
        """The payload of an answer; the errors it carries raised."""
        kind, payload = answer[:2]
        if kind == "unavailable":
            raise self._fail(PreviewUnavailable(payload))
        if kind == "error":
            raise self._fail(BuildError(f"preview failed in the worker: {payload}"))
        return payload

    def render(self, mesh: Mesh, plastic, preview_cfg, head: Mesh | None = None) -> bytes:
        """PNG bytes as `render(mesh, plastic, preview_cfg, head)` gives them, made in the
        worker."""
        self.submit(mesh, plastic, preview_cfg, head)
        return self.result()

    def submit(self, mesh: Mesh, plastic, preview_cfg, head: Mesh | None = None,
               curves=None) -> None:
        """Send a render to the worker and return at once; `result()` collects the PNG.
        head: the character's head (export frame), shown instead of the mannequin; curves:
        (points, counts) of strands, drawn instead of the shell (`render`).

        The pipeline submits as soon as the final geometry exists and collects after the
        exports, so the render runs on the second core beside the rest of the build.
        """
        if self._failure is not None:
            raise self._failure
        if self._process is None:
            self.start()
        if self.inline:
            self._pending = partial(render, mesh, plastic, preview_cfg, head, curves)
            return
        width, height, view = size_view(preview_cfg)
        shell = None if curves is not None else plastic  # lines have no texcoords
        vertices, faces, normals, texcoords = mesh_arrays(mesh, shell)
        tag = self._next_tag()
        self._send(("render", tag, np.asarray(vertices), np.asarray(faces), np.asarray(normals),
                    plastic, width, height, view, head_of(preview_cfg, head), curves, texcoords),
                   tag)

    def submit_cards(self, cards, rgba, cutoff: float, shell: Mesh, preview_cfg,
                     head: Mesh | None = None, ambient: float = 1.0) -> None:
        """Send preview_cards.png's render to the worker and return at once; `result()`
        collects the PNG as `preview.cards.render_cards(cards, rgba, cutoff, shell,
        preview_cfg, head, ambient)` gives it (None where the worker has no EGL context for
        it). cards: `cardset.CardMesh`; shell, head: design frame."""
        if self._failure is not None:
            raise self._failure
        if self._process is None:
            self.start()
        if self.inline:
            from hairgen.preview.cards import render_cards

            self._pending = partial(render_cards, cards, rgba, cutoff, shell, preview_cfg, head,
                                    ambient)
            return
        width, height, view = size_view(preview_cfg)
        # a plain namespace, not config.Preview: the worker never imports pydantic
        cfg = SimpleNamespace(width=width, height=height, view=view, head=bool(preview_cfg.head))
        tag = self._next_tag()
        self._send(("cards", tag, cards, np.asarray(rgba), float(cutoff), shell, cfg, head,
                    float(ambient)), tag)

    def _send(self, job, tag) -> None:
        """Write `job` to the worker from a thread and remember it as the pending one."""
        # A job larger than the pipe's buffer blocks its write until the worker reads it, which
        # it does only once pyrender is imported: write from a thread so that submit never waits.
        child, failed, previous = self._process, [], self._sender

        def send():
            if previous is not None:
                previous.join()  # the job before, never collected, may still be on its way
            try:
                child.send(job)
            except (OSError, ValueError) as exc:  # OSError: the worker gone, or killed under us
                failed.append(exc)

        self._sender = threading.Thread(target=send, name="hairgen-preview-send", daemon=True)
        self._sender.start()
        self._pending = (self._sender, failed, tag)

    def _next_tag(self) -> tuple[int, int]:
        self._jobs += 1
        return os.getpid(), self._jobs

    def _answer(self, tag, timeout: float, when: str):
        """The payload of the answer to the job of `tag`; the answers before it, to jobs never
        collected (here or in a process the worker was lent to), skipped."""
        while True:
            answer = self._receive(timeout, when)
            if len(answer) > 2 and answer[2] == tag:
                return self._check(answer)

    def result(self) -> bytes:
        """The PNG of the last `submit`, waiting for it within the timeouts."""
        pending, self._pending = self._pending, None
        if pending is None:
            raise BuildError("preview: result() without submit()")
        if self.inline:
            started = time.perf_counter()
            png = pending()
            self.render_seconds = time.perf_counter() - started
            return png
        if not self.info and not self.ready():
            raise self._fail(PreviewUnavailable(
                f"the preview worker gave no answer within {self.start_timeout:g} s while "
                "importing pyrender"))
        sender, failed, tag = pending
        sender.join(self.render_timeout)
        if sender.is_alive():
            raise self._fail(PreviewUnavailable(
                f"the preview worker took no job within {self.render_timeout:g} s"))
        if failed:
            raise self._died("before rendering")
        png, self.render_seconds = self._answer(tag, self.render_timeout, "while rendering")
        return png

    def _kill(self, wait: bool = True) -> None:
        child, self._process = self._process, None
        if child is None:
            return
        child.kill()  # a sender still writing gets an error at once, not a hang
        if self._sender is not None and child.owned:
            self._sender.join()  # before the connection it writes to is closed
        child.close(reap=wait)

    def close(self, wait: bool = True) -> None:
        """Stop the worker at once; safe to call twice.

        It holds nothing worth a graceful exit (the PNG is already here), and tearing down
        pyrender and the GL context politely would cost the build a noticeable fraction of a
        second. wait False: killed but not waited for (its exit, unmapping its memory, takes
        0.02-0.03 s), for a process that exits next, whose end hands the child to init.
        """
        self._kill(wait)

    def __enter__(self) -> "PreviewWorker":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

