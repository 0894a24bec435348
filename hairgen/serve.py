"""`hairgen serve`: a warm process that `hairgen build` hands its builds to.

A cold `hairgen build` process spends about a second before and around the geometry: importing
numpy, pydantic and numba, loading the compiled kernels from numba's disk cache, first touches of
memory. A pipeline that runs the command line many times pays that every time. The server pays it
once: it imports every stage and runs a small build to load every kernel, then waits on a Unix
socket. For each build it forks a child, which has all of that in memory already, and the child
runs the command exactly as the command line would (`cli.main`), with the client's working
directory, its standard output and error forwarded to the client, and its exit status returned.
The files are the bytes a cold build writes: the same code runs on the same config.

- One request's failure never kills the server: a bad config, a failing build, even a crash
  ends only that request's child. The server itself stays single-threaded, so that it may fork
  (and each child may fork decimation's helper) safely.
- The socket is for this user on this machine only: it lives in a directory of this user's with
  mode 0700 (`default_socket()`), and a client checks the directory's owner and mode before it
  connects.
- A client uses a server only if it runs the same hairgen (the same files of the same version:
  `fingerprint()`); otherwise, or where there is no server, `hairgen build` builds in its own
  process as before. HAIRGEN_SERVE=0 makes it always build in its own process.
- Ctrl-C on the client interrupts its build in the server (SIGINT to the child): exit 130, no
  partial folder, as in a process of its own.
- The server keeps one preview worker (`preview.PreviewWorker`: pyrender imported, its GL
  context and a renderer of the default size made) and lends it to one build at a time (a
  lock file beside the socket, which a child holds until it ends); a build that finds it lent
  out, not ready, or not answering starts its own, as a cold build does, and a lent worker that
  fails under a build is replaced by the build's own for that render. A killed build leaves
  at most an answer nobody collects, which the next one skips (jobs are tagged). The PNG is the
  same either way: the same renderer renders the same mesh.

Messages on the socket are length-prefixed JSON: the client's request {fingerprint, argv, cwd,
tty}; the server's answers {accepted, pid} or {refused}, then {out | err: text}..., {exit: code}.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import stat
import struct
import sys
from pathlib import Path

import hairgen

_LENGTH = struct.Struct(">I")
SOCKET_ENV = "HAIRGEN_SOCKET"  # the socket's path, to override the default
SERVE_ENV = "HAIRGEN_SERVE"  # "0": never hand a build to a server
COMMANDS = ("build",)  # the commands a client hands over
# How long a build waits for the lent preview worker to answer before starting its own (it may
# be finishing the render of a build killed before it collected it).
PING_TIMEOUT = 5.0
_lent = None  # in a served build's process: the server's preview worker, lent to it


def preview_worker():
    """The preview worker a build in this process renders with: the server's, where this
    process is a served build it was lent to (`_Lent`), else None (the build starts its own)."""
    return _lent


def default_socket() -> Path:
    """The socket's path: $HAIRGEN_SOCKET, else hairgen-<uid>/serve.sock in $XDG_RUNTIME_DIR
    (or the temporary directory)."""
    if os.environ.get(SOCKET_ENV):
        return Path(os.environ[SOCKET_ENV])
    import tempfile

    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    return Path(base) / f"hairgen-{os.getuid()}" / "serve.sock"


def fingerprint() -> str:
    """What makes two processes run the same hairgen: its version, where its files are, their
    sizes and modification times, and the Python running them."""
    import hashlib

    root = Path(hairgen.__file__).resolve().parent
    parts = [hairgen.__version__, sys.executable, str(root)]
    for folder, dirs, files in sorted(os.walk(root)):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                st = os.stat(os.path.join(folder, name))
                parts.append(f"{folder}/{name}:{st.st_size}:{st.st_mtime_ns}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _send(sock: socket.socket, message: dict) -> None:
    data = json.dumps(message).encode()
    sock.sendall(_LENGTH.pack(len(data)) + data)


def _receive(sock: socket.socket) -> dict | None:
    """The next message, or None where the other end closed."""
    head = _read(sock, _LENGTH.size)
    if head is None:
        return None
    data = _read(sock, _LENGTH.unpack(head)[0])
    return None if data is None else json.loads(data)


def _read(sock: socket.socket, size: int) -> bytes | None:
    chunks, left = [], size
    while left:
        chunk = sock.recv(left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _private(folder: Path) -> bool:
    """Whether `folder` is this user's and no one else's (owner, mode 0700)."""
    try:
        st = folder.stat()
    except OSError:
        return False
    return st.st_uid == os.getuid() and stat.S_IMODE(st.st_mode) & 0o077 == 0


# --- the client: `hairgen build` ----------------------------------------------------------------


def delegate(argv: list[str]) -> int | None:
    """Run `hairgen <argv>` in a running server; its exit status, or None where no server took
    it (none running, another hairgen, or it went away before accepting): the caller then runs it
    itself."""
    if os.environ.get(SERVE_ENV, "1") == "0" or not argv or argv[0] not in COMMANDS:
        return None
    path = default_socket()
    if not _private(path.parent):
        return None
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.connect(str(path))
        _send(sock, {"fingerprint": fingerprint(), "argv": list(argv), "cwd": os.getcwd(),
                     "tty": {"stdout": sys.stdout.isatty(), "stderr": sys.stderr.isatty()}})
        answer = _receive(sock)
    except OSError:
        sock.close()
        return None
    if not answer or not answer.get("accepted"):
        sock.close()
        return None
    child = answer["pid"]
    try:
        while True:
            try:
                message = _receive(sock)
            except KeyboardInterrupt:
                os.kill(child, signal.SIGINT)  # the build's own Ctrl-C: it cleans up, exits 130
                continue
            if message is None:
                print("hairgen: the build server's process ended without an exit status",
                      file=sys.stderr)
                return 1
            if "exit" in message:
                return int(message["exit"])
            stream = sys.stdout if "out" in message else sys.stderr
            stream.write(message.get("out", message.get("err", "")))
            stream.flush()
    finally:
        sock.close()


# --- the server -----------------------------------------------------------------------------------


class _Forward:
    """A text stream whose writes go to the client as messages (the child's stdout or stderr)."""

    def __init__(self, sock: socket.socket, kind: str, tty: bool):
        self.sock, self.kind, self.tty = sock, kind, tty

    def write(self, text: str) -> int:
        if text:
            try:
                _send(self.sock, {self.kind: text})
            except OSError:
                pass  # the client has gone; the build finishes (or is interrupted) regardless
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return self.tty


def serve(path: Path | None = None, say=None) -> int:
    """Serve builds on the socket at `path` (default: `default_socket()`) until interrupted;
    the exit status."""
    path = Path(path or default_socket())
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(path.parent, 0o700)
    if not _private(path.parent):
        raise OSError(f"{path.parent} is not this user's alone (owner and mode 0700)")
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    shared = None
    # Children are reaped by the kernel (the server never waits for one); SIGTERM stops it as
    # Ctrl-C does, removing the socket.
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop)
    try:
        _bind(listener, path)
        if say:
            say("warming up: imports and compiled kernels")
        from hairgen.pipeline import warm

        warm()
        import hairgen.cli  # noqa: F401 -- the children run it
        import hairgen.preview  # noqa: F401 -- the children start their preview workers here
        shared = _Shared(path.with_name(path.name + ".preview.lock"))
        shared.keep()
        if say:
            say(f"preview worker: {shared.state()}")
        mine = fingerprint()
        listener.listen(16)
        if say:
            say(f"serving builds on {path} (Ctrl-C to stop)")
        while True:
            conn, _ = listener.accept()
            try:
                _handle(conn, listener, mine, shared, say)
            finally:
                conn.close()
    except KeyboardInterrupt:
        return 0
    finally:
        if shared is not None:
            shared.close()
        listener.close()
        try:
            path.unlink()
        except OSError:
            pass


def _stop(signum, frame) -> None:
    raise KeyboardInterrupt


def _bind(listener: socket.socket, path: Path) -> None:
    """Bind to `path`, replacing a socket file no server answers on."""
    try:
        listener.bind(str(path))
    except OSError:
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            probe.connect(str(path))
        except OSError:
            path.unlink()  # left by a server that is gone
            listener.bind(str(path))
            return
        finally:
            probe.close()
        raise OSError(f"another hairgen server is serving on {path}") from None


def _handle(conn: socket.socket, listener: socket.socket, mine: str, shared: "_Shared",
            say=None) -> None:
    """Answer one request: refuse it, or fork the child that runs it."""
    try:
        request = _receive(conn)
    except (OSError, ValueError):
        return
    if not request or request.get("fingerprint") != mine \
            or not request.get("argv") or request["argv"][0] not in COMMANDS:
        try:
            _send(conn, {"refused": "another hairgen, or not a command it serves"})
        except OSError:
            pass
        return
    lendable = shared.keep(say)
    pid = os.fork()
    if pid:
        try:
            _send(conn, {"accepted": True, "pid": pid})
        except OSError:
            os.kill(pid, signal.SIGKILL)  # the client has gone already
        if say:
            say(f"pid {pid}: hairgen {' '.join(request['argv'])} (in {request['cwd']})")
        return
    # the child
    code = 1
    try:
        listener.close()
        for sig, how in ((signal.SIGCHLD, signal.SIG_DFL), (signal.SIGTERM, signal.SIG_DFL),
                         (signal.SIGINT, signal.default_int_handler)):
            signal.signal(sig, how)
        os.chdir(request["cwd"])
        if lendable and "--no-preview" not in request["argv"]:
            global _lent
            _lent = shared.borrow()
            if say:  # (still the server's log: stderr is the client's from here on)
                say(f"pid {os.getpid()}: " + ("preview worker lent" if _lent else
                    "preview worker not lent (another build has it, or it did not answer)"))
        tty = request.get("tty", {})
        sys.stdout = _Forward(conn, "out", bool(tty.get("stdout")))
        sys.stderr = _Forward(conn, "err", bool(tty.get("stderr")))
        from hairgen.cli import main

        code = main(request["argv"], own_process=True)
    except BaseException as exc:  # anything: the request fails, one line, the server lives
        try:
            _send(conn, {"err": f"hairgen: internal error in the build server: "
                                f"{type(exc).__name__}: {exc}\n"})
        except OSError:
            pass
    finally:
        try:
            _send(conn, {"exit": code})
        except OSError:
            pass
        os._exit(code)


class _Shared:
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

    def borrow(self) -> "_Lent | None":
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
            _discard(pid)
            return None
        return _Lent(self.worker, pid)

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()
        try:
            self.lock.unlink()
        except OSError:
            pass


class _Lent:
    """The server's preview worker as a build's own (`pipeline.make`'s worker): its render, or,
    where it fails as a worker (PreviewUnavailable), the same render by a worker of the
    build's own -- the same PNG a cold build writes, not a skipped preview."""

    def __init__(self, shared, pid: int):
        self.shared, self.pid = shared, pid
        self.own = None
        self.job = None

    @property
    def _used(self):
        return self.own or self.shared

    @property
    def info(self) -> dict:
        return self._used.info

    @property
    def render_seconds(self):
        return self._used.render_seconds

    def submit(self, mesh, plastic, preview_cfg) -> None:
        from hairgen.preview import PreviewUnavailable

        self.job = (mesh, plastic, preview_cfg)
        try:
            self.shared.submit(mesh, plastic, preview_cfg)
        except PreviewUnavailable:
            _discard(self.pid)
            self._own()

    def result(self) -> bytes:
        from hairgen.preview import PreviewUnavailable

        if self.own is None:
            try:
                return self.shared.result()
            except PreviewUnavailable:
                _discard(self.pid)
                self._own()
        return self.own.result()

    def _own(self) -> None:
        from hairgen.preview import PreviewWorker

        if self.own is None:
            self.own = PreviewWorker(self.job[2]).start()
            self.own.submit(*self.job)


def _discard(pid: int) -> None:
    """Kill the lent worker that failed under a build: the build's child cannot reap it (the
    server's child, not its own), and the server starts another for the next build when it
    sees it gone."""
    try:
        os.kill(pid, signal.SIGKILL)
    except OSError:
        pass
