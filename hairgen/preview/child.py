"""The preview worker's program: `python -m hairgen.preview.child [WIDTH HEIGHT]`.

`PreviewWorker` starts it and talks to it over its stdin and stdout (`pipe`'s messages). It
imports pyrender and makes the GL context (and, given a size, the renderer of that size with
its shader compiled), then says ("ready", info) | ("unavailable", reason) | ("error", message);
then it answers each ("render", tag, vertices, faces, normals, plastic, width, height, view,
head) with ("png", (bytes, seconds it took), tag) | ("unavailable", reason, tag) | ("error",
message, tag), and each ("ping", tag) with ("pong", None, tag), and makes the renderer of each
("warm", tag, width, height) without an answer, until None or the end of its stdin (its parent
gone). The tag is the job's, echoed so that a caller tells its answer from those of jobs never
collected (a build that failed, or another process's that shares it). Anything else written to
stdout goes to stderr, which the parent captures.
"""

from __future__ import annotations

import os
import signal
import sys
import time


def main(argv: list[str]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    jobs = sys.stdin.buffer.raw
    answers = os.fdopen(os.dup(sys.stdout.fileno()), "wb", buffering=0)
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # a library's print cannot break a message
    sys.stdout = sys.stderr
    try:
        # Yield the second core to the build's own parallel stages (decimation forks a helper
        # there): the import only has to be done by the time the geometry is.
        os.nice(10)
    except OSError:
        pass
    if "scipy" not in sys.modules:
        # pyrender imports trimesh, which imports scipy.spatial and scipy.optimize (about half
        # of pyrender's import time) but treats scipy as optional, guarding each import. A
        # preview needs none of what that switches off: its scene is built from arrays.
        from hairgen.jit import Refused

        sys.meta_path.insert(0, Refused("scipy"))
    try:
        _serve(jobs, answers, tuple(int(a) for a in argv[:2]) or None)
    except BrokenPipeError:
        pass  # the parent has gone: nobody to answer


def _serve(jobs, answers, warm_size) -> None:
    from hairgen.errors import PreviewUnavailable
    from hairgen.preview.pipe import receive, send
    from hairgen.preview.png import encode_png
    from hairgen.preview.renderer import Renderer

    start = time.perf_counter()
    try:
        gl = Renderer.get()
        imported = time.perf_counter()
        if warm_size:
            gl.warm_up(*warm_size)
        send(answers, ("ready", {"platform": gl.platform, "import_seconds": imported - start,
                                 "warm_up_seconds": time.perf_counter() - imported,
                                 "scipy_loaded": "scipy" in sys.modules}, None))
    except PreviewUnavailable as exc:
        send(answers, ("unavailable", exc.reason, None))
    except Exception as exc:
        send(answers, ("error", f"{type(exc).__name__}: {exc}", None))
    while True:
        try:
            job = receive(jobs)
        except EOFError:
            return
        if job is None:
            return
        tag = job[1]
        if job[0] == "ping":
            send(answers, ("pong", None, tag))
            continue
        if job[0] == "warm":
            try:
                Renderer.get().warm_up(*job[2:4])
            except Exception:  # noqa: BLE001 -- the render that follows reports it
                pass
            continue
        try:
            started = time.perf_counter()
            _, _, vertices, faces, normals, plastic, width, height, view, head = job
            png = encode_png(Renderer.get().rgb(vertices, faces, normals, plastic, width,
                                                height, view, head=head))
            send(answers, ("png", (png, time.perf_counter() - started), tag))
        except PreviewUnavailable as exc:
            send(answers, ("unavailable", exc.reason, tag))
        except BrokenPipeError:
            raise
        except Exception as exc:
            send(answers, ("error", f"{type(exc).__name__}: {exc}", tag))


if __name__ == "__main__":
    main(sys.argv[1:])
