"""The fork server of `hairgen serve` (the package's docstring says what it promises): `run`
warms up, then forks a child per accepted request, which runs the command it was given (the
command line's `main`) and reports its output and exit status to the client."""

from __future__ import annotations

import os
import select
import signal
import socket
import sys
import time
from pathlib import Path

from hairgen.serve.client import (COMMANDS, connection, default_socket, fingerprint, private,
                                  receive, send)
from hairgen.serve.lending import Shared

# How long the server waits for a connected client's request (a client sends it at once).
_REQUEST_TIMEOUT = 10.0
_KEEP_EVERY = 1.0  # seconds between looks at the preview worker while no request comes


class _Forward:
    """A text stream whose writes go to the client as messages (the child's stdout or stderr)."""

    def __init__(self, conn, kind: str, tty: bool):
        self.conn, self.kind, self.tty = conn, kind, tty

    def write(self, text: str) -> int:
        if text:
            try:
                send(self.conn, {self.kind: text})
            except OSError:
                pass  # the client has gone; the build finishes (or is interrupted) regardless
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return self.tty


def run(path: Path | None = None, *, command, say=None) -> int:
    """Serve builds on the socket at `path` (default: `default_socket()`) until interrupted;
    the exit status. Each build's child calls command(argv, own_process=True,
    preview_worker=the server's worker lent to it, or None) for its exit status."""
    path = Path(path or default_socket())
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(path.parent, 0o700)
    if not private(path.parent):
        raise OSError(f"{path.parent} is not this user's alone (owner and mode 0700)")
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    shared = None
    stopped = None  # what stopped it, for its last line
    # Children are reaped by the kernel (the server never waits for one); SIGTERM stops it as
    # Ctrl-C does, removing the socket.
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop)
    try:
        _bind(listener, path)
        if say:
            say("warming up: imports and compiled kernels")
        from hairgen.warm import warm

        warm()
        import hairgen.preview  # noqa: F401 -- the children start their preview workers here
        shared = Shared(path.with_name(path.name + ".preview.lock"))
        shared.keep()
        if say:
            say(f"preview worker: {shared.state()}")
        mine = fingerprint()
        listener.listen(16)
        if say:
            say(f"serving builds on {path} (pid {os.getpid()}: Ctrl-C or kill {os.getpid()} "
                "stops it)")
        while True:
            if not select.select([listener], [], [], _KEEP_EVERY)[0]:
                # between requests too: a worker that ended is restarted, and says when ready
                shared.keep(say)
                continue
            sock, _ = listener.accept()
            conn = connection(sock)
            try:
                _handle(conn, listener, mine, shared, command, say)
            finally:
                conn.close()
    except KeyboardInterrupt as exc:
        stopped = "SIGTERM" if isinstance(exc, _Terminated) else "Ctrl-C"
        return 0
    finally:
        if shared is not None:
            shared.close()
        listener.close()
        try:
            path.unlink()
        except OSError:
            pass
        if say and stopped:
            say(f"stopped ({stopped})")


class _Terminated(KeyboardInterrupt):
    """SIGTERM, which stops the server as Ctrl-C does."""


def _stop(signum, frame) -> None:
    raise _Terminated


def _ended(argv: list[str], code: int, seconds: float) -> str:
    """A served command's end, in the server's log: the command, how it ended, its time."""
    how = {0: "done in", 130: "interrupted after"}.get(code, "failed in")
    return f"{' '.join(argv)}: {how} {seconds:.2f} s (exit {code})"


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


def _handle(conn, listener: socket.socket, mine: str, shared: Shared, command,
            say=None) -> None:
    """Answer one request: refuse it, or fork the child that runs it."""
    try:
        request = receive(conn) if conn.poll(_REQUEST_TIMEOUT) else None
    except (OSError, ValueError):
        return
    if not request or request.get("fingerprint") != mine \
            or not request.get("argv") or request["argv"][0] not in COMMANDS:
        try:
            send(conn, {"refused": "another hairgen, or not a command it serves"})
        except OSError:
            pass
        return
    lendable = shared.keep(say)
    pid = os.fork()
    if pid:
        try:
            send(conn, {"accepted": True, "pid": pid})
        except OSError:
            os.kill(pid, signal.SIGKILL)  # the client has gone already
        return
    _child(conn, listener, request, shared if lendable else None, command, say)


def _child(conn, listener: socket.socket, request: dict, shared: Shared | None, command,
           say=None) -> None:
    """The forked child of one request: runs the command, sends its exit status, and ends."""
    code = 1
    start = time.perf_counter()
    log = sys.stderr  # the server's, until the client's replaces it
    try:
        if say:  # (the child's lines in order: its start, its preview worker, its end)
            say(f"pid {os.getpid()}: hairgen {' '.join(request['argv'])} (in {request['cwd']})")
        listener.close()
        for sig, how in ((signal.SIGCHLD, signal.SIG_DFL), (signal.SIGTERM, signal.SIG_DFL),
                         (signal.SIGINT, signal.default_int_handler)):
            signal.signal(sig, how)
        os.chdir(request["cwd"])
        lent = None
        if shared is not None and "--no-preview" not in request["argv"]:
            lent = shared.borrow()
            if say:  # (still the server's log: stderr is the client's from here on)
                say(f"pid {os.getpid()}: " + ("preview worker lent" if lent else
                    "preview worker not lent (another build has it, or it did not answer)"))
        tty = request.get("tty", {})
        sys.stdout = _Forward(conn, "out", bool(tty.get("stdout")))
        sys.stderr = _Forward(conn, "err", bool(tty.get("stderr")))
        code = command(request["argv"], own_process=True, preview_worker=lent)
    except BaseException as exc:  # anything: the request fails, one line, the server lives
        try:
            send(conn, {"err": f"hairgen: internal error in the build server: "
                                f"{type(exc).__name__}: {exc}\n"})
        except OSError:
            pass
    finally:
        if say:  # before the exit status, so the line is there once the client has it
            sys.stderr = log
            try:
                say(f"pid {os.getpid()}: "
                    f"{_ended(request['argv'], code, time.perf_counter() - start)}")
            except BaseException:
                pass  # a log that cannot be written must not keep the child from ending
        try:
            send(conn, {"exit": code})
        except OSError:
            pass
        # A forked child ends here without running the server's atexit handlers or finalizers
        # (its socket, preview worker and lock file are the server's), so not by SystemExit.
        os._exit(code)


