"""The server's preview worker (`preview.PreviewWorker`: pyrender imported, its GL context and a
renderer of the default size made), lent to one build at a time.

A lock file beside the socket lends it: a build's child holds it until it ends. A build that
finds it lent out, not ready, or not answering starts its own, as a cold build does, and a lent
worker that fails under a build is replaced by the build's own for that render. A killed build
leaves at most an answer nobody collects, which the next one skips (jobs are tagged).
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

# How long a build waits for the lent preview worker to answer before starting its own (it may
# be finishing the render of a build killed before it collected it).
PING_TIMEOUT = 5.0


class Shared:
    """The server's preview worker and the lock file that lends it to one build at a time."""

    def __init__(self, lock: Path):
        self.lock = lock
        self.worker = None
        self.given_up = False  # a worker never got ready here (no GL): builds start their own

    def keep(self, say=None) -> bool:
        """Start the worker where there is none or one that was ready has ended (the first
        start waited for); whether it is ready to be lent (a restarted one: once it is). One
        that never got ready (this machine has no GL context to give it) is not started again:
        each build starts its own, which says why its preview is skipped."""
        from hairgen.preview import PreviewUnavailable, PreviewWorker

        if self.given_up:
            return False
        first = self.worker is None
        if not first and not self.worker.alive():
            if not self.worker.info:
                self.given_up = True
                self.worker.close()
                if say:
                    say("preview worker: never got ready; each build starts its own")
                return False
            if say:
                say(f"preview worker: pid {self.worker.pid} has ended; starting another")
            self.worker.close()
            self.worker = None
        if self.worker is None:
            from hairgen.config.models import Preview

            self.worker = PreviewWorker(Preview()).start()
        was = bool(self.worker.info)
        try:
            ready = self.worker.ready(None if first else 0.0) and not self.worker.inline
        except PreviewUnavailable:
            return False
        if ready and not was and not first and say:
            say(f"preview worker: {self.state()}")
        return ready

    def state(self) -> str:
        if self.worker.info:
            return f"ready ({self.worker.info.get('platform')}, pid {self.worker.pid})"
        return "none (each build starts its own)"

    def borrow(self) -> "Lent | None":
        """In a build's child: the worker, lent to it until it ends, or None where another
        build holds it or it does not answer (the build then starts its own)."""
        import fcntl

        from hairgen.preview import PreviewUnavailable

        try:
            fd = os.open(self.lock, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError:
            return None
        try:  # held until this process ends (its own open file, not the server's)
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return None
        pid = self.worker.pid
        try:
            self.worker.ping(PING_TIMEOUT)
        except PreviewUnavailable:
            discard(pid)
            return None
        return Lent(self.worker, pid)

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()
        try:
            self.lock.unlink()
        except OSError:
            pass


class Lent:
    """The server's preview worker as a build's own (`pipeline.make`'s worker): its render, or,
    where it fails as a worker (PreviewUnavailable), the same render by a worker of the
    build's own -- the same PNG a cold build writes, not a skipped preview."""

    def __init__(self, shared, pid: int):
        self.shared, self.pid = shared, pid
        self.own = None
        self.job = None

    @property
    def info(self) -> dict:
        return (self.own or self.shared).info

    @property
    def render_seconds(self):
        return (self.own or self.shared).render_seconds

    def submit(self, mesh, plastic, preview_cfg, head=None, curves=None) -> None:
        from hairgen.preview import PreviewUnavailable

        self.job = (mesh, plastic, preview_cfg, head, curves)
        try:
            self.shared.submit(mesh, plastic, preview_cfg, head=head, curves=curves)
        except PreviewUnavailable:
            discard(self.pid)
            self._own()

    def result(self) -> bytes:
        from hairgen.preview import PreviewUnavailable

        if self.own is None:
            try:
                return self.shared.result()
            except PreviewUnavailable:
                discard(self.pid)
                self._own()
        return self.own.result()

    def _own(self) -> None:
        from hairgen.preview import PreviewWorker

        if self.own is None:
            self.own = PreviewWorker(self.job[2]).start()
            self.own.submit(*self.job)


def discard(pid: int) -> None:
    """Kill the lent worker that failed under a build: the build's child cannot reap it (the
    server's child, not its own), and the server starts another for the next build when it
    sees it gone."""
    try:
        os.kill(pid, signal.SIGKILL)
    except OSError:
        pass
