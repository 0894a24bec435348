"""The preview worker's program: `python -m hairgen.preview.child [WIDTH HEIGHT]`.

`PreviewWorker` starts it and talks to it over its `hairgen.processes` connection. It
imports pyrender and makes the GL context (and, given a size, the renderer of that size with
its shader compiled), then says ("ready", info) | ("unavailable", reason) | ("error", message);
then it answers each ("render", tag, vertices, faces, normals, plastic, width, height, view,
head, curves, texcoords) with ("png", (bytes, seconds it took), tag) | ("unavailable", reason, tag) | ("error",
message, tag), each ("cards", tag, cards, rgba, cutoff, shell, preview, head, ambient) with the
same answers, its bytes `preview.cards.render_cards`'s (None without EGL for it), and each
("ping", tag) with ("pong", None, tag), and makes the renderer of each
("warm", tag, width, height) without an answer, until None or the end of the connection (its
parent gone). The tag is the job's, echoed so that a caller tells its answer from those of jobs
never collected (a build that failed, or another process's that shares it). What it prints goes
to the log the parent captures.
"""

from __future__ import annotations

import sys
import time

from hairgen.processes import parent


def main(argv: list[str]) -> None:
    # nice: yield the second core to the build's own parallel stages (decimation forks a helper
    # there), since the import only has to be done by the time the geometry is.
    conn = parent(nice=10)
    try:
        _serve(conn, tuple(int(a) for a in argv[:2]) or None)
    except (BrokenPipeError, ConnectionResetError):
        pass  # the parent has gone: nobody to answer


def _serve(conn, warm_size) -> None:
    from hairgen import heap
    from hairgen.errors import PreviewUnavailable
    from hairgen.preview.png import encode_png
    from hairgen.preview.renderer import Renderer

    send = conn.send
    start = time.perf_counter()
    try:
        gl = Renderer.get()
        imported = time.perf_counter()
        if warm_size:
            gl.warm_up(*warm_size)
        send(("ready", {"platform": gl.platform, "import_seconds": imported - start,
                        "warm_up_seconds": time.perf_counter() - imported}, None))
    except PreviewUnavailable as exc:
        send(("unavailable", exc.reason, None))
    except Exception as exc:
        send(("error", f"{type(exc).__name__}: {exc}", None))
    while True:
        try:
            job = conn.recv()
        except (EOFError, ConnectionResetError):
            return
        if job is None:
            return
        tag = job[1]
        if job[0] == "ping":
            send(("pong", None, tag))
            continue
        if job[0] == "warm":
            try:
                Renderer.get().warm_up(*job[2:4])
            except Exception:  # noqa: BLE001 -- the render that follows reports it
                pass
            continue
        if job[0] == "cards":
            _answer_cards(send, job)
            heap.trim()
            continue
        try:
            started = time.perf_counter()
            (_, _, vertices, faces, normals, plastic, width, height, view, head, curves,
             texcoords) = job
            png = encode_png(Renderer.get().rgb(vertices, faces, normals, plastic, width,
                                                height, view, head=head, curves=curves,
                                                texcoords=texcoords))
            send(("png", (png, time.perf_counter() - started), tag))
            # its buffers too, once the PNG is on its way (before the cards' GL context is
            # made, or a later build's render)
            Renderer.get().release()
        except PreviewUnavailable as exc:
            send(("unavailable", exc.reason, tag))
        except (BrokenPipeError, ConnectionResetError):
            raise
        except Exception as exc:
            send(("error", f"{type(exc).__name__}: {exc}", tag))
        # a render's temporaries, freed, go back to the system while the build beside this
        # process encodes its files
        heap.trim()


def _answer_cards(send, job) -> None:
    """Answer a ("cards", ...) job with preview_cards.png (`preview.cards.render_cards`)."""
    from hairgen.preview.cards import render_cards

    tag = job[1]
    try:
        started = time.perf_counter()
        png = render_cards(*job[2:])
        send(("png", (png, time.perf_counter() - started), tag))
    except (BrokenPipeError, ConnectionResetError):
        raise
    except Exception as exc:
        send(("error", f"{type(exc).__name__}: {exc}", tag))


if __name__ == "__main__":
    main(sys.argv[1:])
